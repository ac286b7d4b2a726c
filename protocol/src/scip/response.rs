//! Replies, sensor to host (docs/scip.md §1 "Response", "Data blocks"; §2 MD/MS):
//!
//! ```text
//! <request line echoed>\n
//! <2-char status><sum>\n          (SCIP 1.1: one character, no sum)
//! [<payload><sum>\n ...]
//! \n
//! ```

use super::checksum::{line_sum_ok, sum, sum_accepted};
use super::encoding::{decode, encode, Encoding, EncodingError};
use super::status::{Status, StatusLine};
use super::{ensure_len, put, EncodeError};

/// Encoded characters per data line before its sum (docs/scip.md §1 "Data blocks").
pub const DATA_LINE_CHARS: usize = 64;

/// One `NAME:value;S` line of a VV, PP or II reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct InfoLine<'a> {
    /// The name before `:`, e.g. `DMIN`.
    pub name: &'a [u8],
    /// The value between `:` and `;`, e.g. `20`.
    pub value: &'a [u8],
}

/// What follows the status line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Body<'a> {
    /// Nothing (QT, BM, errors, the MD/MS acknowledgement...).
    Empty,
    /// Info lines (VV, PP, II); each sum leaves out the `;` (docs/scip.md §1).
    Info(&'a [InfoLine<'a>]),
    /// One 4-character time line, milliseconds (TM1).
    Timestamp(u32),
    /// A timestamp line then the values cut into 64-character lines (GD/GS, MD/MS messages).
    Scan {
        /// Sensor time at step 0 of the scan, milliseconds (24 bits).
        timestamp: u32,
        /// Characters per value.
        encoding: Encoding,
        /// The values, millimetres or error codes (< 20).
        values: &'a [u16],
    },
}

/// A reply to encode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReplyRepr<'a> {
    /// The request line as received, without terminator (for MD/MS scan messages, see
    /// [`countdown_echo`]).
    pub echo: &'a [u8],
    /// The status line.
    pub status: StatusLine,
    /// The payload.
    pub body: Body<'a>,
}

fn data_len(chars: usize) -> usize {
    chars + 2 * chars.div_ceil(DATA_LINE_CHARS)
}

impl ReplyRepr<'_> {
    /// Bytes [`ReplyRepr::emit`] writes.
    pub fn buffer_len(&self) -> usize {
        let status = match self.status {
            StatusLine::Scip2(_) => 4,
            StatusLine::Scip1(_) => 2,
        };
        let body = match self.body {
            Body::Empty => 0,
            Body::Info(lines) => lines.iter().map(|l| l.name.len() + l.value.len() + 4).sum(),
            Body::Timestamp(_) => 6,
            Body::Scan {
                encoding, values, ..
            } => 6 + data_len(values.len() * encoding.chars()),
        };
        self.echo.len() + 1 + status + body + 1
    }

    /// Writes the whole reply, final empty line included; returns the length.
    pub fn emit(&self, out: &mut [u8]) -> Result<usize, EncodeError> {
        let needed = self.buffer_len();
        ensure_len(out, needed)?;
        if let Some(&byte) = self.echo.iter().find(|&&b| b == b'\n' || b == b'\r') {
            return Err(EncodeError::InvalidByte { byte });
        }
        let mut pos = 0;
        put(out, &mut pos, self.echo)?;
        put(out, &mut pos, b"\n")?;
        match self.status {
            StatusLine::Scip2(s) => {
                let code = s.code();
                put(out, &mut pos, &code)?;
                put(out, &mut pos, &[sum(&code), b'\n'])?;
            }
            StatusLine::Scip1(c) => {
                if c == b'\n' || c == b'\r' {
                    return Err(EncodeError::InvalidByte { byte: c });
                }
                put(out, &mut pos, &[c, b'\n'])?;
            }
        }
        match self.body {
            Body::Empty => {}
            Body::Info(lines) => {
                for l in lines {
                    let bad = l
                        .name
                        .iter()
                        .chain(l.value)
                        .find(|&&b| matches!(b, b'\n' | b'\r' | b';'));
                    if let Some(&byte) = bad {
                        return Err(EncodeError::InvalidByte { byte });
                    }
                    let start = pos;
                    put(out, &mut pos, l.name)?;
                    put(out, &mut pos, b":")?;
                    put(out, &mut pos, l.value)?;
                    let s = sum(&out[start..pos]);
                    put(out, &mut pos, &[b';', s, b'\n'])?;
                }
            }
            Body::Timestamp(t) => {
                emit_time_line(out, &mut pos, t)?;
            }
            Body::Scan {
                timestamp,
                encoding,
                values,
            } => {
                emit_time_line(out, &mut pos, timestamp)?;
                let mut in_line = 0;
                let mut line_start = pos;
                for &v in values {
                    let mut chars = [0u8; 4];
                    let n = encode(v.into(), encoding, &mut chars)?;
                    for &c in &chars[..n] {
                        put(out, &mut pos, &[c])?;
                        in_line += 1;
                        if in_line == DATA_LINE_CHARS {
                            let s = sum(&out[line_start..pos]);
                            put(out, &mut pos, &[s, b'\n'])?;
                            in_line = 0;
                            line_start = pos;
                        }
                    }
                }
                if in_line > 0 {
                    let s = sum(&out[line_start..pos]);
                    put(out, &mut pos, &[s, b'\n'])?;
                }
            }
        }
        put(out, &mut pos, b"\n")?;
        Ok(pos)
    }
}

fn emit_time_line(out: &mut [u8], pos: &mut usize, t: u32) -> Result<(), EncodeError> {
    let mut chars = [0u8; 4];
    encode(t, Encoding::Four, &mut chars)?;
    put(out, pos, &chars)?;
    put(out, pos, &[sum(&chars), b'\n'])
}

/// Writes the echo of one MD/MS scan message: `echo` (the request line as sent) with its
/// 2-digit scans field (bytes 13..15) replaced by `remaining`, the scans still to come after
/// this one (docs/scip.md §2 MD/MS: the first of N carries N−1, the last `00`; unlimited stays `00`).
pub fn countdown_echo(echo: &[u8], remaining: u8, out: &mut [u8]) -> Result<usize, EncodeError> {
    let is_stream = matches!(echo, [b'M', b'D' | b'S', ..]) && echo.len() >= 15;
    if !is_stream {
        return Err(EncodeError::NotAStreamEcho);
    }
    if remaining > 99 {
        return Err(EncodeError::ValueTooLarge {
            value: remaining.into(),
            max: 99,
        });
    }
    ensure_len(out, echo.len())?;
    out[..echo.len()].copy_from_slice(echo);
    out[13] = b'0' + remaining / 10;
    out[14] = b'0' + remaining % 10;
    Ok(echo.len())
}

/// Why bytes are not a well-formed reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplyError {
    /// The bytes do not end with the empty line (`"\n\n"`).
    Unterminated,
    /// No status line follows the echo.
    MissingStatus,
    /// The status line has `len` characters; 1 (SCIP 1.1) or 3 are valid.
    BadStatusLength {
        /// Characters in the status line.
        len: usize,
    },
    /// The status sum is wrong.
    StatusChecksum {
        /// The sum received.
        got: u8,
        /// The sum computed.
        expected: u8,
    },
    /// Payload line `line` (0-based, after the status) has a wrong sum or is too short to
    /// carry one.
    LineChecksum {
        /// Index of the payload line.
        line: usize,
    },
    /// An empty line inside the reply, before its end.
    EmptyLine {
        /// Index of the payload line.
        line: usize,
    },
    /// The reply has no timestamp line where one is required.
    MissingTimestamp,
    /// The timestamp line has `len` characters before its sum; 4 are required.
    BadTimestampLength {
        /// Characters before the sum.
        len: usize,
    },
    /// A character could not be decoded.
    Encoding(EncodingError),
    /// The data carries `chars` characters, not a whole number of values.
    PartialValue {
        /// Data characters in the reply.
        chars: usize,
    },
    /// The data holds `values` values, more than the output's `capacity`.
    TooManyValues {
        /// Values in the reply.
        values: usize,
        /// Room in the output.
        capacity: usize,
    },
    /// An info line without `:` or `;`.
    BadInfoLine {
        /// Index of the payload line.
        line: usize,
    },
}

impl From<EncodingError> for ReplyError {
    fn from(e: EncodingError) -> Self {
        ReplyError::Encoding(e)
    }
}

impl core::fmt::Display for ReplyError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::Unterminated => f.write_str("SCIP reply does not end with an empty line"),
            Self::MissingStatus => f.write_str("SCIP reply has no status line"),
            Self::BadStatusLength { len } => {
                write!(f, "SCIP status line of {len} characters (1 or 3 expected)")
            }
            Self::StatusChecksum { got, expected } => write!(
                f,
                "SCIP status sum {:?}, computed {:?}",
                got as char, expected as char
            ),
            Self::LineChecksum { line } => write!(f, "SCIP payload line {line}: bad sum"),
            Self::EmptyLine { line } => {
                write!(
                    f,
                    "SCIP payload line {line} is empty before the reply's end"
                )
            }
            Self::MissingTimestamp => f.write_str("SCIP reply lacks its timestamp line"),
            Self::BadTimestampLength { len } => {
                write!(f, "SCIP timestamp of {len} characters (4 expected)")
            }
            Self::Encoding(e) => write!(f, "SCIP data: {e}"),
            Self::PartialValue { chars } => {
                write!(
                    f,
                    "SCIP data of {chars} characters is not a whole number of values"
                )
            }
            Self::TooManyValues { values, capacity } => {
                write!(f, "SCIP reply holds {values} values, room for {capacity}")
            }
            Self::BadInfoLine { line } => {
                write!(f, "SCIP info line {line} lacks its `:` or `;`")
            }
        }
    }
}

impl core::error::Error for ReplyError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Encoding(e) => Some(e),
            _ => None,
        }
    }
}

/// A checked view over one whole reply, final `"\n\n"` included: the echo, a status line with
/// a correct sum (or a SCIP 1.1 one-character status), and payload lines whose sums all check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reply<'a> {
    echo: &'a [u8],
    status: StatusLine,
    /// Payload lines, each with its LF, without the final empty line.
    payload: &'a [u8],
}

/// Payload lines of a reply, each without its LF (sum included).
#[derive(Debug, Clone)]
pub struct Lines<'a> {
    rest: &'a [u8],
}

impl<'a> Iterator for Lines<'a> {
    type Item = &'a [u8];
    fn next(&mut self) -> Option<&'a [u8]> {
        if self.rest.is_empty() {
            return None;
        }
        let (line, rest) = split_line(self.rest);
        self.rest = rest;
        Some(line)
    }
}

/// Splits at the first LF: (content, after the LF). Without LF, everything is content.
fn split_line(bytes: &[u8]) -> (&[u8], &[u8]) {
    let parsed: nom::IResult<&[u8], &[u8]> = nom::sequence::terminated(
        nom::bytes::complete::take_until("\n"),
        nom::bytes::complete::tag("\n"),
    )(bytes);
    match parsed {
        Ok((rest, line)) => (line, rest),
        Err(_) => (bytes, &[]),
    }
}

impl<'a> Reply<'a> {
    /// Checks `bytes` as one whole reply.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, ReplyError> {
        let inner = bytes
            .strip_suffix(b"\n\n")
            .ok_or(ReplyError::Unterminated)?;
        // `inner` now ends right before the LF of the last non-empty line.
        let (echo, after_echo) = split_line(inner);
        if after_echo.is_empty() && inner.len() == echo.len() {
            return Err(ReplyError::MissingStatus);
        }
        let (status_line, payload_no_last_lf) = split_line(after_echo);
        let status = match *status_line {
            [c] => StatusLine::Scip1(c),
            [a, b, s] => {
                let expected = sum(&[a, b]);
                if !sum_accepted(s, expected) {
                    return Err(ReplyError::StatusChecksum { got: s, expected });
                }
                StatusLine::Scip2(Status::from_code([a, b]))
            }
            [] => return Err(ReplyError::MissingStatus),
            _ => {
                return Err(ReplyError::BadStatusLength {
                    len: status_line.len(),
                })
            }
        };
        // Payload with every line's LF: the last one's is the first of the final "\n\n".
        let payload_start = bytes.len() - 2 - payload_no_last_lf.len();
        let payload = if payload_no_last_lf.is_empty() {
            &bytes[..0]
        } else {
            &bytes[payload_start..bytes.len() - 1]
        };
        let reply = Reply {
            echo,
            status,
            payload,
        };
        for (i, line) in reply.lines().enumerate() {
            if line.is_empty() {
                return Err(ReplyError::EmptyLine { line: i });
            }
            if !line_sum_ok(line) {
                return Err(ReplyError::LineChecksum { line: i });
            }
        }
        Ok(reply)
    }

    /// The echoed request line, without LF.
    pub fn echo(&self) -> &'a [u8] {
        self.echo
    }

    /// The status line.
    pub fn status(&self) -> StatusLine {
        self.status
    }

    /// The payload lines, each without LF, sum included.
    pub fn lines(&self) -> Lines<'a> {
        Lines { rest: self.payload }
    }

    /// The info lines (`NAME:value;S`); lines of another shape end the iteration with an error.
    pub fn info_lines(&self) -> impl Iterator<Item = Result<InfoLine<'a>, ReplyError>> + 'a {
        self.lines().enumerate().map(|(i, line)| {
            let bad = ReplyError::BadInfoLine { line: i };
            let content = line
                .get(..line.len().saturating_sub(2))
                .filter(|_| line.len() >= 2 && line[line.len() - 2] == b';')
                .ok_or(bad)?;
            let colon = content.iter().position(|&b| b == b':').ok_or(bad)?;
            Ok(InfoLine {
                name: &content[..colon],
                value: &content[colon + 1..],
            })
        })
    }

    /// The value of info line `name`, if present.
    pub fn info(&self, name: &[u8]) -> Option<&'a [u8]> {
        self.info_lines()
            .filter_map(Result::ok)
            .find(|l| l.name == name)
            .map(|l| l.value)
    }

    /// The first payload line as a 4-character time, milliseconds (TM1, scans).
    pub fn timestamp(&self) -> Result<u32, ReplyError> {
        let line = self.lines().next().ok_or(ReplyError::MissingTimestamp)?;
        let chars = &line[..line.len().saturating_sub(1)];
        if chars.len() != 4 {
            return Err(ReplyError::BadTimestampLength { len: chars.len() });
        }
        Ok(decode(chars)?)
    }

    /// The payload as scan data: the timestamp line, then values of `encoding`.
    pub fn scan(&self, encoding: Encoding) -> Result<ScanData<'a>, ReplyError> {
        let timestamp = self.timestamp()?;
        let (_, data) = split_line(self.payload);
        let chars = Lines { rest: data }
            .map(|l| l.len().saturating_sub(1))
            .sum();
        if chars % encoding.chars() != 0 {
            return Err(ReplyError::PartialValue { chars });
        }
        Ok(ScanData {
            timestamp,
            encoding,
            data,
            values: chars / encoding.chars(),
        })
    }
}

/// The data of a scan reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScanData<'a> {
    /// Sensor time at step 0, milliseconds (24 bits).
    pub timestamp: u32,
    encoding: Encoding,
    data: &'a [u8],
    values: usize,
}

impl<'a> ScanData<'a> {
    /// Number of values.
    pub fn len(&self) -> usize {
        self.values
    }

    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.values == 0
    }

    /// The values in order, joined across lines (a value may span two lines).
    pub fn values(&self) -> impl Iterator<Item = Result<u32, ReplyError>> + 'a {
        let width = self.encoding.chars();
        let mut chars = Lines { rest: self.data }.flat_map(|l| {
            l.get(..l.len().saturating_sub(1))
                .unwrap_or(&[])
                .iter()
                .copied()
        });
        core::iter::from_fn(move || {
            let mut buf = [0u8; 4];
            for (i, slot) in buf[..width].iter_mut().enumerate() {
                match chars.next() {
                    Some(c) => *slot = c,
                    None if i == 0 => return None,
                    None => return Some(Err(ReplyError::PartialValue { chars: i })),
                }
            }
            Some(decode(&buf[..width]).map_err(ReplyError::from))
        })
    }

    /// Decodes the values into `out` (saturating at `u16::MAX`); returns how many.
    pub fn decode_into(&self, out: &mut [u16]) -> Result<usize, ReplyError> {
        if self.values > out.len() {
            return Err(ReplyError::TooManyValues {
                values: self.values,
                capacity: out.len(),
            });
        }
        for (slot, v) in out.iter_mut().zip(self.values()) {
            *slot = u16::try_from(v?).unwrap_or(u16::MAX);
        }
        Ok(self.values)
    }
}

/// A reply buffer, smoltcp-style: wrap bytes with [`ReplyPacket::new_unchecked`], check them
/// with [`ReplyPacket::check_len`] (or both at once with [`ReplyPacket::new_checked`]), then
/// read them through [`ReplyPacket::reply`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReplyPacket<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> ReplyPacket<T> {
    /// Wraps `buffer` without checking it.
    pub const fn new_unchecked(buffer: T) -> Self {
        Self { buffer }
    }

    /// Wraps `buffer` and checks it as a whole reply.
    pub fn new_checked(buffer: T) -> Result<Self, ReplyError> {
        let p = Self::new_unchecked(buffer);
        p.check_len()?;
        Ok(p)
    }

    /// Checks that the buffer holds one whole, well-formed reply (every sum included).
    pub fn check_len(&self) -> Result<(), ReplyError> {
        Reply::parse(self.buffer.as_ref()).map(|_| ())
    }

    /// The checked view.
    pub fn reply(&self) -> Result<Reply<'_>, ReplyError> {
        Reply::parse(self.buffer.as_ref())
    }

    /// The wrapped buffer.
    pub fn into_inner(self) -> T {
        self.buffer
    }
}
