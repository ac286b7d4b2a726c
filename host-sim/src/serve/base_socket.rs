//! The wheel controllers' socket framing (docs/base-socket.md).
//!
//! Every message, either way: 1 type byte, a little-endian u16 payload length, the payload.
//!
//! | type | direction | payload |
//! |---|---|---|
//! | [`EXCHANGE`] `0x01` | client → server | 4 × 5 command bytes, FL FR BL BR (docs/youbot.md §1.2) |
//! | [`EXCHANGE_REPLY`] `0x81` | server → client | 4 × `STATUS_LEN` (16) status bytes |
//! | [`MAILBOX`] `0x02` | client → server | wheel index (0..4), 8 TMCL request bytes (docs/youbot.md §1.7) |
//! | [`MAILBOX_REPLY`] `0x82` | server → client | 8 TMCL reply bytes |
//! | [`ERROR`] `0xFF` | server → client | 1 error code ([`ErrorCode`]) |
//!
//! One reply per request, in order. A request with an unknown type or a wrong length gets an
//! error reply; a length above [`MAX_PAYLOAD`] closes the connection
//! (the stream cannot be resynchronised). The first connection to send an exchange or mailbox
//! request owns the wheels until it disconnects; the others' get
//! [`NotOwner`](ErrorCode::NotOwner). A reply the client does not take within
//! [`BASE_WRITE_LIMIT`](super::BASE_WRITE_LIMIT) closes the connection; past
//! [`MAX_BASE_CLIENTS`](super::MAX_BASE_CLIENTS) connections a new one gets one
//! [`TooManyClients`](ErrorCode::TooManyClients) frame and is closed.

/// Request: one process-data cycle.
pub const EXCHANGE: u8 = 0x01;
/// Request: one TMCL mailbox transaction.
pub const MAILBOX: u8 = 0x02;
/// Reply to [`EXCHANGE`].
pub const EXCHANGE_REPLY: u8 = 0x81;
/// Reply to [`MAILBOX`].
pub const MAILBOX_REPLY: u8 = 0x82;
/// Reply: the request failed.
pub const ERROR: u8 = 0xFF;
/// Header bytes: type and length.
pub const HEADER_LEN: usize = 3;
/// Largest payload accepted, bytes.
pub const MAX_PAYLOAD: usize = 256;
/// Payload of an [`EXCHANGE`] request: 4 wheels × 5 bytes.
pub const EXCHANGE_LEN: usize = 20;
/// Payload of an [`EXCHANGE_REPLY`]: 4 wheels × 16 bytes.
pub const EXCHANGE_REPLY_LEN: usize = 64;
/// Payload of a [`MAILBOX`] request: wheel index + 8 bytes.
pub const MAILBOX_LEN: usize = 9;
/// Payload of a [`MAILBOX_REPLY`].
pub const MAILBOX_REPLY_LEN: usize = 8;

/// Codes in an [`ERROR`] reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorCode {
    /// The request type is not known.
    UnknownType,
    /// The payload length does not fit the type.
    BadLength,
    /// A wheel index outside 0..4.
    InvalidWheel,
    /// The controller did not answer the mailbox request (malformed TMCL).
    MailboxTimeout,
    /// The wheel controllers are not operational.
    NotOperational,
    /// Another connection owns the wheels (exchange and mailbox requests are refused
    /// until it disconnects).
    NotOwner,
    /// The server has [`MAX_BASE_CLIENTS`](super::MAX_BASE_CLIENTS) connections already;
    /// sent unasked, then the connection is closed.
    TooManyClients,
    /// A code this version does not know.
    Unknown(u8),
}

impl ErrorCode {
    /// The wire byte.
    pub fn to_byte(self) -> u8 {
        match self {
            Self::UnknownType => 1,
            Self::BadLength => 2,
            Self::InvalidWheel => 3,
            Self::MailboxTimeout => 4,
            Self::NotOperational => 5,
            Self::NotOwner => 6,
            Self::TooManyClients => 7,
            Self::Unknown(b) => b,
        }
    }

    /// From the wire byte.
    pub fn from_byte(b: u8) -> Self {
        match b {
            1 => Self::UnknownType,
            2 => Self::BadLength,
            3 => Self::InvalidWheel,
            4 => Self::MailboxTimeout,
            5 => Self::NotOperational,
            6 => Self::NotOwner,
            7 => Self::TooManyClients,
            other => Self::Unknown(other),
        }
    }
}

/// Appends one framed message to `out`. Payloads longer than [`MAX_PAYLOAD`] are the
/// caller's bug; they are cut to it.
pub fn frame(kind: u8, payload: &[u8], out: &mut Vec<u8>) {
    let payload = &payload[..payload.len().min(MAX_PAYLOAD)];
    out.push(kind);
    out.extend_from_slice(&(payload.len() as u16).to_le_bytes());
    out.extend_from_slice(payload);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_carry_type_and_little_endian_length() {
        let mut out = Vec::new();
        frame(0x02, &[9, 8, 7], &mut out);
        assert_eq!(out, [0x02, 3, 0, 9, 8, 7]);
        out.clear();
        frame(0x81, &[0u8; 300], &mut out);
        assert_eq!(&out[..3], &[0x81, 0x00, 0x01], "payload cut to 256 bytes");
    }
}
