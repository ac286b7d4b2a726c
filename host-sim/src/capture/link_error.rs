//! The link-error payload codec (base record subtype 5): a [`LinkErrorKind`] as code, a, b.

use super::format::LINK_ERROR_LEN;
use rota_firmware::drivers::base::LinkErrorKind;

/// Encodes a link error as a link-error record's payload.
pub fn encode_link_error(e: LinkErrorKind) -> [u8; LINK_ERROR_LEN] {
    let (code, a, b) = match e {
        LinkErrorKind::Transport(()) => (1u8, 0u32, 0u32),
        LinkErrorKind::WorkingCounter { expected, received } => {
            (2, u32::from(expected), u32::from(received))
        }
        LinkErrorKind::NotOperational => (3, 0, 0),
        LinkErrorKind::MailboxTimeout => (4, 0, 0),
    };
    let mut out = [0u8; LINK_ERROR_LEN];
    out[0] = code;
    out[1..5].copy_from_slice(&a.to_le_bytes());
    out[5..9].copy_from_slice(&b.to_le_bytes());
    out
}

/// Decodes a link-error payload; `None` for an unknown code (5 included: see the module docs of
/// [`crate::capture`]), out-of-range numbers, or a wrong length.
pub fn decode_link_error(p: &[u8]) -> Option<LinkErrorKind> {
    let p: &[u8; LINK_ERROR_LEN] = p.try_into().ok()?;
    let a = u32::from_le_bytes([p[1], p[2], p[3], p[4]]);
    let b = u32::from_le_bytes([p[5], p[6], p[7], p[8]]);
    match (p[0], a, b) {
        (1, 0, 0) => Some(LinkErrorKind::Transport(())),
        (2, a, b) => Some(LinkErrorKind::WorkingCounter {
            expected: u16::try_from(a).ok()?,
            received: u16::try_from(b).ok()?,
        }),
        (3, 0, 0) => Some(LinkErrorKind::NotOperational),
        (4, 0, 0) => Some(LinkErrorKind::MailboxTimeout),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn link_errors_round_trip() {
        for e in [
            LinkErrorKind::Transport(()),
            LinkErrorKind::WorkingCounter {
                expected: 12,
                received: 65535,
            },
            LinkErrorKind::NotOperational,
            LinkErrorKind::MailboxTimeout,
        ] {
            assert_eq!(decode_link_error(&encode_link_error(e)), Some(e));
        }
        assert_eq!(decode_link_error(&[9, 0, 0, 0, 0, 0, 0, 0, 0]), None);
        // The retired "invalid wheel" code.
        assert_eq!(decode_link_error(&[5, 9, 0, 0, 0, 0, 0, 0, 0]), None);
        assert_eq!(decode_link_error(&[1, 0, 0]), None);
    }
}
