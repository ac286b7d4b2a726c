//! Golden vectors: every byte example of docs/gp9.md §1 "Worked byte examples", re-declared here.

use rota_protocol::gp9::registers::{ComRates5, ComSettings, Euler, Health, Ned3};
use rota_protocol::gp9::{Address, Framer, FramerEvent, GpsStatus, PacketRepr};

const READ_HEALTH: [u8; 7] = [0x73, 0x6E, 0x70, 0x00, 0x55, 0x01, 0xA6];
const GET_FW: [u8; 7] = [0x73, 0x6E, 0x70, 0x00, 0xAA, 0x01, 0xFB];
const FW_REPLY: [u8; 11] = [
    0x73, 0x6E, 0x70, 0x80, 0xAA, 0x4F, 0x52, 0x31, 0x41, 0x03, 0x8E,
];
const FLASH_COMMIT: [u8; 7] = [0x73, 0x6E, 0x70, 0x00, 0xAB, 0x01, 0xFC];
const RESET_TO_FACTORY: [u8; 7] = [0x73, 0x6E, 0x70, 0x00, 0xAC, 0x01, 0xFD];
const ZERO_GYROS: [u8; 7] = [0x73, 0x6E, 0x70, 0x00, 0xAD, 0x01, 0xFE];
const SET_HOME: [u8; 7] = [0x73, 0x6E, 0x70, 0x00, 0xAE, 0x01, 0xFF];
const RESET_EKF: [u8; 7] = [0x73, 0x6E, 0x70, 0x00, 0xB3, 0x02, 0x04];
const RESET_EKF_FAILED: [u8; 7] = [0x73, 0x6E, 0x70, 0x01, 0xB3, 0x02, 0x05];
const WRITE_COM_SETTINGS: [u8; 11] = [
    0x73, 0x6E, 0x70, 0x80, 0x00, 0x50, 0x00, 0x01, 0x00, 0x02, 0x22,
];
const ACK_COM_SETTINGS: [u8; 7] = [0x73, 0x6E, 0x70, 0x00, 0x00, 0x01, 0x51];
const WRITE_RATES5: [u8; 11] = [
    0x73, 0x6E, 0x70, 0x80, 0x05, 0x00, 0x32, 0x0A, 0x0A, 0x02, 0x1C,
];
const ACK_RATES5: [u8; 7] = [0x73, 0x6E, 0x70, 0x00, 0x05, 0x01, 0x56];
const BATCH_READ_EULER: [u8; 7] = [0x73, 0x6E, 0x70, 0x4C, 0x78, 0x02, 0x15];
const EULER_BROADCAST: [u8; 19] = [
    0x73, 0x6E, 0x70, 0xCC, 0x78, 0x03, 0x8E, 0xFE, 0x39, 0x20, 0x00, 0x00, 0x00, 0x41, 0x48, 0x00,
    0x00, 0x05, 0x06,
];
const POSITION_BROADCAST: [u8; 23] = [
    0x73, 0x6E, 0x70, 0xD0, 0x7B, 0x3F, 0xC0, 0x00, 0x00, 0xC0, 0x10, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x41, 0x48, 0x00, 0x00, 0x04, 0xF4,
];
const HEALTH_PACKET: [u8; 11] = [
    0x73, 0x6E, 0x70, 0x80, 0x55, 0x20, 0x0C, 0x2C, 0x60, 0x02, 0xDE,
];
/// rsl-comm-py's way of sending ZERO_GYROS: a write of 1 (docs/gp9.md §1, verified).
const ZERO_GYROS_AS_WRITE: [u8; 11] = [
    0x73, 0x6E, 0x70, 0x80, 0xAD, 0x00, 0x00, 0x00, 0x01, 0x02, 0x7F,
];

fn emit(r: &PacketRepr) -> Vec<u8> {
    let mut buf = [0u8; 80];
    let n = r.emit_into(&mut buf).expect("emit");
    assert_eq!(n, r.buffer_len());
    buf[..n].to_vec()
}

fn round_trip(bytes: &[u8], repr: &PacketRepr) {
    assert_eq!(emit(repr), bytes, "encoding of {repr:?}");
    assert_eq!(&PacketRepr::parse_bytes(bytes).expect("parse"), repr);
}

#[test]
fn reads_and_commands() {
    round_trip(&READ_HEALTH, &PacketRepr::read(Address::Health));
    round_trip(&GET_FW, &PacketRepr::command(Address::GetFwRevision));
    round_trip(&FLASH_COMMIT, &PacketRepr::command(Address::FlashCommit));
    round_trip(
        &RESET_TO_FACTORY,
        &PacketRepr::command(Address::ResetToFactory),
    );
    round_trip(&ZERO_GYROS, &PacketRepr::command(Address::ZeroGyros));
    round_trip(&SET_HOME, &PacketRepr::command(Address::SetHomePosition));
    round_trip(&RESET_EKF, &PacketRepr::command_complete(Address::ResetEkf));
    let failed = PacketRepr::parse_bytes(&RESET_EKF_FAILED).unwrap();
    assert!(failed.is_command_failed() && !failed.is_command_complete());
    round_trip(
        &RESET_EKF_FAILED,
        &PacketRepr::command_failed(Address::ResetEkf),
    );
    round_trip(
        &BATCH_READ_EULER,
        &PacketRepr::batch_read(Address::EulerPhiTheta, 3).unwrap(),
    );
    round_trip(
        &ZERO_GYROS_AS_WRITE,
        &PacketRepr::write(Address::ZeroGyros, 1),
    );
}

#[test]
fn firmware_revision_reply_is_or1a() {
    let r = PacketRepr::parse_bytes(&FW_REPLY).unwrap();
    assert_eq!(r.address, Address::GetFwRevision);
    assert_eq!(r.data[0].to_be_bytes(), *b"OR1A");
    round_trip(
        &FW_REPLY,
        &PacketRepr::write(Address::GetFwRevision, u32::from_be_bytes(*b"OR1A")),
    );
}

#[test]
fn writes_and_acks() {
    let cs = ComSettings::from_word(0x5000_0100);
    round_trip(
        &WRITE_COM_SETTINGS,
        &PacketRepr::write(Address::ComSettings, cs.to_word()),
    );
    round_trip(
        &ACK_COM_SETTINGS,
        &PacketRepr::command_complete(Address::ComSettings),
    );
    let rates = ComRates5 {
        quat: 0,
        euler: 50,
        position: 10,
        velocity: 10,
    };
    round_trip(
        &WRITE_RATES5,
        &PacketRepr::write(Address::ComRates5, rates.to_word()),
    );
    let ack = PacketRepr::parse_bytes(&ACK_RATES5).unwrap();
    assert!(ack.is_command_complete());
    assert_eq!(ack.address, Address::ComRates5);
}

#[test]
fn euler_broadcast_decodes_to_the_stated_angles() {
    let r = PacketRepr::parse_bytes(&EULER_BROADCAST).unwrap();
    assert_eq!(r.address, Address::EulerPhiTheta);
    let e = Euler::from_words([r.data[0], r.data[1], r.data[2]]);
    let deg = |d: f32| d.to_radians();
    assert!((e.roll_rad - deg(10.0)).abs() < 2e-4, "{e:?}");
    assert!((e.pitch_rad - deg(-5.0)).abs() < 2e-4);
    assert!((e.yaw_rad - deg(90.0)).abs() < 2e-4);
    assert_eq!(e.time_s, 12.5);
    let again = Euler {
        roll_rad: deg(10.0),
        pitch_rad: deg(-5.0),
        yaw_rad: deg(90.0),
        time_s: 12.5,
    };
    round_trip(
        &EULER_BROADCAST,
        &PacketRepr::with_data(Address::EulerPhiTheta, &again.to_words()).unwrap(),
    );
}

#[test]
fn position_broadcast_decodes() {
    let r = PacketRepr::parse_bytes(&POSITION_BROADCAST).unwrap();
    assert_eq!(r.address, Address::PositionN);
    assert_eq!(r.packet_type.batch_length, 4);
    let p = Ned3::from_words([r.data[0], r.data[1], r.data[2], r.data[3]]);
    assert_eq!((p.north, p.east, p.up, p.time_s), (1.5, -2.25, 0.0, 12.5));
    let words = Ned3 {
        north: 1.5,
        east: -2.25,
        up: 0.0,
        time_s: 12.5,
    }
    .to_words();
    round_trip(
        &POSITION_BROADCAST,
        &PacketRepr::with_data(Address::PositionN, &words).unwrap(),
    );
    assert_eq!(r.word(Address::PositionE), Some(0xC010_0000));
    assert_eq!(r.word(Address::VelocityN), None);
}

#[test]
fn health_packet_decodes() {
    let r = PacketRepr::parse_bytes(&HEALTH_PACKET).unwrap();
    let h = Health::from_word(r.data[0]);
    assert_eq!(h.sats_used, 8);
    assert!((h.hdop() - 1.2).abs() < 1e-6);
    assert_eq!(h.sats_in_view, 11);
    assert_eq!(h.gps_status, GpsStatus::Good);
    round_trip(
        &HEALTH_PACKET,
        &PacketRepr::write(Address::Health, h.to_word()),
    );
}

#[test]
fn framer_cuts_every_example_from_one_stream_with_junk() {
    let all: [&[u8]; 6] = [
        &EULER_BROADCAST,
        b"$PCHRH,junk*00\r\n",
        &POSITION_BROADCAST,
        &HEALTH_PACKET,
        &FW_REPLY,
        &ACK_RATES5,
    ];
    let mut f: Framer = Framer::new();
    let mut got = Vec::new();
    let mut junk = 0;
    for chunk in all {
        f.push(chunk, |e| match e {
            FramerEvent::Packet(p) => got.push(p.as_bytes().to_vec()),
            FramerEvent::Junk { bytes } => junk += bytes,
            other => panic!("unexpected {other:?}"),
        });
    }
    assert_eq!(
        got,
        vec![
            EULER_BROADCAST.to_vec(),
            POSITION_BROADCAST.to_vec(),
            HEALTH_PACKET.to_vec(),
            FW_REPLY.to_vec(),
            ACK_RATES5.to_vec()
        ]
    );
    assert_eq!(junk, 16);
    assert_eq!(f.stats().junk_bytes, 16);
}

#[test]
fn framer_reports_bad_checksum_then_resyncs() {
    let mut bad = HEALTH_PACKET;
    bad[7] ^= 0x01;
    let mut f: Framer = Framer::new();
    let mut events = Vec::new();
    f.push(&bad, |e| events.push(e));
    f.push(&EULER_BROADCAST, |e| events.push(e));
    assert!(matches!(
        events[0],
        FramerEvent::BadChecksum {
            address: 0x55,
            sent: 0x02DE,
            computed: 0x02DF
        }
    ));
    let packets: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            FramerEvent::Packet(p) => Some(p.as_bytes().to_vec()),
            _ => None,
        })
        .collect();
    assert_eq!(packets, vec![EULER_BROADCAST.to_vec()]);
    assert_eq!(f.stats().bad_checksums, 1);
}
