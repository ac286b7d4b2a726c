//! Record framing: header, payload and CRC-32, written ([`encode_record`]), walked and checked
//! ([`Records`]), and located or re-sealed by tools that edit captures.

use super::error::CaptureError;
use super::format::{
    kind, FILE_HEADER_LEN, MAX_PARAMS_LEN, MAX_PAYLOAD, RECORD_CRC, RECORD_CRC_LEN,
    RECORD_HEADER_LEN,
};

/// Appends one record (header, payload, CRC) to `out`.
pub fn encode_record(
    out: &mut Vec<u8>,
    kind: u8,
    link: u8,
    dir: u8,
    sub: u8,
    time_us: u64,
    payload: &[u8],
) {
    let start = out.len();
    out.extend_from_slice(&[kind, link, dir, sub]);
    out.extend_from_slice(&time_us.to_le_bytes());
    // Callers keep payloads within MAX_PAYLOAD, far below u32::MAX.
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(payload);
    let crc = RECORD_CRC.checksum(&out[start..]);
    out.extend_from_slice(&crc.to_le_bytes());
}

/// One raw record, CRC-checked.
pub(super) struct RawRecord<'a> {
    pub(super) index: u64,
    pub(super) offset: u64,
    pub(super) codes: [u8; 4],
    pub(super) time_us: u64,
    pub(super) payload: &'a [u8],
}

/// Walks the records of a file body, checking lengths and CRCs.
pub(super) struct Records<'a> {
    pub(super) data: &'a [u8],
    pub(super) pos: usize,
    pub(super) index: u64,
}

impl<'a> Records<'a> {
    pub(super) fn next(&mut self) -> Result<Option<RawRecord<'a>>, CaptureError> {
        let rest = self.data.get(self.pos..).unwrap_or(&[]);
        if rest.is_empty() {
            return Ok(None);
        }
        let offset = self.pos as u64;
        let index = self.index;
        let truncated = CaptureError::Truncated {
            record: index,
            offset,
        };
        let header: &[u8; RECORD_HEADER_LEN] = rest
            .get(..RECORD_HEADER_LEN)
            .and_then(|h| h.try_into().ok())
            .ok_or(truncated)?;
        let codes = [header[0], header[1], header[2], header[3]];
        let mut t = [0u8; 8];
        t.copy_from_slice(&header[4..12]);
        let time_us = u64::from_le_bytes(t);
        let len = u32::from_le_bytes([header[12], header[13], header[14], header[15]]);
        let limit = if codes[0] == kind::PARAMS {
            MAX_PARAMS_LEN
        } else {
            MAX_PAYLOAD
        };
        let n = len as usize;
        if n > limit {
            // A damaged length field: say so, unless the CRC could not be checked anyway.
            return Err(CaptureError::TooLong {
                record: index,
                offset,
                len,
            });
        }
        let total = RECORD_HEADER_LEN + n + RECORD_CRC_LEN;
        let body = rest.get(..total).ok_or(truncated)?;
        let (covered, crc) = body.split_at(RECORD_HEADER_LEN + n);
        let stored = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
        let computed = RECORD_CRC.checksum(covered);
        if stored != computed {
            return Err(CaptureError::BadCrc {
                record: index,
                offset,
                stored,
                computed,
            });
        }
        self.pos += total;
        self.index += 1;
        Ok(Some(RawRecord {
            index,
            offset,
            codes,
            time_us,
            payload: &covered[RECORD_HEADER_LEN..],
        }))
    }
}

pub(super) fn bad_record(r: &RawRecord<'_>) -> CaptureError {
    CaptureError::BadRecord {
        record: r.index,
        offset: r.offset,
        codes: r.codes,
    }
}

pub(super) fn bad_payload(r: &RawRecord<'_>) -> CaptureError {
    CaptureError::BadPayload {
        record: r.index,
        offset: r.offset,
        len: r.payload.len() as u32,
    }
}

/// Where each record of a well-formed capture starts: `(offset, length)` of every record in
/// file order, for tools that edit captures (and for the tests). Stops at the first record
/// that does not fit.
pub fn record_spans(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut pos = FILE_HEADER_LEN;
    while let Some(h) = bytes.get(pos..pos + RECORD_HEADER_LEN) {
        let n = u32::from_le_bytes([h[12], h[13], h[14], h[15]]) as usize;
        let total = RECORD_HEADER_LEN + n + RECORD_CRC_LEN;
        if n > MAX_PAYLOAD || bytes.len() - pos < total {
            break;
        }
        out.push((pos, total));
        pos += total;
    }
    out
}

/// Recomputes the CRC of the record spanning `bytes[offset..offset + len]` (after an edit).
pub fn fix_record_crc(bytes: &mut [u8], offset: usize, len: usize) -> bool {
    let Some(rec) = bytes.get_mut(offset..offset + len) else {
        return false;
    };
    if len < RECORD_HEADER_LEN + RECORD_CRC_LEN {
        return false;
    }
    let (covered, crc) = rec.split_at_mut(len - RECORD_CRC_LEN);
    crc.copy_from_slice(&RECORD_CRC.checksum(covered).to_le_bytes());
    true
}
