//! The PT ("packet type") byte, docs/gp9.md §1 (DS Tables 10/11).

/// Bit 7: a data section follows the address.
const HAS_DATA: u8 = 0x80;
/// Bit 6: the data section holds `batch_length` consecutive registers.
const IS_BATCH: u8 = 0x40;
/// Bits 5..2: batch length in registers.
const BATCH_SHIFT: u8 = 2;
const BATCH_MASK: u8 = 0x0F;
/// Bit 1: the address is in the hidden (factory) register space.
const HIDDEN: u8 = 0x02;
/// Bit 0: set by the device in a COMMAND_FAILED answer.
const COMMAND_FAILED: u8 = 0x01;

/// A decoded PT byte. Every byte decodes; [`PacketType::is_valid`] tells whether it describes a
/// packet the protocol allows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct PacketType {
    /// A data section is present (a write from the host, or a data reply from the device).
    pub has_data: bool,
    /// The packet covers `batch_length` consecutive registers from its address.
    pub is_batch: bool,
    /// Batch length in registers, 0..=15 (only meaningful with `is_batch`).
    pub batch_length: u8,
    /// The address refers to the hidden register space; hosts leave this clear.
    pub hidden: bool,
    /// Command Failed, set only by the device.
    pub command_failed: bool,
}

impl PacketType {
    /// PT 0x00: a single-register read request, a command, or a COMMAND_COMPLETE answer.
    pub const PLAIN: PacketType = PacketType {
        has_data: false,
        is_batch: false,
        batch_length: 0,
        hidden: false,
        command_failed: false,
    };

    /// Decodes a PT byte.
    pub const fn from_byte(b: u8) -> Self {
        Self {
            has_data: b & HAS_DATA != 0,
            is_batch: b & IS_BATCH != 0,
            batch_length: (b >> BATCH_SHIFT) & BATCH_MASK,
            hidden: b & HIDDEN != 0,
            command_failed: b & COMMAND_FAILED != 0,
        }
    }

    /// Encodes the PT byte; a batch length above 15 is truncated to its low 4 bits.
    pub const fn to_byte(self) -> u8 {
        let mut b = 0;
        if self.has_data {
            b |= HAS_DATA;
        }
        if self.is_batch {
            b |= IS_BATCH;
        }
        b |= (self.batch_length & BATCH_MASK) << BATCH_SHIFT;
        if self.hidden {
            b |= HIDDEN;
        }
        if self.command_failed {
            b |= COMMAND_FAILED;
        }
        b
    }

    /// A PT for `count` registers (1 = non-batch, 2..=15 = batch), with or without data.
    pub const fn for_registers(has_data: bool, count: u8) -> Self {
        Self {
            has_data,
            is_batch: count > 1,
            batch_length: if count > 1 { count & BATCH_MASK } else { 0 },
            hidden: false,
            command_failed: false,
        }
    }

    /// Number of registers the packet covers (read, written or carried): the batch length for a
    /// batch, else 1. A batch of length 0 is invalid and reports 0.
    pub const fn register_count(self) -> u8 {
        if self.is_batch {
            self.batch_length
        } else {
            1
        }
    }

    /// Bytes of the data section: 0 without data, else 4 per register (docs/gp9.md §1 layout).
    pub const fn data_len(self) -> usize {
        if self.has_data {
            self.register_count() as usize * crate::gp9::REGISTER_LEN
        } else {
            0
        }
    }

    /// Whole packet length in bytes, header and checksum included.
    pub const fn packet_len(self) -> usize {
        crate::gp9::MIN_PACKET_LEN + self.data_len()
    }

    /// False for a batch of length 0, which DS p.20 forbids.
    pub const fn is_valid(self) -> bool {
        !(self.is_batch && self.batch_length == 0)
    }
}

impl From<u8> for PacketType {
    fn from(b: u8) -> Self {
        Self::from_byte(b)
    }
}

impl From<PacketType> for u8 {
    fn from(pt: PacketType) -> u8 {
        pt.to_byte()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_byte_round_trips() {
        for b in 0..=255u8 {
            assert_eq!(PacketType::from_byte(b).to_byte(), b);
        }
    }

    #[test]
    fn euler_broadcast_pt_is_data_batch_of_three() {
        let pt = PacketType::from_byte(0xCC);
        assert!(pt.has_data && pt.is_batch);
        assert_eq!(pt.batch_length, 3);
        assert_eq!(pt.packet_len(), 19);
        assert!(!PacketType::from_byte(0xC0).is_valid());
        assert_eq!(PacketType::from_byte(0x4C).data_len(), 0);
    }
}
