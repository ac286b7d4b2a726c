//! The emulator against the protocol crate's parsers, and the firmware driver against the
//! emulator over a `ByteLink`. Request bytes are written out here from docs/gp9.md §1.

use super::*;
use crate::link::ByteLink;
use rota_firmware::drivers::gp9::{Gp9Config, Gp9Driver, Gp9State, GpsStatus};
use rota_firmware::time::Instant;
use rota_protocol::gp9::Framer;

fn pkt(pt: u8, addr: u8, data: &[u8]) -> Vec<u8> {
    let mut v = vec![0x73, 0x6E, 0x70, pt, addr];
    v.extend_from_slice(data);
    let sum: u16 = v.iter().map(|&b| u16::from(b)).sum();
    v.extend_from_slice(&sum.to_be_bytes());
    v
}

fn reading() -> Gp9Reading {
    Gp9Reading {
        north_m: 12.25,
        east_m: -3.5,
        up_m: 1.0,
        roll_rad: 0.02,
        pitch_rad: -0.01,
        yaw_ned_rad: 0.5,
        vel_north_m_s: 0.3,
        vel_east_m_s: 0.4,
        gps_status: 3,
        sats_used: 9,
        hdop: 0.9,
    }
}

/// An emulator that broadcasts nothing, so replies can be compared byte for byte.
fn quiet() -> Gp9Emulator {
    Gp9Emulator::new(Gp9EmulatorConfig {
        com_rates: [0; 7],
        ..Gp9EmulatorConfig::default()
    })
}

fn exchange(emu: &mut Gp9Emulator, t_us: u64, request: &[u8]) -> Vec<u8> {
    emu.receive(t_us, request);
    emu.poll(t_us, &reading());
    let mut out = Vec::new();
    emu.drain_output(&mut out);
    out
}

fn packets(bytes: &[u8]) -> Vec<PacketRepr> {
    let mut f: Framer = Framer::new();
    let mut v = Vec::new();
    f.push(bytes, |e| match e {
        FramerEvent::Packet(p) => v.push(p.repr().unwrap()),
        other => panic!("emulator sent {other:?}"),
    });
    assert_eq!(f.buffered(), 0, "trailing partial packet");
    v
}

#[test]
fn firmware_revision_is_or1a_both_ways() {
    let mut emu = quiet();
    let reply = [
        0x73, 0x6E, 0x70, 0x80, 0xAA, 0x4F, 0x52, 0x31, 0x41, 0x03, 0x8E,
    ];
    assert_eq!(
        exchange(&mut emu, 0, &[0x73, 0x6E, 0x70, 0x00, 0xAA, 0x01, 0xFB]),
        reply
    );
    assert_eq!(
        exchange(&mut emu, 1, &pkt(0x80, 0xAA, &[0, 0, 0, 1])),
        reply
    );
}

#[test]
fn commands_as_pt0_and_as_writes_are_acknowledged() {
    let mut emu = quiet();
    for cmd in [0xAB, 0xAC, 0xAD, 0xAE, 0xB3] {
        assert_eq!(
            exchange(&mut emu, 0, &pkt(0x00, cmd, &[])),
            pkt(0x00, cmd, &[])
        );
        assert_eq!(
            exchange(&mut emu, 0, &pkt(0x80, cmd, &[0, 0, 0, 1])),
            pkt(0x00, cmd, &[])
        );
    }
    // RESET_EKF: COMMAND_COMPLETE is 73 6E 70 00 B3 02 04 (docs/gp9.md §1).
    assert_eq!(
        exchange(&mut emu, 0, &[0x73, 0x6E, 0x70, 0x00, 0xB3, 0x02, 0x04]),
        [0x73, 0x6E, 0x70, 0x00, 0xB3, 0x02, 0x04]
    );
    // Reserved command 0xB0: COMMAND_FAILED.
    assert_eq!(
        exchange(&mut emu, 0, &pkt(0x00, 0xB0, &[])),
        pkt(0x01, 0xB0, &[])
    );
}

#[test]
fn reads_single_and_batch() {
    let mut emu = quiet();
    // DREG_HEALTH: 9 used, HDOP 0.9, 11 in view, GPS_ST 3.
    let out = packets(&exchange(
        &mut emu,
        0,
        &[0x73, 0x6E, 0x70, 0x00, 0x55, 0x01, 0xA6],
    ));
    assert_eq!(out.len(), 1);
    assert_eq!(out[0].packet_type.to_byte(), 0x80);
    let w = out[0].data[0];
    assert_eq!(
        (w >> 26, (w >> 16) & 0x3FF, (w >> 10) & 0x3F, (w >> 5) & 3),
        (9, 9, 11, 3)
    );
    // Batch read of 3 from 0x78 at t = 2 s.
    let out = packets(&exchange(
        &mut emu,
        2_000_000,
        &[0x73, 0x6E, 0x70, 0x4C, 0x78, 0x02, 0x15],
    ));
    assert_eq!(out[0].packet_type.to_byte(), 0xCC);
    assert_eq!(out[0].address, Address::EulerPhiTheta);
    let e = Euler::from_words([out[0].data[0], out[0].data[1], out[0].data[2]]);
    assert!((e.roll_rad - 0.02).abs() < 2e-4 && (e.pitch_rad + 0.01).abs() < 2e-4);
    assert!((e.yaw_rad - 0.5).abs() < 2e-4);
    assert_eq!(e.time_s, 2.0);
    // Home read back: latitude/longitude as float32.
    let out = packets(&exchange(&mut emu, 0, &pkt(0x48, 0x09, &[])));
    assert_eq!(out[0].data[0], 38.7567f32.to_bits());
    assert_eq!(out[0].data[1], (-9.1164f32).to_bits());
    // Past the data registers, or unknown config addresses: COMMAND_FAILED.
    assert_eq!(
        exchange(&mut emu, 0, &pkt(0x4C, 0x99, &[])),
        pkt(0x01, 0x99, &[])
    );
    assert_eq!(
        exchange(&mut emu, 0, &pkt(0x00, 0x50, &[])),
        pkt(0x01, 0x50, &[])
    );
}

#[test]
fn writes_are_stored_and_acknowledged() {
    let mut emu = quiet();
    // COM_RATES5 ← 0x00320A0A: ack 73 6E 70 00 05 01 56.
    let write = [
        0x73, 0x6E, 0x70, 0x80, 0x05, 0x00, 0x32, 0x0A, 0x0A, 0x02, 0x1C,
    ];
    // The ack comes first, then the broadcasts the new rates start at once.
    let out = exchange(&mut emu, 0, &write);
    assert_eq!(out[..7], [0x73, 0x6E, 0x70, 0x00, 0x05, 0x01, 0x56]);
    let started: Vec<u8> = packets(&out[7..])
        .iter()
        .map(|p| p.address.into())
        .collect();
    assert_eq!(started, [0x78, 0x7B, 0x7F]);
    assert_eq!(emu.config_register(5), Some(0x0032_0A0A));
    exchange(&mut emu, 0, &pkt(0x80, 0x05, &[0; 4]));
    // COM_SETTINGS ← 115200 + GPS: ack 73 6E 70 00 00 01 51.
    let write = [
        0x73, 0x6E, 0x70, 0x80, 0x00, 0x50, 0x00, 0x01, 0x00, 0x02, 0x22,
    ];
    let out = exchange(&mut emu, 0, &write);
    assert_eq!(out[..7], [0x73, 0x6E, 0x70, 0x00, 0x00, 0x01, 0x51]);
    // The GPS bit starts the 0x84/BL6 GPS broadcast.
    assert_eq!(packets(&out[7..])[0].address, Address::GpsLatitude);
    exchange(&mut emu, 0, &pkt(0x80, 0x00, &[0x50, 0, 0, 0]));
    // Batch write of two (RATES1, RATES2), acked at the start address.
    assert_eq!(
        exchange(&mut emu, 0, &pkt(0xC8, 0x01, &[1, 2, 3, 4, 5, 6, 7, 8])),
        pkt(0x00, 0x01, &[])
    );
    assert_eq!(emu.config_register(2), Some(0x0506_0708));
    // Data registers are read-only.
    assert_eq!(
        exchange(&mut emu, 0, &pkt(0x80, 0x7B, &[0; 4])),
        pkt(0x01, 0x7B, &[])
    );
}

fn count_over_one_second(emu: &mut Gp9Emulator, start_us: u64) -> Vec<(u8, u8)> {
    let mut out = Vec::new();
    for ms in 0..1000 {
        emu.poll(start_us + ms * 1000, &reading());
    }
    emu.drain_output(&mut out);
    packets(&out)
        .iter()
        .map(|p| (p.address.into(), p.packet_type.register_count()))
        .collect()
}

fn count(v: &[(u8, u8)], addr: u8, regs: u8) -> usize {
    v.iter().filter(|&&p| p == (addr, regs)).count()
}

#[test]
fn broadcasts_from_power_up_at_default_rates() {
    let mut emu = Gp9Emulator::new(Gp9EmulatorConfig::default());
    let got = count_over_one_second(&mut emu, 0);
    assert_eq!(count(&got, 0x78, 3), 20, "Euler 20 Hz");
    assert_eq!(count(&got, 0x7B, 4), 10, "position 10 Hz");
    assert_eq!(count(&got, 0x55, 1), 1, "health 1 Hz");
    assert_eq!(got.len(), 31);
}

#[test]
fn broadcast_rates_follow_com_rates() {
    let mut emu = quiet();
    // Quat 5, Euler 50, position 25, velocity 10 Hz; health code 6 (4 Hz), gyro bias 2 Hz.
    exchange(&mut emu, 0, &pkt(0x80, 0x05, &[5, 50, 25, 10]));
    exchange(&mut emu, 0, &pkt(0x80, 0x06, &[0, 6, 0, 2]));
    let got = count_over_one_second(&mut emu, 1000);
    assert_eq!(count(&got, 0x75, 3), 5);
    assert_eq!(count(&got, 0x78, 3), 50);
    assert_eq!(count(&got, 0x7B, 4), 25);
    assert_eq!(count(&got, 0x7F, 4), 10);
    assert_eq!(count(&got, 0x55, 1), 4);
    assert_eq!(count(&got, 0x91, 3), 2);
    assert_eq!(got.len(), 96);
    // Pose at 10 Hz replaces the Euler and position broadcasts; GPS bit adds 25 Hz GPS.
    exchange(&mut emu, 2_000_000, &pkt(0x80, 0x06, &[10, 0, 0, 0]));
    exchange(&mut emu, 2_000_000, &pkt(0x80, 0x00, &[0x50, 0, 1, 0]));
    let got = count_over_one_second(&mut emu, 2_001_000);
    assert_eq!(count(&got, 0x78, 7), 10);
    assert_eq!(
        count(&got, 0x78, 3) + count(&got, 0x7B, 4) + count(&got, 0x55, 1),
        0
    );
    assert_eq!(count(&got, 0x84, 6), 25);
}

#[test]
fn broadcast_values_match_the_reading() {
    let mut emu = Gp9Emulator::new(Gp9EmulatorConfig::default());
    emu.poll(500_000, &reading());
    let mut out = Vec::new();
    emu.drain_output(&mut out);
    let ps = packets(&out);
    let pos = ps.iter().find(|p| p.address == Address::PositionN).unwrap();
    let n = Ned3::from_words([pos.data[0], pos.data[1], pos.data[2], pos.data[3]]);
    assert_eq!((n.north, n.east, n.up, n.time_s), (12.25, -3.5, 1.0, 0.5));
    let eu = ps
        .iter()
        .find(|p| p.address == Address::EulerPhiTheta)
        .unwrap();
    let yaw = f32::from(registers::high_i16(eu.data[1])) / 5215.189;
    assert!((yaw - 0.5).abs() < 2e-4);
    let h = Health::from_word(
        ps.iter()
            .find(|p| p.address == Address::Health)
            .unwrap()
            .data[0],
    );
    assert_eq!(
        (h.sats_used, h.gps_status, h.overflow),
        (9, GpsStatus::Good, false)
    );
}

#[test]
fn set_home_position_moves_the_origin_of_position() {
    let mut emu = quiet();
    exchange(&mut emu, 0, &pkt(0x00, 0xAE, &[]));
    let out = packets(&exchange(&mut emu, 0, &pkt(0x50, 0x7B, &[])));
    let n = Ned3::from_words([
        out[0].data[0],
        out[0].data[1],
        out[0].data[2],
        out[0].data[3],
    ]);
    assert_eq!((n.north, n.east, n.up), (0.0, 0.0, 0.0));
    let (dn, de) =
        crate::truth::geodesy::north_east_of(Gp9EmulatorConfig::default().home, emu.home());
    assert!((dn - 12.25).abs() < 1e-6 && (de + 3.5).abs() < 1e-6);
    // RESET_TO_FACTORY restores the configured home and rates.
    exchange(&mut emu, 0, &pkt(0x80, 0x01, &[1, 1, 1, 1]));
    exchange(&mut emu, 0, &pkt(0x00, 0xAC, &[]));
    assert_eq!(emu.home(), Gp9EmulatorConfig::default().home);
    assert_eq!(emu.config_register(1), Some(0));
    let mut fresh = Gp9Emulator::new(Gp9EmulatorConfig::default());
    exchange(&mut fresh, 0, &pkt(0x00, 0xAC, &[]));
    assert_eq!(fresh.config_register(5), Some(0x0014_0A00));
}

#[test]
fn overflow_bit_when_rates_exceed_the_baud_rate() {
    let mut emu = quiet();
    // 9600 baud, then Euler 255 Hz: 19 B × 255 × 10 bit > 9600.
    exchange(&mut emu, 0, &pkt(0x80, 0x00, &[0x00, 0, 0, 0]));
    exchange(&mut emu, 0, &pkt(0x80, 0x05, &[0, 255, 0, 0]));
    let out = packets(&exchange(&mut emu, 0, &pkt(0x00, 0x55, &[])));
    let h = out.iter().find(|p| p.address == Address::Health).unwrap();
    assert!(Health::from_word(h.data[0]).overflow);
}

#[test]
fn same_inputs_same_bytes() {
    let run = || {
        let mut emu = Gp9Emulator::new(Gp9EmulatorConfig::default());
        let mut out = Vec::new();
        for ms in 0..300u64 {
            if ms == 50 {
                emu.receive(ms * 1000, &pkt(0x80, 0x05, &[3, 30, 30, 3]));
            }
            let mut r = reading();
            r.north_m += ms as f64 * 0.01;
            emu.poll(ms * 1000, &r);
        }
        emu.drain_output(&mut out);
        out
    };
    let a = run();
    assert!(a.len() > 300, "{}", a.len());
    assert_eq!(a, run());
}

#[test]
fn firmware_driver_configures_emulator_and_gets_the_reading() {
    let (mut host, mut dev) = ByteLink::new().split();
    let mut emu = Gp9Emulator::new(Gp9EmulatorConfig::default());
    let mut driver = Gp9Driver::new(Gp9Config::default());
    let r = Gp9Reading {
        yaw_ned_rad: 0.3,
        ..reading()
    };
    let mut buf = Vec::new();
    let mut now_us = 0;
    while now_us < 1_500_000 {
        driver.poll(Instant::from_micros(now_us), &mut host);
        buf.clear();
        dev.read_all(&mut buf);
        emu.receive(now_us, &buf);
        emu.poll(now_us, &r);
        buf.clear();
        emu.drain_output(&mut buf);
        dev.write(&buf);
        now_us += 5_000;
    }
    driver.poll(Instant::from_micros(now_us), &mut host);
    assert_eq!(driver.state(), Gp9State::Running);
    // What the driver configured: Euler and position at 25 Hz, health 1 Hz, the rest off.
    assert_eq!(emu.config_register(5), Some(0x0019_1900));
    assert_eq!(emu.config_register(6), Some(0x0004_0000));
    for reg in [1, 2, 3, 4, 7] {
        assert_eq!(emu.config_register(reg), Some(0));
    }
    let home = driver.home().unwrap();
    assert!((home.lat_deg - 38.7567).abs() < 1e-5 && (home.lon_deg + 9.1164).abs() < 1e-5);
    let fix = driver.fix(Instant::from_micros(now_us)).expect("fix");
    assert_eq!((fix.north_m, fix.east_m, fix.up_m), (12.25, -3.5, 1.0));
    assert!((fix.yaw_ned_rad - 0.3).abs() < 2e-4);
    let theta = std::f32::consts::FRAC_PI_2 - 0.3;
    assert!(
        (fix.heading_rad - theta).abs() < 2e-4,
        "{}",
        fix.heading_rad
    );
    assert_eq!((fix.gps_status, fix.sats_used), (GpsStatus::Good, 9));
    let f = driver.faults();
    assert_eq!(
        (f.bad_checksums, f.junk_bytes, f.nacks, f.timeouts),
        (0, 0, 0, 0)
    );
}
