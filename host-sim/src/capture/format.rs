//! The capture format's fixed numbers: header and record sizes, limits, the CRCs, record kinds,
//! base record subtypes and link codes (the layout is drawn in the module docs of
//! [`crate::capture`]).

use crate::link::Direction;
use crc::{Crc, CRC_32_ISO_HDLC, CRC_64_XZ};
use rota_firmware::drivers::base::{STATUS_LEN, WHEELS};
use rota_protocol::youbot::WHEEL_COMMAND_LEN;

/// The file's first 8 bytes.
pub const MAGIC: [u8; 8] = *b"ROTACAP\0";
/// The format version this module writes and reads.
pub const FORMAT_VERSION: u16 = 1;
/// Bytes of the file header.
pub const FILE_HEADER_LEN: usize = 12;
/// Bytes of a record header (kind, link, dir, sub, time, length).
pub const RECORD_HEADER_LEN: usize = 16;
/// Bytes of a record's CRC.
pub const RECORD_CRC_LEN: usize = 4;
/// Longest record payload, bytes (the writer splits longer chunks).
pub const MAX_PAYLOAD: usize = 1 << 20;
/// Longest parameters payload, bytes.
pub const MAX_PARAMS_LEN: usize = 64 << 10;
/// Largest capture file [`read_capture_file`](super::read_capture_file) accepts, bytes (a
/// 15-minute mission is about 30 MB).
pub const MAX_FILE_LEN: u64 = 1 << 32;

/// The record CRC: CRC-32/ISO-HDLC.
pub const RECORD_CRC: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);
/// The world-file hash: CRC-64/XZ of the file's bytes (identifies the file; not a security hash).
pub const WORLD_HASH: Crc<u64> = Crc::<u64>::new(&CRC_64_XZ);

/// Record kinds (byte 0 of a record).
pub(super) mod kind {
    pub const PARAMS: u8 = 1;
    pub const DATA: u8 = 2;
    pub const END: u8 = 3;
}

/// Base record subtypes (byte 3 of a base record).
pub mod base_sub {
    /// Exchange: 4 × 5 command bytes (firmware → base).
    pub const EXCHANGE: u8 = 1;
    /// Exchange answer: 4 × 16 status bytes.
    pub const STATUSES: u8 = 2;
    /// Mailbox request: wheel (u32 LE) and 8 request bytes.
    pub const MAILBOX_REQUEST: u8 = 3;
    /// Mailbox answer: 8 reply bytes.
    pub const MAILBOX_REPLY: u8 = 4;
    /// The answer was a link error: code, a, b.
    pub const LINK_ERROR: u8 = 5;
}

/// Payload bytes of an exchange record.
pub const EXCHANGE_LEN: usize = WHEELS * WHEEL_COMMAND_LEN;
/// Payload bytes of a statuses record.
pub const STATUSES_LEN: usize = WHEELS * STATUS_LEN;
/// Payload bytes of a mailbox-request record.
pub const MAILBOX_REQUEST_LEN: usize = 4 + 8;
/// Payload bytes of a link-error record.
pub const LINK_ERROR_LEN: usize = 1 + 4 + 4;

/// A link in a capture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CaptureLink {
    /// The URG-04LX serial link (SCIP 2.0).
    Urg,
    /// The GP9 serial link.
    Gp9,
    /// The youBot base (process data and mailbox).
    Base,
}

impl CaptureLink {
    /// The link's code in a record (byte 1).
    pub fn code(self) -> u8 {
        match self {
            Self::Urg => 1,
            Self::Gp9 => 2,
            Self::Base => 3,
        }
    }

    /// The link for a code, if it is one.
    pub fn from_code(code: u8) -> Option<Self> {
        match code {
            1 => Some(Self::Urg),
            2 => Some(Self::Gp9),
            3 => Some(Self::Base),
            _ => None,
        }
    }

    /// Lower-case name used in messages (`urg`, `gp9`, `base`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Urg => "urg",
            Self::Gp9 => "gp9",
            Self::Base => "base",
        }
    }
}

pub(super) fn dir_code(d: Direction) -> u8 {
    match d {
        Direction::ToDevice => 0,
        Direction::ToHost => 1,
    }
}
