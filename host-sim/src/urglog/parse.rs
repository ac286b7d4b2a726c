//! The log format of `data/urg-logs/*.dat` (see its README): one scan per line.
//!
//! A line is 706 or 707 whitespace-separated fields: field 0 the time stamp (µs), fields 2 and 3
//! the left and right encoder totals, fields 24..=705 the 682 readings (mm, or error codes < 20).
//! Every other field is undocumented and ignored (only its presence is checked). Lines holding
//! only whitespace are skipped. Parsing never panics: any other line is a [`ParseError`] naming
//! its 1-based line number.

use std::fmt;

/// Readings per scan: the URG-04LX's steps 44..=725.
pub const READINGS: usize = 682;
/// Index of the first reading among a line's fields.
pub const FIRST_READING_FIELD: usize = 24;
/// Fields a line must have at least: up to and including the last reading (field 705).
pub const MIN_FIELDS: usize = FIRST_READING_FIELD + READINGS;
/// Fields a line may have at most: the published logs add one undocumented field (706).
pub const MAX_FIELDS: usize = MIN_FIELDS + 1;
/// Field of the left wheel's encoder total.
pub const LEFT_FIELD: usize = 2;
/// Field of the right wheel's encoder total.
pub const RIGHT_FIELD: usize = 3;

/// One line of a log: a scan and the encoder totals read with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogScan {
    /// 1-based line number in the file.
    pub line: usize,
    /// Time stamp, microseconds of the logger's clock.
    pub timestamp_us: u64,
    /// Left wheel encoder total, counts (2000 per wheel turn on the logged robot).
    pub left_ticks: i32,
    /// Right wheel encoder total, counts.
    pub right_ticks: i32,
    /// The 682 readings, millimetres, index `i` = URG step 44 + `i`; values below 20 are the
    /// sensor's error codes.
    pub ranges_mm: [u16; READINGS],
}

/// A parsed log: its scans in file order.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct UrgLog {
    /// One entry per non-blank line.
    pub scans: Vec<LogScan>,
}

/// What is wrong with a line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ParseErrorKind {
    /// The line is not UTF-8 text.
    NotText,
    /// The line has a number of fields other than 706 or 707.
    FieldCount {
        /// Fields found.
        found: usize,
    },
    /// Field 0 is not a whole number of microseconds.
    BadTimestamp {
        /// The field's text.
        text: String,
    },
    /// An encoder field is not a signed 32-bit whole number.
    BadEncoder {
        /// Field index (2 or 3).
        field: usize,
        /// The field's text.
        text: String,
    },
    /// A reading is not a whole number of millimetres in 0..=65535.
    BadReading {
        /// Field index (24..=705).
        field: usize,
        /// The field's text.
        text: String,
    },
}

/// A line the parser rejects.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    /// 1-based line number.
    pub line: usize,
    /// What is wrong with it.
    pub kind: ParseErrorKind,
}

/// At most this many bytes of a bad field are quoted in an error.
const QUOTE_MAX: usize = 24;

fn quote(text: &str) -> String {
    text.chars().take(QUOTE_MAX).collect()
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: ", self.line)?;
        match &self.kind {
            ParseErrorKind::NotText => write!(f, "not UTF-8 text"),
            ParseErrorKind::FieldCount { found } => write!(
                f,
                "{found} fields, expected {MIN_FIELDS} or {MAX_FIELDS} (time stamp, encoders, {READINGS} readings)"
            ),
            ParseErrorKind::BadTimestamp { text } => {
                write!(f, "time stamp `{text}` is not a whole number of microseconds")
            }
            ParseErrorKind::BadEncoder { field, text } => write!(
                f,
                "field {field} (encoder) `{text}` is not a signed 32-bit count"
            ),
            ParseErrorKind::BadReading { field, text } => write!(
                f,
                "field {field} (reading {}) `{text}` is not a range in millimetres 0..=65535",
                field - FIRST_READING_FIELD
            ),
        }
    }
}

impl std::error::Error for ParseError {}

impl UrgLog {
    /// Parses a whole log (see the module docs); the first bad line is the error.
    pub fn parse(bytes: &[u8]) -> Result<UrgLog, ParseError> {
        let mut scans = Vec::new();
        for (i, raw) in bytes.split(|&b| b == b'\n').enumerate() {
            let line = i + 1;
            if raw.iter().all(u8::is_ascii_whitespace) {
                continue;
            }
            let text = std::str::from_utf8(raw).map_err(|_| ParseError {
                line,
                kind: ParseErrorKind::NotText,
            })?;
            scans.push(parse_line(line, text)?);
        }
        Ok(UrgLog { scans })
    }

    /// Reads and parses the log at `path`.
    pub fn read(path: &std::path::Path) -> Result<UrgLog, String> {
        let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
        UrgLog::parse(&bytes).map_err(|e| format!("{}: {e}", path.display()))
    }
}

/// Parses one non-blank line numbered `line` (1-based).
pub fn parse_line(line: usize, text: &str) -> Result<LogScan, ParseError> {
    let err = |kind| ParseError { line, kind };
    let fields: Vec<&str> = text.split_ascii_whitespace().collect();
    if !(MIN_FIELDS..=MAX_FIELDS).contains(&fields.len()) {
        return Err(err(ParseErrorKind::FieldCount {
            found: fields.len(),
        }));
    }
    let timestamp_us = fields[0].parse::<u64>().map_err(|_| {
        err(ParseErrorKind::BadTimestamp {
            text: quote(fields[0]),
        })
    })?;
    let encoder = |field: usize| {
        fields[field].parse::<i32>().map_err(|_| {
            err(ParseErrorKind::BadEncoder {
                field,
                text: quote(fields[field]),
            })
        })
    };
    let left_ticks = encoder(LEFT_FIELD)?;
    let right_ticks = encoder(RIGHT_FIELD)?;
    let mut ranges_mm = [0u16; READINGS];
    for (k, r) in ranges_mm.iter_mut().enumerate() {
        let field = FIRST_READING_FIELD + k;
        *r = fields[field].parse::<u16>().map_err(|_| {
            err(ParseErrorKind::BadReading {
                field,
                text: quote(fields[field]),
            })
        })?;
    }
    Ok(LogScan {
        line,
        timestamp_us,
        left_ticks,
        right_ticks,
        ranges_mm,
    })
}
