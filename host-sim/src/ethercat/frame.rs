//! EtherCAT frames and datagrams as typed views over byte slices (ETG.1000.4 §5.3–§5.4).
//!
//! ```text
//! Ethernet II                      EtherCAT header     datagram 1 ............ datagram n
//! +--------+--------+------+     +-----------------+ +----+---+------+-----+-----+------+-----+
//! | dst 6  | src 6  |88 A4 |     | len:11 r:1 t:4  | |cmd |idx| addr | flg | irq | data | wkc |
//! +--------+--------+------+     +-----------------+ +----+---+------+-----+-----+------+-----+
//!   14 bytes                       2 bytes, LE         1    1    4      2     2    len    2
//!                                  t = 1 (DL PDUs)     flg = len:11 r:3 circulating:1 more:1
//! ```
//!
//! All multi-byte fields are little-endian. `addr` is ADP (u16) + ADO (u16) for the physical
//! commands or one u32 logical address for LRD/LWR/LRW.
//!
//! No-panic contract (smoltcp's): [`EthercatFrame::new_checked`] validates the Ethernet header,
//! the EtherCAT header and every datagram's length against the buffer before any accessor runs;
//! afterwards no accessor panics. Anything else is refused with a [`FrameError`]. Frames may carry
//! Ethernet padding after the last datagram (ethercrab does not pad; a NIC may).

use core::fmt;

/// The EtherCAT ethertype.
pub const ETHERTYPE_ETHERCAT: u16 = 0x88A4;
/// Length of the Ethernet II header (no VLAN tag), bytes.
pub const ETHERNET_HEADER_LEN: usize = 14;
/// Length of the EtherCAT frame header, bytes.
pub const ECAT_HEADER_LEN: usize = 2;
/// Length of a datagram header (cmd, idx, address, flags, irq), bytes.
pub const DATAGRAM_HEADER_LEN: usize = 10;
/// Length of a datagram's working counter, bytes.
pub const WKC_LEN: usize = 2;
/// The EtherCAT header's protocol type for DL PDUs (datagrams), the only one an ESC processes.
pub const ECAT_TYPE_DLPDU: u8 = 1;
/// Largest datagram data length the 11-bit length field can carry, bytes.
pub const MAX_DATAGRAM_LEN: usize = 0x07FF;

/// Why bytes are not an EtherCAT frame this segment can process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// Shorter than the Ethernet and EtherCAT headers: `len` bytes.
    TooShort {
        /// Bytes present.
        len: usize,
    },
    /// The ethertype is not 0x88A4 (a VLAN tag or UDP encapsulation counts as foreign too).
    NotEthercat {
        /// The ethertype found.
        ethertype: u16,
    },
    /// The EtherCAT header's type is not 1 (DL PDUs); network variables and mailbox gateway
    /// frames are not processed by an ESC.
    UnsupportedType {
        /// The 4-bit type found.
        frame_type: u8,
    },
    /// The EtherCAT header claims more bytes than the frame holds.
    LengthBeyondFrame {
        /// Bytes the header claims.
        claimed: usize,
        /// Bytes after the EtherCAT header.
        available: usize,
    },
    /// The EtherCAT header's length is 0: no datagram.
    Empty,
    /// A datagram's header, data or working counter runs past the EtherCAT length.
    DatagramTruncated {
        /// Byte offset of that datagram within the EtherCAT payload.
        offset: usize,
    },
    /// The last datagram says more follow, or datagrams end before the EtherCAT length does.
    ChainMismatch {
        /// Byte offset within the EtherCAT payload where the chain and the length disagree.
        offset: usize,
    },
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            FrameError::TooShort { len } => write!(f, "frame of {len} bytes is too short"),
            FrameError::NotEthercat { ethertype } => {
                write!(f, "ethertype {ethertype:#06x} is not EtherCAT")
            }
            FrameError::UnsupportedType { frame_type } => {
                write!(f, "EtherCAT frame type {frame_type} is not DL PDUs")
            }
            FrameError::LengthBeyondFrame { claimed, available } => write!(
                f,
                "EtherCAT header claims {claimed} bytes, {available} present"
            ),
            FrameError::Empty => write!(f, "EtherCAT frame holds no datagram"),
            FrameError::DatagramTruncated { offset } => {
                write!(f, "datagram at payload offset {offset} is truncated")
            }
            FrameError::ChainMismatch { offset } => write!(
                f,
                "datagram chain and EtherCAT length disagree at payload offset {offset}"
            ),
        }
    }
}

impl std::error::Error for FrameError {}

/// EtherCAT datagram command codes (ETG.1000.4 Table 13); unknown codes are kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// 0: no operation.
    Nop,
    /// 1: auto-increment (position) read.
    Aprd,
    /// 2: auto-increment write.
    Apwr,
    /// 3: auto-increment read-write.
    Aprw,
    /// 4: configured-address read.
    Fprd,
    /// 5: configured-address write.
    Fpwr,
    /// 6: configured-address read-write.
    Fprw,
    /// 7: broadcast read.
    Brd,
    /// 8: broadcast write.
    Bwr,
    /// 9: broadcast read-write.
    Brw,
    /// 10: logical read.
    Lrd,
    /// 11: logical write.
    Lwr,
    /// 12: logical read-write.
    Lrw,
    /// 13: auto-increment read, multiple write.
    Armw,
    /// 14: configured-address read, multiple write.
    Frmw,
    /// Any other code (an ESC ignores it and passes the datagram on).
    Unknown(u8),
}

impl From<u8> for Command {
    fn from(code: u8) -> Self {
        match code {
            0 => Command::Nop,
            1 => Command::Aprd,
            2 => Command::Apwr,
            3 => Command::Aprw,
            4 => Command::Fprd,
            5 => Command::Fpwr,
            6 => Command::Fprw,
            7 => Command::Brd,
            8 => Command::Bwr,
            9 => Command::Brw,
            10 => Command::Lrd,
            11 => Command::Lwr,
            12 => Command::Lrw,
            13 => Command::Armw,
            14 => Command::Frmw,
            other => Command::Unknown(other),
        }
    }
}

impl From<Command> for u8 {
    fn from(c: Command) -> u8 {
        match c {
            Command::Nop => 0,
            Command::Aprd => 1,
            Command::Apwr => 2,
            Command::Aprw => 3,
            Command::Fprd => 4,
            Command::Fpwr => 5,
            Command::Fprw => 6,
            Command::Brd => 7,
            Command::Bwr => 8,
            Command::Brw => 9,
            Command::Lrd => 10,
            Command::Lwr => 11,
            Command::Lrw => 12,
            Command::Armw => 13,
            Command::Frmw => 14,
            Command::Unknown(c) => c,
        }
    }
}

impl Command {
    /// Whether the command addresses through FMMUs with a 32-bit logical address.
    pub fn is_logical(self) -> bool {
        matches!(self, Command::Lrd | Command::Lwr | Command::Lrw)
    }
}

mod field {
    pub const DST: core::ops::Range<usize> = 0..6;
    pub const SRC: core::ops::Range<usize> = 6..12;
    pub const ETHERTYPE: core::ops::Range<usize> = 12..14;

    pub const CMD: usize = 0;
    pub const IDX: usize = 1;
    pub const ADP: core::ops::Range<usize> = 2..4;
    pub const ADO: core::ops::Range<usize> = 4..6;
    pub const LOGICAL: core::ops::Range<usize> = 2..6;
    pub const FLAGS: core::ops::Range<usize> = 6..8;
    pub const IRQ: core::ops::Range<usize> = 8..10;
}

const LEN_MASK: u16 = 0x07FF;
const CIRCULATING: u16 = 1 << 14;
const MORE_FOLLOWS: u16 = 1 << 15;

fn le16(b: &[u8], at: usize) -> u16 {
    match b.get(at..at + 2) {
        Some(&[lo, hi]) => u16::from_le_bytes([lo, hi]),
        _ => 0,
    }
}

/// A validated EtherCAT frame (Ethernet II header + EtherCAT header + datagram chain).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EthercatFrame<T: AsRef<[u8]>> {
    buffer: T,
    /// EtherCAT payload length from the header, bytes.
    payload_len: usize,
}

impl<T: AsRef<[u8]>> EthercatFrame<T> {
    /// Validates `buffer` as a whole frame: headers, and every datagram's bounds and chaining.
    pub fn new_checked(buffer: T) -> Result<Self, FrameError> {
        let b = buffer.as_ref();
        if b.len() < ETHERNET_HEADER_LEN + ECAT_HEADER_LEN {
            return Err(FrameError::TooShort { len: b.len() });
        }
        let ethertype =
            u16::from_be_bytes([b[field::ETHERTYPE.start], b[field::ETHERTYPE.start + 1]]);
        if ethertype != ETHERTYPE_ETHERCAT {
            return Err(FrameError::NotEthercat { ethertype });
        }
        let header = le16(b, ETHERNET_HEADER_LEN);
        let frame_type = (header >> 12) as u8;
        if frame_type != ECAT_TYPE_DLPDU {
            return Err(FrameError::UnsupportedType { frame_type });
        }
        let payload_len = usize::from(header & LEN_MASK);
        let available = b.len() - ETHERNET_HEADER_LEN - ECAT_HEADER_LEN;
        if payload_len > available {
            return Err(FrameError::LengthBeyondFrame {
                claimed: payload_len,
                available,
            });
        }
        if payload_len == 0 {
            return Err(FrameError::Empty);
        }
        let frame = Self {
            buffer,
            payload_len,
        };
        frame.check_chain()?;
        Ok(frame)
    }

    fn check_chain(&self) -> Result<(), FrameError> {
        let payload = self.payload();
        let mut offset = 0;
        loop {
            let header = payload
                .get(offset..offset + DATAGRAM_HEADER_LEN)
                .ok_or(FrameError::DatagramTruncated { offset })?;
            let flags = le16(header, field::FLAGS.start);
            let len = usize::from(flags & LEN_MASK);
            let end = offset + DATAGRAM_HEADER_LEN + len + WKC_LEN;
            if end > payload.len() {
                return Err(FrameError::DatagramTruncated { offset });
            }
            if flags & MORE_FOLLOWS == 0 {
                if end != payload.len() {
                    return Err(FrameError::ChainMismatch { offset: end });
                }
                return Ok(());
            }
            if end == payload.len() {
                return Err(FrameError::ChainMismatch { offset: end });
            }
            offset = end;
        }
    }

    /// Destination MAC address.
    pub fn dst_mac(&self) -> [u8; 6] {
        let mut m = [0u8; 6];
        m.copy_from_slice(&self.buffer.as_ref()[field::DST]);
        m
    }

    /// Source MAC address.
    pub fn src_mac(&self) -> [u8; 6] {
        let mut m = [0u8; 6];
        m.copy_from_slice(&self.buffer.as_ref()[field::SRC]);
        m
    }

    /// The EtherCAT payload: the datagram chain, without Ethernet padding.
    pub fn payload(&self) -> &[u8] {
        let start = ETHERNET_HEADER_LEN + ECAT_HEADER_LEN;
        &self.buffer.as_ref()[start..start + self.payload_len]
    }

    /// The datagrams, in frame order.
    pub fn datagrams(&self) -> Datagrams<'_> {
        Datagrams {
            payload: self.payload(),
            offset: 0,
        }
    }

    /// Byte offsets (within the whole frame) of every datagram's start, in frame order.
    pub fn datagram_offsets(&self) -> impl Iterator<Item = usize> + '_ {
        let base = ETHERNET_HEADER_LEN + ECAT_HEADER_LEN;
        DatagramOffsets {
            payload: self.payload(),
            offset: 0,
        }
        .map(move |o| o + base)
    }

    /// The underlying buffer.
    pub fn into_inner(self) -> T {
        self.buffer
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> EthercatFrame<T> {
    /// Sets the source MAC address.
    pub fn set_src_mac(&mut self, mac: [u8; 6]) {
        self.buffer.as_mut()[field::SRC].copy_from_slice(&mac);
    }

    /// The datagram starting at frame byte `offset` (one of [`datagram_offsets`]), mutable.
    ///
    /// [`datagram_offsets`]: Self::datagram_offsets
    pub fn datagram_at_mut(&mut self, offset: usize) -> Option<Datagram<&mut [u8]>> {
        let b = self.buffer.as_mut();
        let flags = le16(b, offset + field::FLAGS.start);
        let end = offset + DATAGRAM_HEADER_LEN + usize::from(flags & LEN_MASK) + WKC_LEN;
        let slice = b.get_mut(offset..end)?;
        Datagram::new_checked(slice).ok()
    }
}

struct DatagramOffsets<'a> {
    payload: &'a [u8],
    offset: usize,
}

impl Iterator for DatagramOffsets<'_> {
    type Item = usize;

    fn next(&mut self) -> Option<usize> {
        let start = self.offset;
        let header = self.payload.get(start..start + DATAGRAM_HEADER_LEN)?;
        let flags = le16(header, field::FLAGS.start);
        let end = start + DATAGRAM_HEADER_LEN + usize::from(flags & LEN_MASK) + WKC_LEN;
        // Past the end once the chain is over: the next `get` finds nothing.
        self.offset = if flags & MORE_FOLLOWS != 0 {
            end
        } else {
            self.payload.len()
        };
        if end > self.payload.len() {
            return None;
        }
        Some(start)
    }
}

/// Iterator over the datagrams of a checked frame.
pub struct Datagrams<'a> {
    payload: &'a [u8],
    offset: usize,
}

impl<'a> Iterator for Datagrams<'a> {
    type Item = Datagram<&'a [u8]>;

    fn next(&mut self) -> Option<Self::Item> {
        let start = self.offset;
        let header = self.payload.get(start..start + DATAGRAM_HEADER_LEN)?;
        let flags = le16(header, field::FLAGS.start);
        let end = start + DATAGRAM_HEADER_LEN + usize::from(flags & LEN_MASK) + WKC_LEN;
        let d = Datagram::new_checked(self.payload.get(start..end)?).ok()?;
        self.offset = if d.more_follows() {
            end
        } else {
            self.payload.len()
        };
        Some(d)
    }
}

/// One datagram (header, data, working counter) as a view of exactly its bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Datagram<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> Datagram<T> {
    /// Checks that `buffer` is a header plus the data length it declares plus the WKC, and no
    /// more.
    pub fn new_checked(buffer: T) -> Result<Self, FrameError> {
        let b = buffer.as_ref();
        if b.len() < DATAGRAM_HEADER_LEN + WKC_LEN {
            return Err(FrameError::DatagramTruncated { offset: 0 });
        }
        let len = usize::from(le16(b, field::FLAGS.start) & LEN_MASK);
        if b.len() != DATAGRAM_HEADER_LEN + len + WKC_LEN {
            return Err(FrameError::DatagramTruncated { offset: 0 });
        }
        Ok(Self { buffer })
    }

    fn b(&self) -> &[u8] {
        self.buffer.as_ref()
    }

    /// Command.
    pub fn command(&self) -> Command {
        Command::from(self.b()[field::CMD])
    }

    /// Index (the master's tag; an ESC never changes it).
    pub fn index(&self) -> u8 {
        self.b()[field::IDX]
    }

    /// ADP: position (auto-increment), configured station address, or 0 for broadcasts.
    pub fn adp(&self) -> u16 {
        le16(self.b(), field::ADP.start)
    }

    /// ADO: register or memory offset in the addressed ESC.
    pub fn ado(&self) -> u16 {
        le16(self.b(), field::ADO.start)
    }

    /// The 32-bit logical address (LRD/LWR/LRW).
    pub fn logical_address(&self) -> u32 {
        let b = &self.b()[field::LOGICAL];
        u32::from_le_bytes([b[0], b[1], b[2], b[3]])
    }

    /// Data length, bytes.
    pub fn data_len(&self) -> usize {
        usize::from(le16(self.b(), field::FLAGS.start) & LEN_MASK)
    }

    /// The circulating-frame bit.
    pub fn circulating(&self) -> bool {
        le16(self.b(), field::FLAGS.start) & CIRCULATING != 0
    }

    /// Whether another datagram follows in the frame.
    pub fn more_follows(&self) -> bool {
        le16(self.b(), field::FLAGS.start) & MORE_FOLLOWS != 0
    }

    /// The IRQ field.
    pub fn irq(&self) -> u16 {
        le16(self.b(), field::IRQ.start)
    }

    /// The data.
    pub fn data(&self) -> &[u8] {
        let len = self.data_len();
        &self.b()[DATAGRAM_HEADER_LEN..DATAGRAM_HEADER_LEN + len]
    }

    /// The working counter.
    pub fn wkc(&self) -> u16 {
        le16(self.b(), DATAGRAM_HEADER_LEN + self.data_len())
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> Datagram<T> {
    /// Sets ADP (each ESC increments it for position and broadcast addressing).
    pub fn set_adp(&mut self, adp: u16) {
        self.buffer.as_mut()[field::ADP].copy_from_slice(&adp.to_le_bytes());
    }

    /// Sets the IRQ field.
    pub fn set_irq(&mut self, irq: u16) {
        self.buffer.as_mut()[field::IRQ].copy_from_slice(&irq.to_le_bytes());
    }

    /// The data, mutable.
    pub fn data_mut(&mut self) -> &mut [u8] {
        let len = self.data_len();
        &mut self.buffer.as_mut()[DATAGRAM_HEADER_LEN..DATAGRAM_HEADER_LEN + len]
    }

    /// Sets the working counter.
    pub fn set_wkc(&mut self, wkc: u16) {
        let at = DATAGRAM_HEADER_LEN + self.data_len();
        self.buffer.as_mut()[at..at + WKC_LEN].copy_from_slice(&wkc.to_le_bytes());
    }
}

/// Builds one datagram's bytes (for tests and tools): header, `data`, WKC.
pub fn emit_datagram(
    out: &mut Vec<u8>,
    command: Command,
    index: u8,
    address: u32,
    data: &[u8],
    more_follows: bool,
    wkc: u16,
) {
    let len = data.len().min(MAX_DATAGRAM_LEN);
    out.push(u8::from(command));
    out.push(index);
    out.extend_from_slice(&address.to_le_bytes());
    let flags = (len as u16) | if more_follows { MORE_FOLLOWS } else { 0 };
    out.extend_from_slice(&flags.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out.extend_from_slice(&data[..len]);
    out.extend_from_slice(&wkc.to_le_bytes());
}

/// Builds a whole frame (for tests and tools): Ethernet header from `src` to broadcast,
/// EtherCAT header, then the already-emitted datagram chain.
pub fn emit_frame(src: [u8; 6], datagrams: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(ETHERNET_HEADER_LEN + ECAT_HEADER_LEN + datagrams.len());
    out.extend_from_slice(&[0xFF; 6]);
    out.extend_from_slice(&src);
    out.extend_from_slice(&ETHERTYPE_ETHERCAT.to_be_bytes());
    let len = (datagrams.len() as u16) & LEN_MASK;
    out.extend_from_slice(&(len | (u16::from(ECAT_TYPE_DLPDU) << 12)).to_le_bytes());
    out.extend_from_slice(datagrams);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const SRC: [u8; 6] = [0x10; 6];

    fn one(command: Command, address: u32, data: &[u8]) -> Vec<u8> {
        let mut d = Vec::new();
        emit_datagram(&mut d, command, 7, address, data, false, 0);
        emit_frame(SRC, &d)
    }

    #[test]
    fn parses_a_chain_of_two() {
        let mut d = Vec::new();
        emit_datagram(&mut d, Command::Brd, 1, 0x0000_0000, &[0], true, 0);
        emit_datagram(&mut d, Command::Fprd, 2, 0x0130_1000, &[0, 0], false, 3);
        let mut f = emit_frame(SRC, &d);
        f.extend_from_slice(&[0; 20]); // Ethernet padding is allowed
        let frame = EthercatFrame::new_checked(&f[..]).unwrap();
        let ds: Vec<_> = frame.datagrams().collect();
        assert_eq!(ds.len(), 2);
        assert_eq!(ds[0].command(), Command::Brd);
        assert!(ds[0].more_follows());
        assert_eq!(ds[1].command(), Command::Fprd);
        assert_eq!(ds[1].index(), 2);
        assert_eq!(ds[1].adp(), 0x1000);
        assert_eq!(ds[1].ado(), 0x0130);
        assert_eq!(ds[1].data(), &[0, 0]);
        assert_eq!(ds[1].wkc(), 3);
        assert_eq!(
            frame.datagram_offsets().collect::<Vec<_>>(),
            vec![16, 16 + 13]
        );
    }

    #[test]
    fn malformed_frames_have_typed_errors() {
        assert_eq!(
            EthercatFrame::new_checked(&[0u8; 10][..]),
            Err(FrameError::TooShort { len: 10 })
        );
        let mut f = one(Command::Brd, 0, &[0]);
        f[12] = 0x08;
        f[13] = 0x00;
        assert_eq!(
            EthercatFrame::new_checked(&f[..]),
            Err(FrameError::NotEthercat { ethertype: 0x0800 })
        );
        let mut f = one(Command::Brd, 0, &[0]);
        f[15] = (f[15] & 0x0F) | 0x40; // type 4: network variables
        assert_eq!(
            EthercatFrame::new_checked(&f[..]),
            Err(FrameError::UnsupportedType { frame_type: 4 })
        );
        let f = one(Command::Brd, 0, &[0]);
        let short = &f[..f.len() - 1];
        assert_eq!(
            EthercatFrame::new_checked(short),
            Err(FrameError::LengthBeyondFrame {
                claimed: 13,
                available: 12
            })
        );
        // A datagram whose length runs past the EtherCAT length.
        let mut f = one(Command::Brd, 0, &[0, 0, 0, 0]);
        f[16 + 6] = 40;
        assert_eq!(
            EthercatFrame::new_checked(&f[..]),
            Err(FrameError::DatagramTruncated { offset: 0 })
        );
        // "More follows" on the last datagram.
        let mut f = one(Command::Brd, 0, &[0]);
        f[16 + 7] |= 0x80;
        assert_eq!(
            EthercatFrame::new_checked(&f[..]),
            Err(FrameError::ChainMismatch { offset: 13 })
        );
        // Chain ends before the header's length does.
        let mut d = Vec::new();
        emit_datagram(&mut d, Command::Brd, 1, 0, &[0], false, 0);
        d.extend_from_slice(&[0; 4]);
        let f = emit_frame(SRC, &d);
        assert_eq!(
            EthercatFrame::new_checked(&f[..]),
            Err(FrameError::ChainMismatch { offset: 13 })
        );
        // Zero length.
        let f = emit_frame(SRC, &[]);
        assert_eq!(EthercatFrame::new_checked(&f[..]), Err(FrameError::Empty));
    }

    #[test]
    fn mutators_touch_only_their_fields() {
        let mut f = one(Command::Aprd, 0xFFFF_0000, &[1, 2]);
        let mut frame = EthercatFrame::new_checked(&mut f[..]).unwrap();
        frame.set_src_mac([0x12, 0x10, 0x10, 0x10, 0x10, 0x10]);
        let mut d = frame.datagram_at_mut(16).unwrap();
        d.set_adp(0x0001);
        d.data_mut()[0] = 9;
        d.set_wkc(1);
        assert_eq!(d.adp(), 1);
        assert_eq!(d.data(), &[9, 2]);
        assert_eq!(d.wkc(), 1);
        assert_eq!(d.ado(), 0xFFFF);
        let frame = EthercatFrame::new_checked(&f[..]).unwrap();
        assert_eq!(frame.src_mac()[0], 0x12);
        assert_eq!(frame.dst_mac(), [0xFF; 6]);
    }

    #[test]
    fn command_codes_round_trip() {
        for c in 0..=255u8 {
            assert_eq!(u8::from(Command::from(c)), c);
        }
        assert!(Command::Lrw.is_logical());
        assert!(!Command::Fprd.is_logical());
    }
}
