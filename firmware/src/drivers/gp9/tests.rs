//! Driver tests against a scripted serial port. Packet bytes are built here from docs/gp9.md §1
//! (sum checksum, big-endian) rather than with rota-protocol's encoder.

use super::*;
use core::f32::consts::FRAC_PI_2;
use embedded_hal_nb::serial::{ErrorKind, ErrorType};
use std::collections::VecDeque;
use std::vec::Vec;

/// `s n p PT ADDR data… CHK` with the checksum computed here.
fn pkt(pt: u8, addr: u8, data: &[u8]) -> Vec<u8> {
    let mut v = std::vec![0x73, 0x6E, 0x70, pt, addr];
    v.extend_from_slice(data);
    let sum: u16 = v.iter().map(|&b| u16::from(b)).sum();
    v.extend_from_slice(&sum.to_be_bytes());
    v
}

fn write(addr: u8, word: u32) -> Vec<u8> {
    pkt(0x80, addr, &word.to_be_bytes())
}

fn ack(addr: u8) -> Vec<u8> {
    pkt(0x00, addr, &[])
}

fn nack(addr: u8) -> Vec<u8> {
    pkt(0x01, addr, &[])
}

/// Euler 50 Hz … as Rota's defaults write them: Euler 25 Hz, position 25 Hz.
const RATES5_WORD: u32 = 0x0019_1900;
/// Health code 4 (1 Hz) in bits 19:16.
const RATES6_WORD: u32 = 0x0004_0000;
/// Batch read of two registers from 0x09: PT = data 0 | batch | BL 2.
const READ_HOME: [u8; 7] = [0x73, 0x6E, 0x70, 0x48, 0x09, 0x01, 0xA2];

const EULER_YAW_90: [u8; 19] = [
    0x73, 0x6E, 0x70, 0xCC, 0x78, 0x03, 0x8E, 0xFE, 0x39, 0x20, 0x00, 0x00, 0x00, 0x41, 0x48, 0x00,
    0x00, 0x05, 0x06,
];
const POSITION: [u8; 23] = [
    0x73, 0x6E, 0x70, 0xD0, 0x7B, 0x3F, 0xC0, 0x00, 0x00, 0xC0, 0x10, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x41, 0x48, 0x00, 0x00, 0x04, 0xF4,
];
/// 8 used, HDOP 1.2, 11 in view, GPS_ST 3.
const HEALTH_GOOD: [u8; 11] = [
    0x73, 0x6E, 0x70, 0x80, 0x55, 0x20, 0x0C, 0x2C, 0x60, 0x02, 0xDE,
];

fn home_reply(lat: f32, lon: f32) -> Vec<u8> {
    let mut d = lat.to_bits().to_be_bytes().to_vec();
    d.extend_from_slice(&lon.to_bits().to_be_bytes());
    pkt(0xC8, 0x09, &d)
}

enum Step {
    Expect(Vec<u8>),
    Reply(Vec<u8>),
}

/// A serial port that checks every byte written against a script and releases scripted
/// replies only once the writes before them have happened. Dropping it with script left over
/// fails the test.
#[derive(Default)]
struct ScriptPort {
    script: VecDeque<Step>,
    written: Vec<u8>,
    rx: VecDeque<u8>,
    /// Writes to refuse with WouldBlock before accepting again.
    block_writes: usize,
}

#[derive(Debug)]
struct PortError;
impl embedded_hal_nb::serial::Error for PortError {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}

impl ScriptPort {
    fn expect(mut self, bytes: &[u8]) -> Self {
        self.script.push_back(Step::Expect(bytes.to_vec()));
        self
    }
    fn reply(mut self, bytes: &[u8]) -> Self {
        self.script.push_back(Step::Reply(bytes.to_vec()));
        self.release();
        self
    }
    /// Bytes that arrive now, outside the script.
    fn inject(&mut self, bytes: &[u8]) {
        self.rx.extend(bytes.iter().copied());
    }
    fn release(&mut self) {
        while let Some(Step::Reply(_)) = self.script.front() {
            if let Some(Step::Reply(b)) = self.script.pop_front() {
                self.rx.extend(b);
            }
        }
    }
    fn done(&self) -> bool {
        self.script.is_empty() && self.written.is_empty()
    }
}

impl Drop for ScriptPort {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            assert!(
                self.written.is_empty(),
                "unexpected writes {:02X?}",
                self.written
            );
            assert!(self.script.is_empty(), "script not finished");
        }
    }
}

impl ErrorType for ScriptPort {
    type Error = PortError;
}

impl Read<u8> for ScriptPort {
    fn read(&mut self) -> nb::Result<u8, PortError> {
        self.rx.pop_front().ok_or(nb::Error::WouldBlock)
    }
}

impl Write<u8> for ScriptPort {
    fn write(&mut self, b: u8) -> nb::Result<(), PortError> {
        if self.block_writes > 0 {
            self.block_writes -= 1;
            return Err(nb::Error::WouldBlock);
        }
        self.written.push(b);
        let Some(Step::Expect(want)) = self.script.front() else {
            panic!("write {:02X?} with no write expected", self.written);
        };
        assert_eq!(
            self.written[..],
            want[..self.written.len().min(want.len())],
            "written bytes differ from the script"
        );
        if self.written.len() == want.len() {
            self.written.clear();
            self.script.pop_front();
            self.release();
        }
        Ok(())
    }
    fn flush(&mut self) -> nb::Result<(), PortError> {
        Ok(())
    }
}

/// The whole start-up exchange, acknowledged, with home read back.
fn configured_script() -> ScriptPort {
    let mut p = ScriptPort::default();
    for (addr, word) in [
        (1, 0),
        (2, 0),
        (3, 0),
        (4, 0),
        (5, RATES5_WORD),
        (6, RATES6_WORD),
        (7, 0),
    ] {
        p = p.expect(&write(addr, word)).reply(&ack(addr));
    }
    p.expect(&READ_HOME).reply(&home_reply(38.7567, -9.1164))
}

fn ms(t: u64) -> Instant {
    Instant::from_millis(t)
}

fn run(driver: &mut Gp9Driver, port: &mut ScriptPort, from_ms: u64, polls: u64, step_ms: u64) {
    for i in 0..polls {
        driver.poll(ms(from_ms + i * step_ms), port);
    }
}

#[test]
fn happy_path_configures_reads_home_and_yields_a_fix() {
    let mut port = configured_script();
    let mut d = Gp9Driver::new(Gp9Config::default());
    run(&mut d, &mut port, 0, 10, 10);
    assert!(port.done());
    assert_eq!(d.state(), Gp9State::Running);
    let home = d.home().unwrap();
    assert!((home.lat_deg - 38.7567).abs() < 1e-5 && (home.lon_deg + 9.1164).abs() < 1e-5);

    port.inject(&HEALTH_GOOD);
    port.inject(&EULER_YAW_90);
    port.inject(&POSITION);
    d.poll(ms(200), &mut port);
    let f = d.fix(ms(200)).expect("fix");
    assert_eq!((f.north_m, f.east_m, f.up_m), (1.5, -2.25, 0.0));
    assert!((f.yaw_ned_rad - FRAC_PI_2).abs() < 1e-3);
    // Yaw 90° (facing east) is world heading 0.
    assert!(f.heading_rad.abs() < 1e-3, "{}", f.heading_rad);
    assert_eq!((f.gps_status, f.sats_used), (GpsStatus::Good, 8));
    assert_eq!((f.position_at, f.heading_at), (ms(200), ms(200)));
    assert_eq!(*d.faults(), Gp9Faults::default());
}

#[test]
fn yaw_zero_north_is_world_heading_half_pi() {
    let mut port = configured_script();
    let mut d = Gp9Driver::new(Gp9Config {
        require_gps_lock: false,
        ..Gp9Config::default()
    });
    run(&mut d, &mut port, 0, 10, 10);
    // roll 0, pitch 0, yaw -90° (west, raw -8192 = 0xE000), t 0.
    let euler = pkt(0xCC, 0x78, &[0, 0, 0, 0, 0xE0, 0, 0, 0, 0, 0, 0, 0]);
    port.inject(&euler);
    port.inject(&POSITION);
    d.poll(ms(300), &mut port);
    let f = d.fix(ms(300)).expect("no lock required");
    assert!((f.heading_rad.abs() - core::f32::consts::PI).abs() < 1e-3);
    assert_eq!(f.gps_status, GpsStatus::Unknown(0));
}

#[test]
fn no_ack_is_resent_then_faults_after_max_attempts() {
    let w1 = write(1, 0);
    let mut port = ScriptPort::default().expect(&w1).expect(&w1).expect(&w1);
    let mut d = Gp9Driver::new(Gp9Config::default());
    // 100 ms timeout: the first send at 0, resends after 110 and 220 ms, fault after 330 ms.
    run(&mut d, &mut port, 0, 40, 10);
    assert!(port.done());
    assert_eq!(d.state(), Gp9State::Faulted(ConfigStep::WriteRates(1)));
    assert_eq!(d.faults().timeouts, 3);
    // Faulted stays quiet (the port would panic on any further write).
    run(&mut d, &mut port, 400, 20, 50);
}

#[test]
fn late_ack_after_one_timeout_recovers() {
    let w1 = write(1, 0);
    let mut port = ScriptPort::default().expect(&w1).expect(&w1).reply(&ack(1));
    for (addr, word) in [(2, 0), (3, 0), (4, 0), (5, RATES5_WORD), (6, RATES6_WORD)] {
        port = port.expect(&write(addr, word)).reply(&ack(addr));
    }
    port = port
        .expect(&write(7, 0))
        .reply(&ack(7))
        .expect(&READ_HOME)
        .reply(&home_reply(10.0, 20.0));
    let mut d = Gp9Driver::new(Gp9Config::default());
    run(&mut d, &mut port, 0, 40, 10);
    assert_eq!(d.state(), Gp9State::Running);
    assert_eq!(d.faults().timeouts, 1);
    assert_eq!(
        d.home(),
        Some(GeoPoint {
            lat_deg: 10.0,
            lon_deg: 20.0
        })
    );
}

#[test]
fn command_failed_is_a_nack_and_is_retried() {
    let w5 = write(5, RATES5_WORD);
    let mut port = ScriptPort::default();
    for (addr, word) in [(1, 0), (2, 0), (3, 0), (4, 0)] {
        port = port.expect(&write(addr, word)).reply(&ack(addr));
    }
    port = port
        .expect(&w5)
        .reply(&nack(5))
        .expect(&w5)
        .reply(&nack(5))
        .expect(&w5)
        .reply(&nack(5));
    let mut d = Gp9Driver::new(Gp9Config::default());
    run(&mut d, &mut port, 0, 30, 10);
    assert!(port.done());
    assert_eq!(d.faults().nacks, 3);
    assert_eq!(d.faults().timeouts, 0);
    assert_eq!(d.state(), Gp9State::Faulted(ConfigStep::WriteRates(5)));

    // A restart goes through the whole sequence again.
    let mut port = configured_script();
    d.restart();
    run(&mut d, &mut port, 500, 10, 10);
    assert_eq!(d.state(), Gp9State::Running);
}

#[test]
fn ack_for_another_address_does_not_count() {
    let mut port = ScriptPort::default()
        .expect(&write(1, 0))
        .reply(&ack(2))
        .expect(&write(1, 0))
        .reply(&ack(1))
        .expect(&write(2, 0));
    let mut d = Gp9Driver::new(Gp9Config::default());
    run(&mut d, &mut port, 0, 14, 10);
    assert!(port.done());
    assert_eq!(d.state(), Gp9State::Configuring(ConfigStep::WriteRates(2)));
    assert_eq!(d.faults().timeouts, 1);
}

#[test]
fn junk_and_bad_checksums_between_broadcasts_are_counted_and_skipped() {
    let mut port = configured_script();
    let mut d = Gp9Driver::new(Gp9Config::default());
    run(&mut d, &mut port, 0, 10, 10);
    let mut bad_euler = EULER_YAW_90;
    bad_euler[9] ^= 0x40;
    // NMEA-style sentence (RATES7 left on by someone), a corrupted Euler, then good packets,
    // fed one byte per poll.
    let mut stream = b"$PCHRH,1.0,8,3*5A\r\n".to_vec();
    stream.extend_from_slice(&bad_euler);
    stream.extend_from_slice(&HEALTH_GOOD);
    stream.extend_from_slice(&[0x73, 0x6E]); // truncated start
    stream.extend_from_slice(&EULER_YAW_90);
    stream.extend_from_slice(&POSITION);
    for (i, b) in stream.iter().enumerate() {
        port.inject(&[*b]);
        d.poll(ms(100 + i as u64 / 10), &mut port);
    }
    let now = ms(100 + stream.len() as u64 / 10);
    let f = d.fix(now).expect("fix after resync");
    assert!(f.heading_rad.abs() < 1e-3);
    assert_eq!(f.north_m, 1.5);
    let faults = d.faults();
    assert_eq!(faults.bad_checksums, 1);
    assert!(faults.junk_bytes >= 19, "{faults:?}");
}

#[test]
fn stale_pose_gives_no_fix() {
    let mut port = configured_script();
    let mut d = Gp9Driver::new(Gp9Config::default());
    run(&mut d, &mut port, 0, 10, 10);
    port.inject(&HEALTH_GOOD);
    port.inject(&EULER_YAW_90);
    port.inject(&POSITION);
    d.poll(ms(1000), &mut port);
    assert!(d.fix(ms(1250)).is_some());
    assert!(d.fix(ms(1251)).is_none());
    // Fresh heading alone is not enough: position is still old.
    port.inject(&EULER_YAW_90);
    d.poll(ms(1400), &mut port);
    assert!(d.fix(ms(1400)).is_none());
    port.inject(&POSITION);
    d.poll(ms(1410), &mut port);
    assert!(d.fix(ms(1410)).is_some());
}

#[test]
fn missing_lock_when_required_gives_no_fix() {
    let mut port = configured_script();
    let mut d = Gp9Driver::new(Gp9Config::default());
    run(&mut d, &mut port, 0, 10, 10);
    port.inject(&EULER_YAW_90);
    port.inject(&POSITION);
    d.poll(ms(100), &mut port);
    assert!(d.fix(ms(100)).is_none(), "no health yet");
    // Health with GPS_ST = 1 (no lock): 0x00000020.
    port.inject(&pkt(0x80, 0x55, &[0, 0, 0, 0x20]));
    port.inject(&EULER_YAW_90);
    port.inject(&POSITION);
    d.poll(ms(150), &mut port);
    assert!(d.fix(ms(150)).is_none(), "no lock");
    // Good status but the "no GPS packet for 2 s" bit: 0x00000061.
    port.inject(&pkt(0x80, 0x55, &[0, 0, 0, 0x61]));
    d.poll(ms(160), &mut port);
    assert!(d.fix(ms(160)).is_none(), "GPS timeout bit");
    port.inject(&HEALTH_GOOD);
    d.poll(ms(170), &mut port);
    assert!(d.fix(ms(170)).is_some());
    // The lock report itself goes stale after 3 s.
    for t in (200..=3300).step_by(100) {
        port.inject(&EULER_YAW_90);
        port.inject(&POSITION);
        d.poll(ms(t), &mut port);
    }
    assert!(d.fix(ms(3300)).is_none(), "health too old");
}

#[test]
fn blocked_writes_are_buffered_and_timeout_starts_after_sending() {
    let mut port = configured_script();
    port.block_writes = 30;
    let mut d = Gp9Driver::new(Gp9Config::default());
    // Each poll one WouldBlock ends the write burst: 30 polls pass with nothing sent, far
    // beyond the 100 ms timeout, without a timeout being counted.
    run(&mut d, &mut port, 0, 30, 10);
    assert_eq!(d.faults().timeouts, 0);
    run(&mut d, &mut port, 300, 10, 10);
    assert_eq!(d.state(), Gp9State::Running);
    assert_eq!(d.faults().timeouts, 0);
}

#[test]
fn nan_position_is_ignored_and_counted() {
    let mut port = configured_script();
    let mut d = Gp9Driver::new(Gp9Config {
        require_gps_lock: false,
        ..Gp9Config::default()
    });
    run(&mut d, &mut port, 0, 10, 10);
    let nan = f32::NAN.to_bits().to_be_bytes();
    let mut data = nan.to_vec();
    data.extend_from_slice(&[0; 12]);
    port.inject(&pkt(0xD0, 0x7B, &data));
    port.inject(&EULER_YAW_90);
    d.poll(ms(100), &mut port);
    assert!(d.fix(ms(100)).is_none());
    assert_eq!(d.faults().invalid_values, 1);
}

#[test]
fn port_errors_are_counted() {
    struct Broken;
    impl ErrorType for Broken {
        type Error = PortError;
    }
    impl Read<u8> for Broken {
        fn read(&mut self) -> nb::Result<u8, PortError> {
            Err(nb::Error::Other(PortError))
        }
    }
    impl Write<u8> for Broken {
        fn write(&mut self, _: u8) -> nb::Result<(), PortError> {
            Err(nb::Error::Other(PortError))
        }
        fn flush(&mut self) -> nb::Result<(), PortError> {
            Ok(())
        }
    }
    let mut d = Gp9Driver::new(Gp9Config::default());
    d.poll(ms(0), &mut Broken);
    assert_eq!(d.faults().port_errors, 2);
}

proptest::proptest! {
    /// Hostile bytes in any chunking never panic the driver, and the good packets among
    /// them still make a fix.
    #[test]
    fn random_bytes_around_good_packets_never_break_decoding(
        junk in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..300),
        split in 0usize..300,
    ) {
        let mut port = configured_script();
        let mut d = Gp9Driver::new(Gp9Config::default());
        run(&mut d, &mut port, 0, 10, 10);
        let at = split.min(junk.len());
        port.inject(&junk[..at]);
        d.poll(ms(200), &mut port);
        port.inject(&junk[at..]);
        d.poll(ms(201), &mut port);
        // A run of non-sync bytes ends whatever candidate the junk left open.
        port.inject(&[0u8; 67]);
        port.inject(&HEALTH_GOOD);
        port.inject(&EULER_YAW_90);
        port.inject(&POSITION);
        d.poll(ms(202), &mut port);
        let f = d.fix(ms(202));
        proptest::prop_assert!(f.is_some());
        let f = f.unwrap();
        proptest::prop_assert_eq!((f.north_m, f.east_m), (1.5, -2.25));
        proptest::prop_assert_eq!(d.state(), Gp9State::Running);
    }
}

#[test]
fn the_near_certain_radius_holds_99_9_percent_of_a_circular_gaussian() {
    // Rayleigh: P(r > k σ) = exp(−k²/2).
    let k = NEAR_CERTAIN_PER_CEP * CEP_PER_SIGMA;
    let outside = libm::expf(-k * k / 2.0);
    assert!((outside - 0.001).abs() < 2e-5, "{outside}");
    // And the CEP itself is the median: P(r > CEP) = 1/2.
    let median = libm::expf(-CEP_PER_SIGMA * CEP_PER_SIGMA / 2.0);
    assert!((median - 0.5).abs() < 1e-4, "{median}");
}
