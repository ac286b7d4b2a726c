//! Reading a capture back: [`read_capture`] checks every record and decodes the link events.

use super::error::CaptureError;
use super::format::{
    base_sub, kind, CaptureLink, EXCHANGE_LEN, FILE_HEADER_LEN, FORMAT_VERSION, MAGIC,
    MAILBOX_REQUEST_LEN, MAX_FILE_LEN, STATUSES_LEN,
};
use super::link_error::decode_link_error;
use super::params::CaptureParams;
use super::record::{bad_payload, bad_record, RawRecord, Records};
use crate::files::{read_regular_file, FileError};
use crate::link::Direction;
use rota_firmware::drivers::base::{LinkErrorKind, Wheel, STATUS_LEN, WHEELS};
use rota_protocol::youbot::WHEEL_COMMAND_LEN;
use std::path::Path;

/// A record's content, decoded.
#[derive(Debug, Clone, PartialEq)]
pub enum EventKind {
    /// Serial bytes on the URG or GP9 link.
    Serial {
        /// [`CaptureLink::Urg`] or [`CaptureLink::Gp9`].
        link: CaptureLink,
        /// Which way they went.
        direction: Direction,
        /// The bytes.
        bytes: Vec<u8>,
    },
    /// A process-data exchange (two records: commands, then statuses or error).
    Exchange {
        /// The four wheel commands the firmware sent.
        commands: [[u8; WHEEL_COMMAND_LEN]; WHEELS],
        /// The four statuses it got, or the link error.
        result: Result<[[u8; STATUS_LEN]; WHEELS], LinkErrorKind>,
    },
    /// A mailbox transaction (two records: request, then reply or error).
    Mailbox {
        /// The wheel the firmware addressed.
        wheel: Wheel,
        /// The request bytes.
        request: [u8; 8],
        /// The reply, or the link error.
        result: Result<[u8; 8], LinkErrorKind>,
    },
}

/// One event of a capture: a serial-data record or a base transaction.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Index of its (first) record in the file; the parameters record is 0.
    pub record: u64,
    /// Byte offset of that record in the file.
    pub offset: u64,
    /// Simulated time, µs.
    pub time_us: u64,
    /// What it is.
    pub kind: EventKind,
}

/// A capture file, read and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Capture {
    /// The run's parameters.
    pub params: CaptureParams,
    /// Link events in file order.
    pub events: Vec<Event>,
    /// The last cycle's simulated time, µs (the end record's time).
    pub end_time_us: u64,
    /// Records in the file, the end record included.
    pub records: u64,
}

/// Reads and checks a capture file: only a regular file of at most [`MAX_FILE_LEN`] bytes is
/// read (a FIFO or a device is refused without reading, see [`crate::files`]).
pub fn read_capture_file(path: &Path) -> Result<Capture, CaptureError> {
    let bytes = read_regular_file(path, MAX_FILE_LEN).map_err(|e| match e {
        FileError::Io(kind) => CaptureError::Io(kind),
        FileError::NotRegular => CaptureError::NotRegularFile,
        FileError::TooLarge { len, .. } => CaptureError::TooLarge { len },
    })?;
    read_capture(&bytes)
}

/// Parses and checks a whole capture (module docs); any damage is an error, never a partial
/// capture.
pub fn read_capture(bytes: &[u8]) -> Result<Capture, CaptureError> {
    check_file_header(bytes)?;
    let mut recs = Records {
        data: bytes,
        pos: FILE_HEADER_LEN,
        index: 0,
    };
    let eof = |recs: &Records<'_>| CaptureError::Truncated {
        record: recs.index,
        offset: bytes.len() as u64,
    };

    let first = recs.next()?.ok_or_else(|| eof(&recs))?;
    let params = read_params(&first)?;

    let mut events = Vec::new();
    let mut last_time = 0u64;
    loop {
        let r = recs.next()?.ok_or_else(|| eof(&recs))?;
        if r.time_us < last_time {
            return Err(CaptureError::TimeBackwards {
                record: r.index,
                offset: r.offset,
                time_us: r.time_us,
                previous_us: last_time,
            });
        }
        let kind = match r.codes {
            [kind::END, 0, 0, 0] => {
                check_end(&r, &recs)?;
                return Ok(Capture {
                    params,
                    events,
                    end_time_us: r.time_us,
                    records: r.index + 1,
                });
            }
            [kind::DATA, link @ (1 | 2), dir @ (0 | 1), 0] => serial_event(&r, link, dir)?,
            [kind::DATA, 3, 0, sub @ (base_sub::EXCHANGE | base_sub::MAILBOX_REQUEST)] => {
                let answer = recs.next()?.ok_or_else(|| eof(&recs))?;
                if answer.time_us != r.time_us {
                    return Err(bad_record(&answer));
                }
                if sub == base_sub::EXCHANGE {
                    exchange_event(&r, &answer)?
                } else {
                    mailbox_event(&r, &answer)?
                }
            }
            _ => return Err(bad_record(&r)),
        };
        last_time = r.time_us;
        events.push(Event {
            record: r.index,
            offset: r.offset,
            time_us: r.time_us,
            kind,
        });
    }
}

/// Checks the magic, version and flags.
fn check_file_header(bytes: &[u8]) -> Result<(), CaptureError> {
    if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
        // A file cut inside the magic is as unreadable as a foreign one, but say truncated
        // when what is there matches.
        if bytes.len() < MAGIC.len() && MAGIC.starts_with(bytes) {
            return Err(CaptureError::Truncated {
                record: 0,
                offset: 0,
            });
        }
        return Err(CaptureError::BadMagic);
    }
    let header = bytes
        .get(MAGIC.len()..FILE_HEADER_LEN)
        .ok_or(CaptureError::Truncated {
            record: 0,
            offset: 0,
        })?;
    let version = u16::from_le_bytes([header[0], header[1]]);
    let flags = u16::from_le_bytes([header[2], header[3]]);
    if version != FORMAT_VERSION || flags != 0 {
        return Err(CaptureError::UnsupportedVersion { version, flags });
    }
    Ok(())
}

/// The parameters of the first record, which must be one.
fn read_params(first: &RawRecord<'_>) -> Result<CaptureParams, CaptureError> {
    if first.codes != [kind::PARAMS, 0, 0, 0] || first.time_us != 0 {
        return Err(bad_record(first));
    }
    let text = std::str::from_utf8(first.payload).map_err(|_| bad_payload(first))?;
    CaptureParams::parse(text).map_err(|error| CaptureError::BadParams {
        offset: first.offset,
        error,
    })
}

/// Checks the end record `r`: its count of the records before it, and nothing after it.
fn check_end(r: &RawRecord<'_>, recs: &Records<'_>) -> Result<(), CaptureError> {
    let count: [u8; 8] = r.payload.try_into().map_err(|_| bad_payload(r))?;
    let stored = u64::from_le_bytes(count);
    if stored != r.index {
        return Err(CaptureError::BadCount {
            record: r.index,
            offset: r.offset,
            stored,
        });
    }
    if recs.pos != recs.data.len() {
        return Err(CaptureError::TrailingBytes {
            offset: recs.pos as u64,
        });
    }
    Ok(())
}

/// A serial-data record of `link` code 1 or 2, `dir` code 0 or 1.
fn serial_event(r: &RawRecord<'_>, link: u8, dir: u8) -> Result<EventKind, CaptureError> {
    if r.payload.is_empty() {
        return Err(bad_payload(r));
    }
    Ok(EventKind::Serial {
        link: if link == 1 {
            CaptureLink::Urg
        } else {
            CaptureLink::Gp9
        },
        direction: if dir == 0 {
            Direction::ToDevice
        } else {
            Direction::ToHost
        },
        bytes: r.payload.to_vec(),
    })
}

/// An exchange request record `r` and its `answer` (statuses or a link error).
fn exchange_event(r: &RawRecord<'_>, answer: &RawRecord<'_>) -> Result<EventKind, CaptureError> {
    let mut commands = [[0u8; WHEEL_COMMAND_LEN]; WHEELS];
    if r.payload.len() != EXCHANGE_LEN {
        return Err(bad_payload(r));
    }
    for (c, p) in commands
        .iter_mut()
        .zip(r.payload.chunks_exact(WHEEL_COMMAND_LEN))
    {
        c.copy_from_slice(p);
    }
    let result = match answer.codes {
        [kind::DATA, 3, 1, base_sub::STATUSES] => {
            if answer.payload.len() != STATUSES_LEN {
                return Err(bad_payload(answer));
            }
            let mut st = [[0u8; STATUS_LEN]; WHEELS];
            for (s, p) in st.iter_mut().zip(answer.payload.chunks_exact(STATUS_LEN)) {
                s.copy_from_slice(p);
            }
            Ok(st)
        }
        [kind::DATA, 3, 1, base_sub::LINK_ERROR] => Err(link_error(answer)?),
        _ => return Err(bad_record(answer)),
    };
    Ok(EventKind::Exchange { commands, result })
}

/// A mailbox request record `r` and its `answer` (reply or a link error).
fn mailbox_event(r: &RawRecord<'_>, answer: &RawRecord<'_>) -> Result<EventKind, CaptureError> {
    let p: &[u8; MAILBOX_REQUEST_LEN] = r.payload.try_into().map_err(|_| bad_payload(r))?;
    let index = u32::from_le_bytes([p[0], p[1], p[2], p[3]]);
    let wheel = usize::try_from(index)
        .ok()
        .and_then(Wheel::from_index)
        .ok_or_else(|| bad_payload(r))?;
    let mut request = [0u8; 8];
    request.copy_from_slice(&p[4..]);
    let result = match answer.codes {
        [kind::DATA, 3, 1, base_sub::MAILBOX_REPLY] => {
            Ok(answer.payload.try_into().map_err(|_| bad_payload(answer))?)
        }
        [kind::DATA, 3, 1, base_sub::LINK_ERROR] => Err(link_error(answer)?),
        _ => return Err(bad_record(answer)),
    };
    Ok(EventKind::Mailbox {
        wheel,
        request,
        result,
    })
}

/// The link error a link-error record carries.
fn link_error(answer: &RawRecord<'_>) -> Result<LinkErrorKind, CaptureError> {
    decode_link_error(answer.payload).ok_or_else(|| bad_payload(answer))
}
