//! Capture files: every byte on every link of one simulated mission, with its direction and
//! simulated time, plus the run's parameters (`rota-sim run --capture PATH`, read back by
//! `rota-sim replay`, see [`crate::replay`]). The format is also described, with examples, in
//! `docs/capture-format.md`.
//!
//! # Layout
//!
//! All integers are little-endian. A file is a 12-byte header followed by records:
//!
//! ```text
//! file header (12 bytes)
//!  0                       8          10         12
//! +-----------------------+----------+----------+
//! | magic "ROTACAP\0"     | version  | flags    |   version = 1, flags = 0
//! +-----------------------+----------+----------+
//!
//! record (20 + n bytes)
//!  0      1      2      3      4                 12         16           16+n      20+n
//! +------+------+------+------+-----------------+----------+------------+---------+
//! | kind | link | dir  | sub  | time (u64, µs)  | n (u32)  | payload    | CRC-32  |
//! +------+------+------+------+-----------------+----------+------------+---------+
//! ```
//!
//! The CRC is CRC-32/ISO-HDLC (the zip/Ethernet CRC) over the record's bytes `0 .. 16 + n`, so a
//! flipped bit anywhere in a record, its header included, makes the record fail. `n` is at most
//! [`MAX_PAYLOAD`].
//!
//! | kind | meaning | link, dir, sub, time | payload |
//! |---|---|---|---|
//! | 1 | parameters (first record, exactly once) | 0, 0, 0, 0 | UTF-8 `key=value` lines ([`CaptureParams`]) |
//! | 2 | link data | see below | see below |
//! | 3 | end (last record, exactly once) | 0, 0, 0, last cycle's time | u64: number of records before it |
//!
//! Link data: `link` 1 = URG, 2 = GP9, 3 = base; `dir` 0 = firmware → device, 1 = device →
//! firmware; `time` is the simulated time of the cycle the bytes crossed in (µs since the start),
//! never decreasing from one record to the next.
//!
//! | link | sub | dir | payload |
//! |---|---|---|---|
//! | 1, 2 | 0 | 0 or 1 | serial bytes, in the order they crossed (consecutive chunks of one link, direction and cycle are merged) |
//! | 3 | 1 | 0 | process-data exchange: 4 × 5 command bytes, wheels FL, FR, BL, BR (docs/youbot.md §1.2) |
//! | 3 | 2 | 1 | its answer: 4 × 16 status bytes, same wheel order |
//! | 3 | 3 | 0 | mailbox request: wheel (u32, 0..4 = FL, FR, BL, BR), 8 TMCL request bytes (docs/youbot.md §1.7) |
//! | 3 | 4 | 1 | its answer: 8 TMCL reply bytes |
//! | 3 | 5 | 1 | the answer was a link error: code (u8), a (u32), b (u32), see [`LinkErrorKind`](rota_firmware::drivers::base::LinkErrorKind) |
//!
//! Every base request record (sub 1 or 3) is followed directly by its answer (sub 2 or 5, and 4
//! or 5 respectively) with the same time. Error codes: 1 transport, 2 working counter (a =
//! expected, b = received), 3 not operational, 4 mailbox timeout; 5 is reserved (it was "invalid
//! wheel", which no link can report since the firmware names wheels by
//! [`Wheel`](rota_firmware::drivers::base::Wheel); no capture ever held one).
//!
//! A missing end record (a truncated file), a CRC mismatch, an unknown code, a payload of the
//! wrong length, a wheel number of 4 or more, time running backwards or bytes after the end record make the whole file
//! damaged ([`CaptureError`], with the record index and byte offset); a damaged file is never
//! replayed.
//!
//! # Writing
//!
//! [`CaptureWriter`] buffers records and hands out [`LinkTaps`](crate::link::LinkTaps) for the
//! runner: byte [`Tap`](crate::link::Tap)s for the URG and GP9
//! [`ByteLink`](crate::link::ByteLink)s, a [`BaseTap`](crate::link::BaseTap) that the runner's
//! [`TappedBase`](crate::link::TappedBase) reports every base transaction to, and the shared
//! simulated clock the runner sets at the start of each cycle so records carry their cycle's
//! time.

mod error;
mod format;
mod link_error;
mod params;
mod reader;
mod record;
mod writer;

pub use error::CaptureError;
pub use format::{
    base_sub, CaptureLink, EXCHANGE_LEN, FILE_HEADER_LEN, FORMAT_VERSION, LINK_ERROR_LEN, MAGIC,
    MAILBOX_REQUEST_LEN, MAX_FILE_LEN, MAX_PARAMS_LEN, MAX_PAYLOAD, RECORD_CRC, RECORD_CRC_LEN,
    RECORD_HEADER_LEN, STATUSES_LEN, WORLD_HASH,
};
pub use link_error::{decode_link_error, encode_link_error};
pub use params::{CaptureParams, ParamsError};
pub use reader::{read_capture, read_capture_file, Capture, Event, EventKind};
pub use record::{encode_record, fix_record_crc, record_spans};
pub use writer::CaptureWriter;

#[cfg(test)]
mod tests;
