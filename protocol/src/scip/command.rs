//! Requests, host to sensor (docs/scip.md §1 "Request", §2): `<2-char symbol><fixed-width decimal
//! params>[;<string>]`, then a terminator (LF, CR or CRLF; [`Request::emit`] writes LF).

use nom::bytes::complete::{tag, take, take_while_m_n};
use nom::IResult;

use super::encoding::Encoding;
use super::{put, put_decimal, EncodeError};

/// The longest `;` string a request may carry, in characters (docs/scip.md §1).
pub const MAX_TAG_LEN: usize = 16;

/// The `;` string of a request, checked: at most 16 characters, each a letter, digit, space,
/// `.`, `_`, `+` or `@` (docs/scip.md §1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Tag<'a>(&'a [u8]);

impl<'a> Tag<'a> {
    /// Checks `bytes` as a tag.
    pub fn new(bytes: &'a [u8]) -> Result<Self, RequestError> {
        if bytes.len() > MAX_TAG_LEN {
            return Err(RequestError::TagTooLong { len: bytes.len() });
        }
        if let Some(&byte) = bytes.iter().find(|&&b| !tag_char_ok(b)) {
            return Err(RequestError::TagInvalidChar { byte });
        }
        Ok(Tag(bytes))
    }

    /// The tag's bytes, without the `;`.
    pub fn as_bytes(&self) -> &'a [u8] {
        self.0
    }
}

fn tag_char_ok(b: u8) -> bool {
    b.is_ascii_alphanumeric() || matches!(b, b' ' | b'.' | b'_' | b'+' | b'@')
}

/// Steps and grouping of a scan request (GD/GS/MD/MS).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ScanRange {
    /// First step (4 digits on the wire; the URG-04LX measures 44..=725 of 0..=768).
    pub start: u16,
    /// Last step, inclusive (4 digits).
    pub end: u16,
    /// Cluster count: adjacent steps merged into one value (2 digits; 0 and 1 mean none).
    pub cluster: u8,
}

impl ScanRange {
    /// Number of values a reply carries: ceil((end - start + 1) / cluster), 0 if end < start
    /// (docs/scip.md §2 "Cluster count").
    pub fn value_count(&self) -> usize {
        if self.end < self.start {
            return 0;
        }
        let steps = usize::from(self.end - self.start) + 1;
        let c = usize::from(self.cluster.max(1));
        steps.div_ceil(c)
    }
}

/// A command of the URG-04LX set (docs/scip.md §2), with its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Command {
    /// `VV`: version lines.
    Version,
    /// `PP`: parameter lines.
    Parameters,
    /// `II`: status lines.
    Info,
    /// `BM`: laser on.
    LaserOn,
    /// `QT`: laser off, stops MD/MS.
    Quit,
    /// `RS`: reset laser, motor speed, bit rate and timer to defaults.
    Reset,
    /// `TM<d>`: time adjust; 0 enters the mode, 1 reads the time, 2 leaves; other digits are
    /// kept (the sensor answers them with `01`).
    TimeAdjust(u8),
    /// `SS<6 digits>`: bit rate, bits per second.
    BitRate(u32),
    /// `CR<2 digits>`: motor speed; 0 default, 1–10 levels, 99 initial speed.
    MotorSpeed(u8),
    /// `HS<d>`: sensitivity; 0 normal, 1 high; other digits kept.
    Sensitivity(u8),
    /// `GD`/`GS`: one scan.
    Single {
        /// [`Encoding::Three`] for GD, [`Encoding::Two`] for GS.
        encoding: Encoding,
        /// Steps and grouping.
        range: ScanRange,
    },
    /// `MD`/`MS`: continuous scans.
    Stream {
        /// [`Encoding::Three`] for MD, [`Encoding::Two`] for MS.
        encoding: Encoding,
        /// Steps and grouping.
        range: ScanRange,
        /// Scans skipped between two sent (one digit, 0–9).
        interval: u8,
        /// Scans to send, 1–99; 0 means until QT (two digits).
        scans: u8,
    },
    /// `SCIP2.0`: switch a SCIP 1.1 unit to 2.0.
    Scip2,
}

/// Why a request line could not be parsed, or a request encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RequestError {
    /// The `;` string has `len` characters, more than [`MAX_TAG_LEN`] (sensor status `0G`).
    TagTooLong {
        /// Characters in the string.
        len: usize,
    },
    /// The `;` string holds `byte`, which is not allowed (sensor status `0H`).
    TagInvalidChar {
        /// The offending byte.
        byte: u8,
    },
    /// The symbol is not one the URG-04LX knows.
    UnknownCommand {
        /// The first two bytes of the line (zero-padded if shorter).
        symbol: [u8; 2],
    },
    /// The command needs `needed` parameter characters but only `got` came.
    TooFewParameters {
        /// Parameter characters required.
        needed: usize,
        /// Parameter characters present.
        got: usize,
    },
    /// `extra` characters follow the last parameter.
    TrailingParameters {
        /// Characters beyond the parameters.
        extra: usize,
    },
    /// Parameter number `field` (0-based, in wire order) is not decimal.
    NotNumeric {
        /// The command's symbol.
        symbol: [u8; 2],
        /// Index of the parameter field.
        field: u8,
    },
}

impl core::fmt::Display for RequestError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::TagTooLong { len } => {
                write!(
                    f,
                    "SCIP request tag of {len} characters, over {MAX_TAG_LEN}"
                )
            }
            Self::TagInvalidChar { byte } => write!(f, "SCIP request tag holds byte {byte:#04x}"),
            Self::UnknownCommand { symbol } => write!(
                f,
                "unknown SCIP command {:?}",
                core::str::from_utf8(&symbol).unwrap_or("??")
            ),
            Self::TooFewParameters { needed, got } => write!(
                f,
                "SCIP request has {got} parameter characters, {needed} needed"
            ),
            Self::TrailingParameters { extra } => {
                write!(
                    f,
                    "SCIP request has {extra} characters after its parameters"
                )
            }
            Self::NotNumeric { symbol, field } => write!(
                f,
                "parameter {field} of SCIP {:?} is not decimal",
                core::str::from_utf8(&symbol).unwrap_or("??")
            ),
        }
    }
}

impl core::error::Error for RequestError {}

/// A request: a command and its optional tag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Request<'a> {
    /// The command.
    pub command: Command,
    /// The optional `;` string, echoed back by the sensor.
    pub tag: Option<Tag<'a>>,
}

/// `n` decimal digits, as a number; `None` if any is not a digit.
fn digits(input: &[u8], n: usize) -> IResult<&[u8], Option<u32>> {
    let (rest, raw) = take(n)(input)?;
    let ok: IResult<&[u8], &[u8]> = take_while_m_n(n, n, |b: u8| b.is_ascii_digit())(raw);
    let value = ok.ok().map(|(_, d)| {
        d.iter()
            .fold(0u32, |acc, &c| acc * 10 + u32::from(c - b'0'))
    });
    Ok((rest, value))
}

/// Parses fixed-width decimal fields of the given widths.
fn fields<const N: usize>(
    symbol: [u8; 2],
    params: &[u8],
    widths: [usize; N],
) -> Result<[u32; N], RequestError> {
    let needed: usize = widths.iter().sum();
    if params.len() < needed {
        return Err(RequestError::TooFewParameters {
            needed,
            got: params.len(),
        });
    }
    if params.len() > needed {
        return Err(RequestError::TrailingParameters {
            extra: params.len() - needed,
        });
    }
    let mut out = [0u32; N];
    let mut rest = params;
    for (i, (&w, slot)) in widths.iter().zip(out.iter_mut()).enumerate() {
        let (r, v) = digits(rest, w).map_err(|_| RequestError::TooFewParameters {
            needed,
            got: params.len(),
        })?;
        *slot = v.ok_or(RequestError::NotNumeric {
            symbol,
            field: i as u8,
        })?;
        rest = r;
    }
    Ok(out)
}

fn scip2(input: &[u8]) -> IResult<&[u8], &[u8]> {
    tag(&b"SCIP2.0"[..])(input)
}

impl<'a> Request<'a> {
    /// Parses one request line, without its terminator.
    pub fn parse(line: &'a [u8]) -> Result<Self, RequestError> {
        let (body, tag) = match line.iter().position(|&b| b == b';') {
            Some(i) => (&line[..i], Some(Tag::new(&line[i + 1..])?)),
            None => (line, None),
        };
        if let Ok((rest, _)) = scip2(body) {
            return if rest.is_empty() {
                Ok(Request {
                    command: Command::Scip2,
                    tag,
                })
            } else {
                Err(RequestError::TrailingParameters { extra: rest.len() })
            };
        }
        let symbol = match body {
            [a, b, ..] => [*a, *b],
            [a] => [*a, 0],
            [] => [0, 0],
        };
        let params = body.get(2..).unwrap_or(&[]);
        let command = match &symbol {
            b"VV" | b"PP" | b"II" | b"BM" | b"QT" | b"RS" => {
                fields(symbol, params, [])?;
                match &symbol {
                    b"VV" => Command::Version,
                    b"PP" => Command::Parameters,
                    b"II" => Command::Info,
                    b"BM" => Command::LaserOn,
                    b"QT" => Command::Quit,
                    _ => Command::Reset,
                }
            }
            b"TM" => Command::TimeAdjust(fields(symbol, params, [1])?[0] as u8),
            b"SS" => Command::BitRate(fields(symbol, params, [6])?[0]),
            b"CR" => Command::MotorSpeed(fields(symbol, params, [2])?[0] as u8),
            b"HS" => Command::Sensitivity(fields(symbol, params, [1])?[0] as u8),
            b"GD" | b"GS" => {
                let [start, end, cluster] = fields(symbol, params, [4, 4, 2])?;
                let (encoding, range) = scan_head(symbol, start, end, cluster);
                Command::Single { encoding, range }
            }
            b"MD" | b"MS" => {
                let [start, end, cluster, interval, scans] =
                    fields(symbol, params, [4, 4, 2, 1, 2])?;
                let (encoding, range) = scan_head(symbol, start, end, cluster);
                Command::Stream {
                    encoding,
                    range,
                    interval: interval as u8,
                    scans: scans as u8,
                }
            }
            _ => return Err(RequestError::UnknownCommand { symbol }),
        };
        Ok(Request { command, tag })
    }

    /// Length of the request line without its terminator, in bytes.
    pub fn line_len(&self) -> usize {
        let params = match self.command {
            Command::Version
            | Command::Parameters
            | Command::Info
            | Command::LaserOn
            | Command::Quit
            | Command::Reset => 2,
            Command::TimeAdjust(_) | Command::Sensitivity(_) => 3,
            Command::BitRate(_) => 8,
            Command::MotorSpeed(_) => 4,
            Command::Single { .. } => 12,
            Command::Stream { .. } => 15,
            Command::Scip2 => 7,
        };
        params + self.tag.map_or(0, |t| 1 + t.0.len())
    }

    /// Bytes [`Request::emit`] writes: the line plus its LF.
    pub fn buffer_len(&self) -> usize {
        self.line_len() + 1
    }

    /// Writes the request line and an LF; returns the length.
    pub fn emit(&self, out: &mut [u8]) -> Result<usize, EncodeError> {
        let needed = self.buffer_len();
        super::ensure_len(out, needed)?;
        let mut pos = 0;
        let enc_symbol = |e: Encoding, d: &'static [u8], s: &'static [u8]| {
            if e == Encoding::Two {
                s
            } else {
                d
            }
        };
        match self.command {
            Command::Version => put(out, &mut pos, b"VV")?,
            Command::Parameters => put(out, &mut pos, b"PP")?,
            Command::Info => put(out, &mut pos, b"II")?,
            Command::LaserOn => put(out, &mut pos, b"BM")?,
            Command::Quit => put(out, &mut pos, b"QT")?,
            Command::Reset => put(out, &mut pos, b"RS")?,
            Command::Scip2 => put(out, &mut pos, b"SCIP2.0")?,
            Command::TimeAdjust(d) => {
                put(out, &mut pos, b"TM")?;
                put_decimal(out, &mut pos, d.into(), 1)?;
            }
            Command::Sensitivity(d) => {
                put(out, &mut pos, b"HS")?;
                put_decimal(out, &mut pos, d.into(), 1)?;
            }
            Command::BitRate(r) => {
                put(out, &mut pos, b"SS")?;
                put_decimal(out, &mut pos, r, 6)?;
            }
            Command::MotorSpeed(s) => {
                put(out, &mut pos, b"CR")?;
                put_decimal(out, &mut pos, s.into(), 2)?;
            }
            Command::Single { encoding, range } => {
                put(out, &mut pos, enc_symbol(encoding, b"GD", b"GS"))?;
                put_range(out, &mut pos, range)?;
            }
            Command::Stream {
                encoding,
                range,
                interval,
                scans,
            } => {
                put(out, &mut pos, enc_symbol(encoding, b"MD", b"MS"))?;
                put_range(out, &mut pos, range)?;
                put_decimal(out, &mut pos, interval.into(), 1)?;
                put_decimal(out, &mut pos, scans.into(), 2)?;
            }
        }
        if let Some(t) = self.tag {
            put(out, &mut pos, b";")?;
            put(out, &mut pos, t.0)?;
        }
        put(out, &mut pos, b"\n")?;
        Ok(pos)
    }
}

fn put_range(out: &mut [u8], pos: &mut usize, r: ScanRange) -> Result<(), EncodeError> {
    put_decimal(out, pos, r.start.into(), 4)?;
    put_decimal(out, pos, r.end.into(), 4)?;
    put_decimal(out, pos, r.cluster.into(), 2)
}

/// The value encoding a G*/M* symbol names (`D`: 3 characters, `S`: 2) and its step range.
fn scan_head(symbol: [u8; 2], start: u32, end: u32, cluster: u32) -> (Encoding, ScanRange) {
    let encoding = if symbol[1] == b'D' {
        Encoding::Three
    } else {
        Encoding::Two
    };
    let range = ScanRange {
        start: start as u16,
        end: end as u16,
        cluster: cluster as u8,
    };
    (encoding, range)
}
