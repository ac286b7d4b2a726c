//! Round trips through the writer and the reader, and damage detection.

use super::params::tests::params;
use super::*;
use crate::link::Direction;
use rota_firmware::drivers::base::{LinkErrorKind, Wheel, STATUS_LEN, WHEELS};
use std::sync::atomic::Ordering;

fn sample() -> Vec<u8> {
    let w = CaptureWriter::new(Vec::new(), &params()).unwrap();
    let mut taps = w.taps();
    taps.urg.bytes(Direction::ToDevice, b"M");
    taps.urg.bytes(Direction::ToDevice, b"D");
    taps.gp9.bytes(Direction::ToHost, b"snp");
    taps.clock.store(10_000, Ordering::Relaxed);
    taps.urg.bytes(Direction::ToHost, b"MD\n");
    let st = [[7u8; STATUS_LEN]; WHEELS];
    taps.base.exchange(&[[1, 2, 3, 4, 5]; WHEELS], Ok(&st));
    taps.base.mailbox(
        Wheel::BackLeft,
        b"\x01\x88\0\0\0\0\0\0",
        Err(LinkErrorKind::MailboxTimeout),
    );
    w.finish().unwrap()
}

#[test]
fn written_capture_reads_back() {
    let bytes = sample();
    let c = read_capture(&bytes).unwrap();
    assert_eq!(c.params, params());
    assert_eq!(c.end_time_us, 10_000);
    assert_eq!(c.events.len(), 5);
    // "M" and "D" were merged into one record.
    assert_eq!(
        c.events[0].kind,
        EventKind::Serial {
            link: CaptureLink::Urg,
            direction: Direction::ToDevice,
            bytes: b"MD".to_vec()
        }
    );
    assert_eq!(c.events[2].time_us, 10_000);
    assert_eq!(
        c.events[3].kind,
        EventKind::Exchange {
            commands: [[1, 2, 3, 4, 5]; WHEELS],
            result: Ok([[7u8; STATUS_LEN]; WHEELS])
        }
    );
    assert_eq!(
        c.events[4].kind,
        EventKind::Mailbox {
            wheel: Wheel::BackLeft,
            request: *b"\x01\x88\0\0\0\0\0\0",
            result: Err(LinkErrorKind::MailboxTimeout)
        }
    );
    // params, 3 serial, 2 + 2 base, end
    assert_eq!(c.records, 9);
}

#[test]
fn every_single_byte_flip_is_detected() {
    let bytes = sample();
    for i in 0..bytes.len() {
        let mut b = bytes.clone();
        b[i] ^= 0x10;
        assert!(read_capture(&b).is_err(), "flip at {i} went unnoticed");
    }
}

#[test]
fn crc_error_names_record_and_offset() {
    let mut bytes = sample();
    let spans = record_spans(&bytes);
    let (off, len) = spans[2];
    bytes[off + RECORD_HEADER_LEN] ^= 1;
    match read_capture(&bytes) {
        Err(CaptureError::BadCrc { record, offset, .. }) => {
            assert_eq!(record, 2);
            assert_eq!(offset, off as u64);
        }
        other => panic!("{other:?}"),
    }
    assert!(fix_record_crc(&mut bytes, off, len));
    assert!(read_capture(&bytes).is_ok());
}

#[test]
fn a_mailbox_request_for_a_fifth_wheel_is_damage() {
    let bytes = sample();
    let spans = record_spans(&bytes);
    // Records: params, 3 serial, exchange + statuses, then the mailbox request (index 6).
    let (off, len) = spans[6];
    assert_eq!(
        u32::from_le_bytes(bytes[off + RECORD_HEADER_LEN..][..4].try_into().unwrap()),
        2,
        "the back-left wheel is number 2 on disk"
    );
    for number in [4u32, 0x0100_0002, u32::MAX] {
        let mut b = bytes.clone();
        b[off + RECORD_HEADER_LEN..][..4].copy_from_slice(&number.to_le_bytes());
        assert!(fix_record_crc(&mut b, off, len));
        assert!(
            matches!(
                read_capture(&b),
                Err(CaptureError::BadPayload { record: 6, .. })
            ),
            "wheel {number}"
        );
    }
}

#[test]
fn every_truncation_is_detected() {
    let bytes = sample();
    for n in 0..bytes.len() {
        let e = read_capture(&bytes[..n]).unwrap_err();
        if n >= MAGIC.len() {
            assert!(
                matches!(e, CaptureError::Truncated { .. }),
                "cut at {n}: {e:?}"
            );
        }
    }
    let mut longer = bytes.clone();
    longer.push(0);
    assert_eq!(
        read_capture(&longer),
        Err(CaptureError::TrailingBytes {
            offset: bytes.len() as u64
        })
    );
}

proptest::proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(data in proptest::collection::vec(proptest::num::u8::ANY, 0..600)) {
        let _ = read_capture(&data);
        let mut with_magic = MAGIC.to_vec();
        with_magic.extend_from_slice(&[1, 0, 0, 0]);
        with_magic.extend_from_slice(&data);
        let _ = read_capture(&with_magic);
    }

    #[test]
    fn edited_records_with_fixed_crc_never_panic(pos in 0usize..4096, val in proptest::num::u8::ANY) {
        let mut bytes = sample();
        let spans = record_spans(&bytes);
        let i = pos % bytes.len();
        bytes[i] = val;
        if let Some(&(off, len)) = spans.iter().find(|(o, l)| i >= *o && i < o + l) {
            fix_record_crc(&mut bytes, off, len);
        }
        let _ = read_capture(&bytes);
    }
}
