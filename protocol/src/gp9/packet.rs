//! The zero-copy packet view and its validated representation (docs/gp9.md §1, DS pp. 19–22).
//!
//! Layout: `s n p PT ADDR D0 … D(N-1) CHK_hi CHK_lo`, N from PT (0, 4 or 4·BL). Once
//! [`Packet::check_len`] has succeeded no accessor panics; bytes from a device must go through
//! [`Packet::new_checked`].

use super::packet_type::PacketType;
use super::registers::Address;
use super::{
    checksum, checksum_accepted, CHECKSUM_LEN, HEADER_LEN, MAX_BATCH_LEN, REGISTER_LEN, SYNC,
};

/// Register words of a packet's data section, at most 15.
pub type RegisterWords = heapless::Vec<u32, MAX_BATCH_LEN>;

/// What can be wrong with a packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Error {
    /// The buffer holds `got` bytes, the packet needs `needed`.
    Truncated {
        /// Bytes the packet needs.
        needed: usize,
        /// Bytes available.
        got: usize,
    },
    /// The first three bytes are not `snp`.
    BadSync,
    /// The PT byte says batch with batch length 0 (DS p.20 forbids it).
    InvalidBatchLength,
    /// The checksum sent does not match the sum of the bytes.
    BadChecksum {
        /// Checksum in the packet.
        sent: u16,
        /// Sum of the bytes received.
        computed: u16,
    },
    /// A representation whose data does not match its PT (emit only).
    DataMismatch {
        /// Registers the PT calls for (0 without data).
        expected: u8,
        /// Registers present.
        got: u8,
    },
}

impl core::fmt::Display for Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Error::Truncated { needed, got } => {
                write!(f, "GP9 packet truncated: {got} of {needed} bytes")
            }
            Error::BadSync => write!(f, "GP9 packet does not start with snp"),
            Error::InvalidBatchLength => write!(f, "GP9 batch packet with batch length 0"),
            Error::BadChecksum { sent, computed } => {
                write!(f, "GP9 checksum {sent:#06x}, computed {computed:#06x}")
            }
            Error::DataMismatch { expected, got } => {
                write!(f, "GP9 packet type wants {expected} registers, {got} given")
            }
        }
    }
}

impl core::error::Error for Error {}

mod field {
    use core::ops::Range;
    pub const SYNC: Range<usize> = 0..3;
    pub const PT: usize = 3;
    pub const ADDR: usize = 4;
    pub const DATA: usize = 5;
}

/// A read/write view over one packet's bytes.
#[derive(Debug, Clone)]
pub struct Packet<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> Packet<T> {
    /// Wraps `buffer` without checking anything; accessors may panic until `check_len` passes.
    pub const fn new_unchecked(buffer: T) -> Packet<T> {
        Packet { buffer }
    }

    /// Wraps `buffer` after [`Packet::check_len`].
    pub fn new_checked(buffer: T) -> Result<Packet<T>, Error> {
        let p = Self::new_unchecked(buffer);
        p.check_len()?;
        Ok(p)
    }

    /// Checks the buffer is long enough for the header and for the data length PT announces.
    /// Longer buffers are fine; the packet ends at [`Packet::total_len`].
    pub fn check_len(&self) -> Result<(), Error> {
        let got = self.buffer.as_ref().len();
        if got < HEADER_LEN {
            return Err(Error::Truncated {
                needed: HEADER_LEN + CHECKSUM_LEN,
                got,
            });
        }
        let needed = self.total_len();
        if got < needed {
            return Err(Error::Truncated { needed, got });
        }
        Ok(())
    }

    /// Gives the buffer back.
    pub fn into_inner(self) -> T {
        self.buffer
    }

    /// The three sync bytes.
    pub fn sync(&self) -> [u8; 3] {
        let b = &self.buffer.as_ref()[field::SYNC];
        [b[0], b[1], b[2]]
    }

    /// The PT byte, decoded.
    pub fn packet_type(&self) -> PacketType {
        PacketType::from_byte(self.buffer.as_ref()[field::PT])
    }

    /// The (start) address.
    pub fn address(&self) -> Address {
        Address::from(self.buffer.as_ref()[field::ADDR])
    }

    /// The whole packet length implied by PT, bytes.
    pub fn total_len(&self) -> usize {
        self.packet_type().packet_len()
    }

    /// The data section (4 bytes per register, big-endian).
    pub fn data(&self) -> &[u8] {
        let n = self.packet_type().data_len();
        &self.buffer.as_ref()[field::DATA..field::DATA + n]
    }

    /// The checksum as sent.
    pub fn checksum(&self) -> u16 {
        let at = field::DATA + self.packet_type().data_len();
        let b = self.buffer.as_ref();
        u16::from_be_bytes([b[at], b[at + 1]])
    }

    /// The sum of every byte before the checksum.
    pub fn compute_checksum(&self) -> u16 {
        let at = field::DATA + self.packet_type().data_len();
        checksum(&self.buffer.as_ref()[..at])
    }

    /// True when the checksum sent matches.
    pub fn verify_checksum(&self) -> bool {
        self.checksum() == self.compute_checksum()
    }

    /// The packet's own bytes (the buffer may be longer).
    pub fn as_bytes(&self) -> &[u8] {
        &self.buffer.as_ref()[..self.total_len()]
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> Packet<T> {
    /// Writes `snp`.
    pub fn set_sync(&mut self) {
        self.buffer.as_mut()[field::SYNC].copy_from_slice(&SYNC);
    }

    /// Writes the PT byte.
    pub fn set_packet_type(&mut self, pt: PacketType) {
        self.buffer.as_mut()[field::PT] = pt.to_byte();
    }

    /// Writes the address.
    pub fn set_address(&mut self, address: Address) {
        self.buffer.as_mut()[field::ADDR] = address.into();
    }

    /// The data section, writable (its length follows the PT byte already written).
    pub fn data_mut(&mut self) -> &mut [u8] {
        let n = self.packet_type().data_len();
        &mut self.buffer.as_mut()[field::DATA..field::DATA + n]
    }

    /// Writes the checksum field.
    pub fn set_checksum(&mut self, value: u16) {
        let at = field::DATA + self.packet_type().data_len();
        self.buffer.as_mut()[at..at + CHECKSUM_LEN].copy_from_slice(&value.to_be_bytes());
    }

    /// Computes and writes the checksum.
    pub fn fill_checksum(&mut self) {
        let c = self.compute_checksum();
        self.set_checksum(c);
    }
}

/// A validated packet: type, address and the register words it carries.
///
/// Invariant (checked by `parse`, required by `emit`): with `has_data`, `data` holds exactly
/// `packet_type.register_count()` words; without, it is empty.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PacketRepr {
    /// PT byte.
    pub packet_type: PacketType,
    /// (Start) address.
    pub address: Address,
    /// Register words, first register first.
    pub data: RegisterWords,
}

impl PacketRepr {
    fn without_data(packet_type: PacketType, address: Address) -> Self {
        Self {
            packet_type,
            address,
            data: RegisterWords::new(),
        }
    }

    /// Host → device: read one register (PT 0x00).
    pub fn read(address: Address) -> Self {
        Self::without_data(PacketType::PLAIN, address)
    }

    /// Host → device: read `count` (1..=15) consecutive registers; `None` outside that range.
    pub fn batch_read(address: Address, count: u8) -> Option<Self> {
        if count == 0 || usize::from(count) > MAX_BATCH_LEN {
            return None;
        }
        Some(Self::without_data(
            PacketType::for_registers(false, count),
            address,
        ))
    }

    /// A packet carrying `words` from `address`: a host write, or a device data reply or
    /// broadcast. One word is a non-batch packet; 2..=15 a batch. `None` for 0 or > 15 words.
    pub fn with_data(address: Address, words: &[u32]) -> Option<Self> {
        if words.is_empty() || words.len() > MAX_BATCH_LEN {
            return None;
        }
        let data = RegisterWords::from_slice(words).ok()?;
        Some(Self {
            packet_type: PacketType::for_registers(true, words.len() as u8),
            address,
            data,
        })
    }

    /// Host → device: write one register.
    pub fn write(address: Address, word: u32) -> Self {
        let mut data = RegisterWords::new();
        // Capacity 15 ≥ 1: cannot fail.
        let _ = data.push(word);
        Self {
            packet_type: PacketType::for_registers(true, 1),
            address,
            data,
        }
    }

    /// Host → device: a command (PT 0x00 to a command address).
    pub fn command(address: Address) -> Self {
        Self::read(address)
    }

    /// Device → host: COMMAND_COMPLETE (PT 0x00), also the acknowledgement of a write.
    pub fn command_complete(address: Address) -> Self {
        Self::read(address)
    }

    /// Device → host: COMMAND_FAILED (PT 0x01).
    pub fn command_failed(address: Address) -> Self {
        Self::without_data(
            PacketType {
                command_failed: true,
                ..PacketType::PLAIN
            },
            address,
        )
    }

    /// True for a device answer of COMMAND_COMPLETE: no data, not batch, CF clear.
    pub fn is_command_complete(&self) -> bool {
        let pt = self.packet_type;
        !pt.has_data && !pt.is_batch && !pt.command_failed && !pt.hidden
    }

    /// True when the device set the Command Failed bit.
    pub fn is_command_failed(&self) -> bool {
        self.packet_type.command_failed
    }

    /// Parses and validates a packet: sync, PT, checksum.
    pub fn parse<T: AsRef<[u8]> + ?Sized>(packet: &Packet<&T>) -> Result<Self, Error> {
        packet.check_len()?;
        if packet.sync() != SYNC {
            return Err(Error::BadSync);
        }
        let pt = packet.packet_type();
        if !pt.is_valid() {
            return Err(Error::InvalidBatchLength);
        }
        let (sent, computed) = (packet.checksum(), packet.compute_checksum());
        if !checksum_accepted(sent, computed) {
            return Err(Error::BadChecksum { sent, computed });
        }
        let mut data = RegisterWords::new();
        for chunk in packet.data().chunks_exact(REGISTER_LEN) {
            let word = u32::from_be_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
            // At most 15 chunks: the batch field is 4 bits.
            data.push(word).map_err(|_| Error::InvalidBatchLength)?;
        }
        Ok(Self {
            packet_type: pt,
            address: packet.address(),
            data,
        })
    }

    /// Parses the packet at the start of `bytes`.
    pub fn parse_bytes(bytes: &[u8]) -> Result<Self, Error> {
        Self::parse(&Packet::new_checked(bytes)?)
    }

    /// Bytes `emit` writes.
    pub fn buffer_len(&self) -> usize {
        self.packet_type.packet_len()
    }

    fn check(&self) -> Result<(), Error> {
        let pt = self.packet_type;
        if !pt.is_valid() {
            return Err(Error::InvalidBatchLength);
        }
        let expected = if pt.has_data { pt.register_count() } else { 0 };
        if self.data.len() != usize::from(expected) {
            return Err(Error::DataMismatch {
                expected,
                got: self.data.len() as u8,
            });
        }
        Ok(())
    }

    /// Writes the packet, checksum included, into the first `buffer_len()` bytes of `packet`.
    pub fn emit<T: AsRef<[u8]> + AsMut<[u8]>>(&self, packet: &mut Packet<T>) -> Result<(), Error> {
        self.check()?;
        let needed = self.buffer_len();
        let got = packet.buffer.as_ref().len();
        if got < needed {
            return Err(Error::Truncated { needed, got });
        }
        packet.set_sync();
        packet.set_packet_type(self.packet_type);
        packet.set_address(self.address);
        for (chunk, w) in packet
            .data_mut()
            .chunks_exact_mut(REGISTER_LEN)
            .zip(self.data.iter())
        {
            chunk.copy_from_slice(&w.to_be_bytes());
        }
        packet.fill_checksum();
        Ok(())
    }

    /// Writes the packet into `buf`, returning its length.
    pub fn emit_into(&self, buf: &mut [u8]) -> Result<usize, Error> {
        let mut p = Packet::new_unchecked(&mut *buf);
        self.emit(&mut p)?;
        Ok(self.buffer_len())
    }

    /// The `(address, word)` pairs the packet carries, first register first (addresses past
    /// 0xFF are dropped).
    pub fn registers(&self) -> impl Iterator<Item = (Address, u32)> + '_ {
        let start: u8 = self.address.into();
        self.data
            .iter()
            .enumerate()
            .filter_map(move |(i, &w)| Some((Address::from(start.checked_add(i as u8)?), w)))
    }

    /// The word for `address` if the packet carries it.
    pub fn word(&self, address: Address) -> Option<u32> {
        let start: u8 = self.address.into();
        let at: u8 = address.into();
        let i = at.checked_sub(start)?;
        self.data.get(usize::from(i)).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncated_and_bad_sync_are_errors() {
        assert_eq!(
            Packet::new_checked(&[0x73u8, 0x6E, 0x70][..]).unwrap_err(),
            Error::Truncated { needed: 7, got: 3 }
        );
        // PT 0xCC announces 12 data bytes: 19 in all.
        let short = [0x73u8, 0x6E, 0x70, 0xCC, 0x78, 0, 0];
        assert_eq!(
            Packet::new_checked(&short[..]).unwrap_err(),
            Error::Truncated { needed: 19, got: 7 }
        );
        let bad = [0x73u8, 0x6E, 0x71, 0x00, 0x55, 0x01, 0xA7];
        assert_eq!(RepPacket::parse_bytes(&bad), Err(Error::BadSync));
    }

    use PacketRepr as RepPacket;

    #[test]
    fn emit_refuses_inconsistent_repr() {
        let mut r = PacketRepr::write(Address::ComRates5, 1);
        r.data.clear();
        let mut buf = [0u8; 16];
        assert_eq!(
            r.emit_into(&mut buf),
            Err(Error::DataMismatch {
                expected: 1,
                got: 0
            })
        );
        let ok = PacketRepr::write(Address::ComRates5, 1);
        assert_eq!(
            ok.emit_into(&mut buf[..10]),
            Err(Error::Truncated {
                needed: 11,
                got: 10
            })
        );
    }
}
