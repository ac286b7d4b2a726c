//! [`CaptureError`]: why a capture file is damaged or unreadable.

use super::params::ParamsError;
use std::fmt;
use std::io;

/// Why a capture file is damaged or unreadable. `record` is the 0-based record index and
/// `offset` the byte offset (in the file) of that record's first byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CaptureError {
    /// The file could not be read.
    Io(io::ErrorKind),
    /// The file is larger than [`MAX_FILE_LEN`](super::MAX_FILE_LEN).
    TooLarge {
        /// Its length, bytes.
        len: u64,
    },
    /// The path is not a regular file (a FIFO, a device such as `/dev/zero`, a directory); it
    /// was not read.
    NotRegularFile,
    /// The file does not start with [`MAGIC`](super::MAGIC).
    BadMagic,
    /// A format version this reader does not know, or non-zero header flags.
    UnsupportedVersion {
        /// The version field.
        version: u16,
        /// The flags field.
        flags: u16,
    },
    /// The file ends inside a record, or before the end record.
    Truncated {
        /// The record that is incomplete or missing.
        record: u64,
        /// Where it starts (the file's length if it is missing altogether).
        offset: u64,
    },
    /// A record's stored CRC does not match its bytes.
    BadCrc {
        /// Record index.
        record: u64,
        /// Record offset.
        offset: u64,
        /// CRC stored in the file.
        stored: u32,
        /// CRC of the record's bytes.
        computed: u32,
    },
    /// A record's length field exceeds [`MAX_PAYLOAD`](super::MAX_PAYLOAD) (or
    /// [`MAX_PARAMS_LEN`](super::MAX_PARAMS_LEN)).
    TooLong {
        /// Record index.
        record: u64,
        /// Record offset.
        offset: u64,
        /// The length field.
        len: u32,
    },
    /// A record's kind, link, direction or subtype is not one this format defines, or does not
    /// fit where it stands (a parameters record later in the file, a base answer without its
    /// request, ...).
    BadRecord {
        /// Record index.
        record: u64,
        /// Record offset.
        offset: u64,
        /// The four code bytes: kind, link, dir, sub.
        codes: [u8; 4],
    },
    /// A record's payload has the wrong length or content for its type.
    BadPayload {
        /// Record index.
        record: u64,
        /// Record offset.
        offset: u64,
        /// The payload's length.
        len: u32,
    },
    /// The parameters record does not parse.
    BadParams {
        /// Where it starts.
        offset: u64,
        /// What is wrong.
        error: ParamsError,
    },
    /// A record's time is before the previous record's, or after the end record's.
    TimeBackwards {
        /// Record index.
        record: u64,
        /// Record offset.
        offset: u64,
        /// Its time, µs.
        time_us: u64,
        /// The previous record's time, µs.
        previous_us: u64,
    },
    /// The end record's count does not match the records before it.
    BadCount {
        /// Record index of the end record.
        record: u64,
        /// Its offset.
        offset: u64,
        /// The count it holds.
        stored: u64,
    },
    /// Bytes follow the end record.
    TrailingBytes {
        /// Offset of the first of them.
        offset: u64,
    },
}

impl fmt::Display for CaptureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Io(k) => write!(f, "cannot read: {k}"),
            Self::TooLarge { len } => write!(f, "file too large ({len} bytes)"),
            Self::NotRegularFile => write!(f, "not a regular file (not read)"),
            Self::BadMagic => write!(f, "not a Rota capture (bad magic)"),
            Self::UnsupportedVersion { version, flags } => {
                write!(f, "unsupported format version {version} (flags {flags:#06x})")
            }
            Self::Truncated { record, offset } => {
                write!(f, "damaged: truncated at record {record} (byte offset {offset})")
            }
            Self::BadCrc {
                record,
                offset,
                stored,
                computed,
            } => write!(
                f,
                "damaged: record {record} at byte offset {offset}: CRC mismatch (stored {stored:#010x}, computed {computed:#010x})"
            ),
            Self::TooLong {
                record,
                offset,
                len,
            } => write!(
                f,
                "damaged: record {record} at byte offset {offset}: length {len} too large"
            ),
            Self::BadRecord {
                record,
                offset,
                codes,
            } => write!(
                f,
                "damaged: record {record} at byte offset {offset}: unexpected record type {codes:?}"
            ),
            Self::BadPayload {
                record,
                offset,
                len,
            } => write!(
                f,
                "damaged: record {record} at byte offset {offset}: bad payload ({len} bytes)"
            ),
            Self::BadParams { offset, error } => {
                write!(f, "damaged: parameters record at byte offset {offset}: {error}")
            }
            Self::TimeBackwards {
                record,
                offset,
                time_us,
                previous_us,
            } => write!(
                f,
                "damaged: record {record} at byte offset {offset}: time {time_us} µs before {previous_us} µs"
            ),
            Self::BadCount {
                record,
                offset,
                stored,
            } => write!(
                f,
                "damaged: end record {record} at byte offset {offset} counts {stored} records, the file has {record}"
            ),
            Self::TrailingBytes { offset } => {
                write!(f, "damaged: bytes after the end record at byte offset {offset}")
            }
        }
    }
}

impl std::error::Error for CaptureError {}
