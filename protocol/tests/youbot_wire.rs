//! youBot wire formats against byte layouts re-declared from docs/youbot.md §1.2–§1.7.

use proptest::prelude::*;
use rota_protocol::youbot::process::{ControllerMode, StatusFlags, WheelCommand, WheelStatus};
use rota_protocol::youbot::tmcl::{FirmwareVersion, Opcode, TmclReply, TmclRequest, TmclStatus};
use rota_protocol::youbot::{
    Error, TmclReplyRepr, TmclRequestRepr, WheelCommandRepr, WheelStatusRepr,
};

// docs/youbot.md §1.3 / §1.7, re-declared.
const MODE_VELOCITY: u8 = 2;
const SAP: u8 = 5;
const GAP: u8 = 6;
const FW_VERSION: u8 = 136;
const CLEAR_TIMEOUT: u8 = 158;

#[test]
fn velocity_command_4156_rpm_is_little_endian_plus_mode() {
    // 4156 = 0x0000_103C.
    let repr = WheelCommandRepr {
        setpoint: 4156,
        mode: ControllerMode::Velocity,
    };
    assert_eq!(repr.to_bytes(), [0x3C, 0x10, 0x00, 0x00, MODE_VELOCITY]);
    let neg = WheelCommandRepr {
        setpoint: -4156,
        mode: ControllerMode::Velocity,
    };
    assert_eq!(neg.to_bytes(), [0xC4, 0xEF, 0xFF, 0xFF, MODE_VELOCITY]);
    let bytes = [0xC4, 0xEF, 0xFF, 0xFF, 2];
    let parsed = WheelCommandRepr::parse(&WheelCommand::new_checked(&bytes[..]).unwrap()).unwrap();
    assert_eq!(parsed, neg);
    assert_eq!(
        WheelCommand::new_checked(&bytes[..4]).err(),
        Some(Error::Truncated {
            expected: 5,
            got: 4
        })
    );
}

#[test]
fn status_fields_sit_at_0_4_8_12() {
    let mut b = [0u8; 32];
    b[0..4].copy_from_slice(&(-123_456i32).to_le_bytes());
    b[4..8].copy_from_slice(&850i32.to_le_bytes());
    b[8..12].copy_from_slice(&(-100i32).to_le_bytes());
    // Velocity mode (bit 9) + initialised (bit 15) + EtherCAT timeout (bit 16).
    b[12..16].copy_from_slice(&((1u32 << 9) | (1 << 15) | (1 << 16)).to_le_bytes());
    b[24..28].copy_from_slice(&77i32.to_le_bytes());
    let view = WheelStatus::new_checked(&b[..]).unwrap();
    let s = WheelStatusRepr::parse(&view).unwrap();
    assert_eq!(s.position_ticks, -123_456);
    assert_eq!(s.current_ma, 850);
    assert_eq!(s.velocity_rpm, -100);
    assert!(s.flags.contains(StatusFlags::VELOCITY_MODE));
    assert!(s.flags.contains(StatusFlags::INITIALIZED));
    assert!(s.flags.contains(StatusFlags::ETHERCAT_TIMEOUT));
    assert!(!s
        .flags
        .intersects(StatusFlags::I2T_EXCEEDED | StatusFlags::OVER_CURRENT));
    assert_eq!(view.tail().len(), 16);
    assert_eq!(view.youbot_driver_tail().unwrap().target_velocity_rpm, 77);
    // The certain 16 bytes alone parse; the tail reading is then absent.
    let short = WheelStatus::new_checked(&b[..16]).unwrap();
    assert_eq!(WheelStatusRepr::parse(&short).unwrap(), s);
    assert!(short.youbot_driver_tail().is_none());
    assert_eq!(
        WheelStatus::new_checked(&b[..15]).err(),
        Some(Error::Truncated {
            expected: 16,
            got: 15
        })
    );
    // Emitting writes exactly those bytes back.
    let out: [u8; 16] = s.to_bytes();
    assert_eq!(out[..], b[..16]);
}

#[test]
fn flag_bits_match_the_table() {
    let table = [
        (StatusFlags::OVER_CURRENT, 0),
        (StatusFlags::UNDER_VOLTAGE, 1),
        (StatusFlags::OVER_VOLTAGE, 2),
        (StatusFlags::OVER_TEMPERATURE, 3),
        (StatusFlags::MOTOR_HALTED, 4),
        (StatusFlags::HALL_SENSOR_ERROR, 5),
        (StatusFlags::ENCODER_ERROR, 6),
        (StatusFlags::INIT_ERROR, 7),
        (StatusFlags::PWM_MODE, 8),
        (StatusFlags::VELOCITY_MODE, 9),
        (StatusFlags::POSITION_MODE, 10),
        (StatusFlags::CURRENT_MODE, 11),
        (StatusFlags::EMERGENCY_STOP, 12),
        (StatusFlags::FREERUNNING, 13),
        (StatusFlags::POSITION_REACHED, 14),
        (StatusFlags::INITIALIZED, 15),
        (StatusFlags::ETHERCAT_TIMEOUT, 16),
        (StatusFlags::I2T_EXCEEDED, 17),
    ];
    for (flag, bit) in table {
        assert_eq!(flag.bits(), 1u32 << bit, "bit {bit}");
    }
    let mut f = StatusFlags::empty();
    f.set(StatusFlags::I2T_EXCEEDED, true);
    assert_eq!(f.bits(), 0x2_0000);
    f.set(StatusFlags::I2T_EXCEEDED, false);
    assert_eq!(f, StatusFlags::empty());
}

#[test]
fn sap_158_request_is_big_endian() {
    let req = TmclRequestRepr::drive(Opcode::Sap, 158, 1);
    assert_eq!(req.to_bytes(), [0, SAP, CLEAR_TIMEOUT, 0, 0, 0, 0, 1]);
    let gap = TmclRequestRepr::drive(Opcode::Gap, 90, 0x0102_0304);
    assert_eq!(gap.to_bytes(), [0, GAP, 90, 0, 1, 2, 3, 4]);
    let fw = TmclRequestRepr::drive(Opcode::FirmwareVersion, 0, 0);
    assert_eq!(fw.to_bytes()[1], FW_VERSION);
    let back = TmclRequestRepr::parse(&TmclRequest::new_checked(&gap.to_bytes()[..]).unwrap());
    assert_eq!(back, Ok(gap));
}

#[test]
fn reply_layout_and_status_codes() {
    // reply address 2, module 1, status 100, opcode GAP, value -2 big-endian.
    let bytes = [2u8, 1, 100, GAP, 0xFF, 0xFF, 0xFF, 0xFE];
    let r = TmclReplyRepr::parse(&TmclReply::new_checked(&bytes[..]).unwrap()).unwrap();
    assert_eq!(r.reply_address, 2);
    assert_eq!(r.module, 1);
    assert_eq!(r.status, TmclStatus::Ok);
    assert_eq!(r.opcode, Opcode::Gap);
    assert_eq!(r.value, -2);
    assert_eq!(r.to_bytes(), bytes);
    for (code, status) in [
        (100u8, TmclStatus::Ok),
        (2, TmclStatus::InvalidCommand),
        (3, TmclStatus::WrongType),
        (4, TmclStatus::InvalidValue),
        (5, TmclStatus::EepromLocked),
        (6, TmclStatus::CommandNotAvailable),
        (8, TmclStatus::WriteProtected),
        (7, TmclStatus::Unknown(7)),
    ] {
        assert_eq!(TmclStatus::from(code), status);
        assert_eq!(u8::from(status), code);
    }
    for (code, op) in [
        (1u8, Opcode::Ror),
        (2, Opcode::Rol),
        (3, Opcode::Mst),
        (4, Opcode::Mvp),
        (5, Opcode::Sap),
        (6, Opcode::Gap),
        (7, Opcode::Stap),
        (8, Opcode::Rsap),
        (9, Opcode::Sgp),
        (10, Opcode::Ggp),
        (11, Opcode::Stgp),
        (12, Opcode::Rsgp),
        (136, Opcode::FirmwareVersion),
        (13, Opcode::Unknown(13)),
    ] {
        assert_eq!(Opcode::from(code), op);
        assert_eq!(u8::from(op), code);
    }
    assert_eq!(
        TmclReply::new_checked(&bytes[..7]).err(),
        Some(Error::Truncated {
            expected: 8,
            got: 7
        })
    );
}

#[test]
fn firmware_string() {
    let v = FirmwareVersion::parse(b"1632V200").unwrap();
    assert_eq!((v.controller_type, v.version), (1632, 200));
    let old = FirmwareVersion::parse(b"174V148\0").unwrap();
    assert_eq!((old.controller_type, old.version), (174, 148));
    assert_eq!(&v.to_bytes(), b"1632V200");
    assert_eq!(&old.to_bytes(), b"174V148\0");
    for bad in [&b"V200"[..], b"1632X200", b"1632V", b"", b"99999999"] {
        assert_eq!(FirmwareVersion::parse(bad), Err(Error::BadFirmwareString));
    }
}

#[test]
fn modes_keep_unknown() {
    for b in 0u8..=255 {
        assert_eq!(u8::from(ControllerMode::from(b)), b);
    }
    assert_eq!(ControllerMode::from(7), ControllerMode::Initialize);
    assert_eq!(ControllerMode::from(9), ControllerMode::Unknown(9));
}

fn mode() -> impl Strategy<Value = ControllerMode> {
    any::<u8>().prop_map(ControllerMode::from)
}

proptest! {
    #[test]
    fn command_round_trip(setpoint in any::<i32>(), mode in mode()) {
        let r = WheelCommandRepr { setpoint, mode };
        let b = r.to_bytes();
        prop_assert_eq!(WheelCommandRepr::parse(&WheelCommand::new_checked(&b[..]).unwrap()), Ok(r));
    }

    #[test]
    fn status_round_trip(p in any::<i32>(), c in any::<i32>(), v in any::<i32>(), f in any::<u32>()) {
        let r = WheelStatusRepr { position_ticks: p, current_ma: c, velocity_rpm: v, flags: StatusFlags(f) };
        let b: [u8; 32] = r.to_bytes();
        prop_assert_eq!(WheelStatusRepr::from_bytes(&b), Ok(r));
    }

    #[test]
    fn tmcl_round_trip(m in any::<u8>(), o in any::<u8>(), t in any::<u8>(), k in any::<u8>(), v in any::<i32>()) {
        let q = TmclRequestRepr { module: m, opcode: Opcode::from(o), type_number: t, bank: k, value: v };
        prop_assert_eq!(TmclRequestRepr::from_bytes(&q.to_bytes()), Ok(q));
        let r = TmclReplyRepr { reply_address: m, module: k, status: TmclStatus::from(t), opcode: Opcode::from(o), value: v };
        prop_assert_eq!(TmclReplyRepr::from_bytes(&r.to_bytes()), Ok(r));
    }

    #[test]
    fn firmware_round_trip(t in 0u16..10000, v in 0u16..1000) {
        let fw = FirmwareVersion { controller_type: t, version: v };
        prop_assert_eq!(FirmwareVersion::parse(&fw.to_bytes()), Ok(fw));
    }

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..40)) {
        let _ = WheelCommandRepr::parse(&WheelCommand::new_unchecked(&bytes[..]));
        let _ = WheelStatusRepr::from_bytes(&bytes);
        let s = WheelStatus::new_unchecked(&bytes[..]);
        let _ = (s.position_ticks(), s.flags(), s.tail(), s.youbot_driver_tail());
        let _ = TmclRequestRepr::from_bytes(&bytes);
        let _ = TmclReplyRepr::from_bytes(&bytes);
        let r = TmclReply::new_unchecked(&bytes[..]);
        let _ = (r.status(), r.value(), r.opcode());
        let _ = FirmwareVersion::parse(&bytes);
        let short = bytes.len() < 8;
        prop_assert_eq!(TmclRequestRepr::from_bytes(&bytes).is_err(), short);
        prop_assert_eq!(WheelStatusRepr::from_bytes(&bytes).is_err(), bytes.len() < 16);
    }
}
