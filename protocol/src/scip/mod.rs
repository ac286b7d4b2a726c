//! Hokuyo SCIP 2.0 as the URG-04LX(-UG01) speaks it (docs/scip.md), both directions, no heap.
//!
//! - [`checksum`]: the 6-bit line sum (docs/scip.md §1 "Checksum").
//! - [`encoding`]: the 2-, 3- and 4-character value encodings (docs/scip.md §1 "Encodings").
//! - [`status`]: status codes, unknown ones kept.
//! - [`command`]: requests (host to sensor): parse and encode, with the optional `;tag`.
//! - [`response`]: replies (sensor to host): a checked view over one whole reply, and an encoder.
//! - [`framer`]: streaming framers: [`framer::ReplyFramer`] cuts the sensor's byte stream into
//!   whole replies (host side); [`framer::RequestSplitter`] cuts the host's bytes into request
//!   lines (device side).
//!
//! Every parser takes hostile bytes: none panics, each returns a small `Copy` error that carries
//! numbers. Every encoder writes into a caller's `&mut [u8]`, returns the length written, and
//! reports [`EncodeError::BufferTooShort`] instead of truncating.

pub mod checksum;
pub mod command;
pub mod encoding;
pub mod framer;
pub mod response;
pub mod status;

pub use checksum::{line_sum_ok, sum};
pub use command::{Command, Request, RequestError, ScanRange, Tag, MAX_TAG_LEN};
pub use encoding::{decode, encode, Encoding, EncodingError};
pub use framer::{
    FramerError, LineError, ReplyFramer, RequestSplitter, MAX_LINE_LEN, MAX_REPLY_LEN,
    MAX_REQUEST_LINE_LEN,
};
pub use response::{
    countdown_echo, Body, InfoLine, Lines, Reply, ReplyError, ReplyPacket, ReplyRepr, ScanData,
    DATA_LINE_CHARS,
};
pub use status::{Status, StatusLine};

/// Why an encoder could not write its output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodeError {
    /// The output buffer holds `got` bytes but `needed` are required.
    BufferTooShort {
        /// Bytes the output needs.
        needed: usize,
        /// Bytes the buffer has.
        got: usize,
    },
    /// `value` does not fit the field or encoding, whose largest value is `max`.
    ValueTooLarge {
        /// The value offered.
        value: u32,
        /// The largest value the field can carry.
        max: u32,
    },
    /// A string (echo, tag, info name or value) holds a byte that would break the framing
    /// (LF, CR, or `;` where the format forbids it).
    InvalidByte {
        /// The offending byte.
        byte: u8,
    },
    /// The echo given to [`countdown_echo`] is not that of an MD/MS request.
    NotAStreamEcho,
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::BufferTooShort { needed, got } => {
                write!(f, "SCIP output needs {needed} bytes, the buffer has {got}")
            }
            Self::ValueTooLarge { value, max } => {
                write!(f, "value {value} does not fit a SCIP field (largest {max})")
            }
            Self::InvalidByte { byte } => {
                write!(f, "byte {byte:#04x} would break the SCIP framing")
            }
            Self::NotAStreamEcho => f.write_str("the echo is not that of an MD/MS request"),
        }
    }
}

impl core::error::Error for EncodeError {}

/// Copies `src` into `out` at `*pos`, advancing `*pos`; the caller has checked the length.
pub(crate) fn put(out: &mut [u8], pos: &mut usize, src: &[u8]) -> Result<(), EncodeError> {
    let end = *pos + src.len();
    let got = out.len();
    let dst = out
        .get_mut(*pos..end)
        .ok_or(EncodeError::BufferTooShort { needed: end, got })?;
    dst.copy_from_slice(src);
    *pos = end;
    Ok(())
}

/// Fails with [`EncodeError::BufferTooShort`] unless `out` holds `needed` bytes.
pub(crate) fn ensure_len(out: &[u8], needed: usize) -> Result<(), EncodeError> {
    if out.len() < needed {
        Err(EncodeError::BufferTooShort {
            needed,
            got: out.len(),
        })
    } else {
        Ok(())
    }
}

/// Writes `value` as `width` decimal digits, most significant first.
pub(crate) fn put_decimal(
    out: &mut [u8],
    pos: &mut usize,
    value: u32,
    width: usize,
) -> Result<(), EncodeError> {
    let max = 10u32
        .checked_pow(width as u32)
        .map(|p| p - 1)
        .unwrap_or(u32::MAX);
    if value > max {
        return Err(EncodeError::ValueTooLarge { value, max });
    }
    let mut digits = [b'0'; 10];
    let mut v = value;
    let width = width.min(digits.len());
    for d in digits[..width].iter_mut().rev() {
        *d = b'0' + (v % 10) as u8;
        v /= 10;
    }
    put(out, pos, &digits[..width])
}
