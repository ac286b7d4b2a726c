//! The URG driver against a scripted serial port: each test lists the requests it expects and
//! the bytes the "sensor" answers, and fails if an expected exchange did not happen.

use std::collections::VecDeque;

use embedded_hal_nb::nb;
use embedded_hal_nb::serial::{ErrorKind, ErrorType, Read, Write};
use rota_firmware::drivers::urg::{Scan, UrgConfig, UrgDriver, UrgState, STEPS};
use rota_firmware::time::Instant;

// ---- fixtures, re-declared from docs/scip.md (not imported from rota-protocol) ----

const QT_OK: &[u8] = b"QT\n00P\n\n";
const PP_R1: &[u8] = b"PP\n00P\nMODL:URG-04LX(Hokuyo Automatic Co.,Ltd.);N\nDMIN:20;4\nDMAX:5600;_\nARES:1024;\\\nAMIN:44;7\nAMAX:725;o\nAFRT:384;6\nSCAN:600;e\n\n";
const VV_R1: &[u8] = b"VV\n00P\nVEND:Hokuyo Automatic Co.,Ltd.;[\nPROD:SOKUIKI Sensor URG-04LX;[\nFIRM:3.1.04(02/Aug./2007);a\nPROT:SCIP 2.0;N\nSERI:H0706400;F\n\n";
const MD: &[u8] = b"MD0044072501000\n";
const MD_ACK: &[u8] = b"MD0044072501000\n00P\n\n";

fn sum(bytes: &[u8]) -> u8 {
    (bytes.iter().map(|&b| u32::from(b)).sum::<u32>() & 0x3F) as u8 + 0x30
}

fn enc(value: u32, chars: usize) -> Vec<u8> {
    (0..chars)
        .rev()
        .map(|i| ((value >> (6 * i)) & 0x3F) as u8 + 0x30)
        .collect()
}

/// A scan message: echo, status, timestamp line, 64-character data lines with sums.
fn scan_message(echo: &[u8], status: &[u8; 2], time: u32, ranges: &[u16]) -> Vec<u8> {
    let mut m = echo.to_vec();
    m.push(b'\n');
    m.extend_from_slice(status);
    m.push(sum(status));
    m.push(b'\n');
    let t = enc(time, 4);
    m.extend_from_slice(&t);
    m.push(sum(&t));
    m.push(b'\n');
    let data: Vec<u8> = ranges.iter().flat_map(|&r| enc(r.into(), 3)).collect();
    for line in data.chunks(64) {
        m.extend_from_slice(line);
        m.push(sum(line));
        m.push(b'\n');
    }
    m.push(b'\n');
    m
}

fn ranges(seed: u16) -> Vec<u16> {
    (0..STEPS as u16)
        .map(|i| match (i + seed) % 40 {
            0 => 0,
            1 => 10,
            _ => 20 + (i * 7 + seed * 31) % 5581,
        })
        .collect()
}

fn good_scan(time: u32, seed: u16) -> Vec<u8> {
    scan_message(b"MD0044072501000", b"99", time, &ranges(seed))
}

// ---- the scripted port ----

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PortError;

impl embedded_hal_nb::serial::Error for PortError {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}

struct ScriptedPort {
    /// (expected request bytes, bytes answered once they are written).
    script: VecDeque<(Vec<u8>, Vec<u8>)>,
    written: Vec<u8>,
    unexpected: Vec<u8>,
    rx: VecDeque<u8>,
    /// Bytes the port accepts per poll before `WouldBlock` (None: unlimited).
    write_budget: Option<usize>,
    budget_left: usize,
    finished: bool,
}

impl ScriptedPort {
    fn new() -> Self {
        Self {
            script: VecDeque::new(),
            written: Vec::new(),
            unexpected: Vec::new(),
            rx: VecDeque::new(),
            write_budget: None,
            budget_left: 0,
            finished: false,
        }
    }

    fn expect(&mut self, request: &[u8], reply: &[u8]) -> &mut Self {
        self.script.push_back((request.to_vec(), reply.to_vec()));
        self
    }

    fn expect_connect(&mut self) -> &mut Self {
        self.expect(b"QT\n", QT_OK)
            .expect(b"PP\n", PP_R1)
            .expect(b"VV\n", VV_R1)
            .expect(MD, MD_ACK)
    }

    fn feed(&mut self, bytes: &[u8]) {
        self.rx.extend(bytes.iter().copied());
    }

    fn new_poll(&mut self) {
        self.budget_left = self.write_budget.unwrap_or(usize::MAX);
    }

    fn all_done(&self) -> bool {
        self.script.is_empty() && self.written.is_empty() && self.unexpected.is_empty()
    }

    fn finish(&mut self) {
        self.finished = true;
        assert!(
            self.unexpected.is_empty(),
            "unexpected writes: {:?}",
            String::from_utf8_lossy(&self.unexpected)
        );
        assert!(
            self.written.is_empty(),
            "partial request left: {:?}",
            String::from_utf8_lossy(&self.written)
        );
        assert!(
            self.script.is_empty(),
            "exchanges that did not happen: {:?}",
            self.script
                .iter()
                .map(|(r, _)| String::from_utf8_lossy(r).into_owned())
                .collect::<Vec<_>>()
        );
    }
}

impl Drop for ScriptedPort {
    fn drop(&mut self) {
        if !self.finished && !std::thread::panicking() {
            self.finish();
        }
    }
}

impl ErrorType for ScriptedPort {
    type Error = PortError;
}

impl Read<u8> for ScriptedPort {
    fn read(&mut self) -> nb::Result<u8, PortError> {
        self.rx.pop_front().ok_or(nb::Error::WouldBlock)
    }
}

impl Write<u8> for ScriptedPort {
    fn write(&mut self, word: u8) -> nb::Result<(), PortError> {
        if self.budget_left == 0 {
            return Err(nb::Error::WouldBlock);
        }
        self.budget_left -= 1;
        self.written.push(word);
        let Some((expected, _)) = self.script.front() else {
            self.unexpected.append(&mut self.written);
            return Ok(());
        };
        if !expected.starts_with(&self.written) {
            self.unexpected.append(&mut self.written);
            return Ok(());
        }
        if *expected == self.written {
            let (_, reply) = self.script.pop_front().unwrap_or_default();
            self.rx.extend(reply);
            self.written.clear();
        }
        Ok(())
    }

    fn flush(&mut self) -> nb::Result<(), PortError> {
        Ok(())
    }
}

// ---- helpers ----

/// Polls every `step_ms` from `from_ms` (inclusive) to `to_ms` (exclusive); returns the scans.
fn run(
    driver: &mut UrgDriver,
    port: &mut ScriptedPort,
    from_ms: u64,
    to_ms: u64,
    step_ms: u64,
) -> Vec<Scan> {
    let mut scans = Vec::new();
    let mut t = from_ms;
    while t < to_ms {
        port.new_poll();
        if let Some(s) = driver.poll(Instant::from_millis(t), port) {
            scans.push(s.clone());
        }
        t += step_ms;
    }
    scans
}

/// Connects (QT, PP, VV, MD) within 400 ms and returns the driver.
fn connected(port: &mut ScriptedPort) -> UrgDriver {
    let mut driver = UrgDriver::new(UrgConfig::default());
    port.expect_connect();
    let scans = run(&mut driver, port, 0, 200, 10);
    assert!(scans.is_empty());
    assert!(port.all_done(), "connect incomplete");
    assert_eq!(driver.state(), UrgState::Streaming);
    driver
}

// ---- tests ----

#[test]
fn happy_path_drains_stale_bytes_connects_and_streams() {
    let mut port = ScriptedPort::new();
    // Bytes left over from an earlier session, before the driver's first QT.
    port.feed(b"5P05P05K\n\nMD0044072501000\n99b\nJUG");
    let mut driver = UrgDriver::new(UrgConfig::default());
    port.expect_connect();
    assert_eq!(driver.state(), UrgState::Connecting);
    let scans = run(&mut driver, &mut port, 0, 200, 10);
    assert!(scans.is_empty());
    assert_eq!(driver.state(), UrgState::Streaming);
    port.feed(&good_scan(6_968_830, 1));
    let scans = run(&mut driver, &mut port, 200, 210, 10);
    assert_eq!(scans.len(), 1);
    assert_eq!(scans[0].ranges_mm.to_vec(), ranges(1));
    assert_eq!(scans[0].sensor_time_ms, 6_968_830);
    assert_eq!(scans[0].received_at, Instant::from_millis(200));
    // Two scans queued at once come out one per poll, none lost.
    port.feed(&good_scan(6_968_930, 2));
    port.feed(&good_scan(6_969_030, 3));
    let scans = run(&mut driver, &mut port, 210, 230, 10);
    assert_eq!(scans.len(), 2);
    assert_eq!(scans[1].ranges_mm.to_vec(), ranges(3));
    assert_eq!(driver.last_scan().unwrap().sensor_time_ms, 6_969_030);
    assert_eq!(driver.faults().reconnects, 0);
    port.finish();
}

#[test]
fn rays_follow_the_error_code_rules() {
    let mut scan = Scan::empty();
    scan.ranges_mm[0] = 1000;
    scan.ranges_mm[1] = 0;
    scan.ranges_mm[2] = 7;
    scan.ranges_mm[3] = 19;
    scan.ranges_mm[4] = 20;
    scan.ranges_mm[5] = 5601;
    for r in &mut scan.ranges_mm[6..] {
        *r = 18;
    }
    let rays: Vec<_> = scan.rays().collect();
    // Index 1 (code 0) is "seen free"; the other codes and the value beyond DMAX are skipped.
    assert_eq!(rays.len(), 3);
    assert!((rays[0].range_m.unwrap() - 1.0).abs() < 1e-6);
    assert_eq!(rays[1].range_m, None);
    assert!((rays[2].range_m.unwrap() - 0.02).abs() < 1e-6);
    assert!((rays[0].bearing_rad - Scan::bearing_rad(0)).abs() < 1e-6);
    // step 44 = -119.53 degrees, step 725 = +119.88 degrees, index 340 (step 384) = 0.
    assert!((Scan::bearing_rad(0) + 2.0862).abs() < 1e-3);
    assert!((Scan::bearing_rad(STEPS - 1) - 2.0923).abs() < 1e-3);
    assert_eq!(Scan::bearing_rad(340), 0.0);
}

#[test]
fn bad_checksum_drops_the_scan_and_keeps_streaming() {
    let mut port = ScriptedPort::new();
    let mut driver = connected(&mut port);
    let mut bad = good_scan(1000, 4);
    // Corrupt a data character of the second data line without touching the framing.
    let pos = 16 + 4 + 6 + 66 + 5;
    bad[pos] = if bad[pos] == b'0' { b'1' } else { b'0' };
    port.feed(&bad);
    assert!(run(&mut driver, &mut port, 200, 220, 10).is_empty());
    assert_eq!(driver.faults().checksum, 1);
    port.feed(&good_scan(1100, 5));
    let scans = run(&mut driver, &mut port, 220, 230, 10);
    assert_eq!(scans.len(), 1);
    assert_eq!(scans[0].ranges_mm.to_vec(), ranges(5));
    assert_eq!(driver.faults().reconnects, 0);
    assert_eq!(driver.state(), UrgState::Streaming);
    port.finish();
}

/// After a fault: QT at once, then after the back-off and the drain, a fresh connect.
fn expect_recovery(port: &mut ScriptedPort) {
    port.expect(b"QT\n", QT_OK);
    port.expect_connect();
}

#[test]
fn wrong_echo_reconnects() {
    let mut port = ScriptedPort::new();
    let mut driver = connected(&mut port);
    expect_recovery(&mut port);
    port.feed(&scan_message(b"MD0044072501001", b"99", 5, &ranges(0)));
    assert!(run(&mut driver, &mut port, 200, 210, 10).is_empty());
    assert_eq!(driver.faults().wrong_echo, 1);
    assert_eq!(driver.state(), UrgState::Backoff);
    run(&mut driver, &mut port, 210, 700, 10);
    assert!(port.all_done());
    assert_eq!(driver.state(), UrgState::Streaming);
    assert_eq!(driver.faults().reconnects, 1);
    port.feed(&good_scan(6, 7));
    assert_eq!(run(&mut driver, &mut port, 700, 710, 10).len(), 1);
    port.finish();
}

#[test]
fn error_status_reconnects() {
    let mut port = ScriptedPort::new();
    let mut driver = connected(&mut port);
    expect_recovery(&mut port);
    // `50`: hardware fault inside the stream.
    port.feed(&scan_message(b"MD0044072501000", b"50", 5, &[]));
    run(&mut driver, &mut port, 200, 700, 10);
    assert_eq!(driver.faults().error_status, 1);
    assert_eq!(driver.faults().reconnects, 1);
    assert!(port.all_done());
    assert_eq!(driver.state(), UrgState::Streaming);
    port.finish();
}

#[test]
fn silence_reconnects_with_growing_backoff() {
    let mut port = ScriptedPort::new();
    let mut driver = connected(&mut port);
    // Streaming, then nothing: 300 ms later the driver gives up.
    port.expect(b"QT\n", b"");
    run(&mut driver, &mut port, 200, 460, 10);
    assert_eq!(driver.faults().silence, 0);
    run(&mut driver, &mut port, 460, 560, 10);
    assert_eq!(driver.faults().silence, 1);
    assert_eq!(driver.state(), UrgState::Backoff);
    // The sensor stays mute: back-off 100 ms, drain 140 ms, QT, 300 ms silence, QT again...
    port.expect(b"QT\n", b"").expect(b"QT\n", b"");
    let first = driver.machine().next_backoff();
    run(&mut driver, &mut port, 560, 1200, 10);
    assert_eq!(driver.faults().silence, 2);
    assert!(driver.machine().next_backoff() > first);
    port.expect(b"QT\n", QT_OK)
        .expect(b"PP\n", PP_R1)
        .expect(b"VV\n", VV_R1)
        .expect(MD, MD_ACK);
    run(&mut driver, &mut port, 1200, 1500, 10);
    assert_eq!(driver.state(), UrgState::Streaming);
    port.feed(&good_scan(9, 9));
    assert_eq!(run(&mut driver, &mut port, 1500, 1510, 10).len(), 1);
    assert_eq!(
        driver.machine().next_backoff(),
        UrgConfig::default().backoff_initial
    );
    port.finish();
}

#[test]
fn scip1_unit_is_switched_to_scip2() {
    let mut port = ScriptedPort::new();
    let mut driver = UrgDriver::new(UrgConfig::default());
    port.expect(b"QT\n", b"QT\nE\n\n")
        .expect(b"SCIP2.0\n", b"SCIP2.0\n0\n\n")
        .expect_connect();
    run(&mut driver, &mut port, 0, 300, 10);
    assert_eq!(driver.state(), UrgState::Streaming);
    assert_eq!(driver.faults().scip1_switches, 1);
    assert_eq!(driver.faults().reconnects, 0);
    port.finish();
}

#[test]
fn time_adjust_mode_is_left_with_tm2() {
    let mut port = ScriptedPort::new();
    let mut driver = UrgDriver::new(UrgConfig::default());
    port.expect(b"QT\n", b"QT\n0Ee\n\n")
        .expect(b"TM2\n", b"TM2\n00P\n\n")
        .expect_connect();
    run(&mut driver, &mut port, 0, 300, 10);
    assert_eq!(driver.state(), UrgState::Streaming);
    assert_eq!(driver.faults().time_adjust_exits, 1);
    port.finish();
}

#[test]
fn a_stream_still_running_is_skipped_until_the_qt_echo() {
    let mut port = ScriptedPort::new();
    let mut driver = UrgDriver::new(UrgConfig::default());
    let mut qt_reply = good_scan(1, 1);
    qt_reply.extend_from_slice(QT_OK);
    port.expect(b"QT\n", &qt_reply)
        .expect(b"PP\n", PP_R1)
        .expect(b"VV\n", VV_R1)
        .expect(MD, MD_ACK);
    run(&mut driver, &mut port, 0, 300, 10);
    assert_eq!(driver.state(), UrgState::Streaming);
    assert_eq!(driver.faults().stale_replies, 1);
    assert_eq!(driver.faults().reconnects, 0);
    port.finish();
}

#[test]
fn wrong_parameters_are_refused() {
    let mut port = ScriptedPort::new();
    let mut driver = UrgDriver::new(UrgConfig::default());
    // A UTM-30LX's angular resolution, with a correct sum.
    let ares = b"ARES:1440";
    let mut bad_pp = PP_R1.to_vec();
    let at = bad_pp.windows(9).position(|w| w == b"ARES:1024").unwrap();
    bad_pp[at..at + 9].copy_from_slice(ares);
    bad_pp[at + 10] = sum(ares);
    let bad_pp = &bad_pp[..];
    port.expect(b"QT\n", QT_OK)
        .expect(b"PP\n", bad_pp)
        .expect(b"QT\n", QT_OK);
    run(&mut driver, &mut port, 0, 200, 10);
    assert_eq!(driver.faults().bad_parameters, 1);
    assert_eq!(driver.faults().checksum, 0);
    assert_eq!(driver.state(), UrgState::Backoff);
    port.finish();
}

#[test]
fn timestamps_unwrap_across_the_24_bit_wrap() {
    let mut port = ScriptedPort::new();
    let mut driver = connected(&mut port);
    let mut times = Vec::new();
    for (i, t) in [0xFF_FF00u32, 0xFF_FF64, 0x00_00C8, 0x00_012C]
        .iter()
        .enumerate()
    {
        port.feed(&good_scan(*t, i as u16));
        let scans = run(
            &mut driver,
            &mut port,
            200 + 10 * i as u64,
            210 + 10 * i as u64,
            10,
        );
        times.push(scans[0].sensor_time_ms);
    }
    assert_eq!(
        times,
        vec![0xFF_FF00, 0xFF_FF64, (1 << 24) + 0xC8, (1 << 24) + 0x12C]
    );
    port.finish();
}

#[test]
fn writes_that_would_block_are_retried() {
    let mut port = ScriptedPort::new();
    port.write_budget = Some(1);
    let mut driver = UrgDriver::new(UrgConfig::default());
    port.expect_connect();
    run(&mut driver, &mut port, 0, 400, 5);
    assert_eq!(driver.state(), UrgState::Streaming);
    assert_eq!(driver.faults().silence, 0);
    port.finish();
}

#[test]
fn garbage_between_scans_is_counted_and_skipped() {
    let mut port = ScriptedPort::new();
    let mut driver = connected(&mut port);
    port.feed(b"\x00\x01\xfe\xff\n\n");
    port.feed(&good_scan(50, 3));
    let scans = run(&mut driver, &mut port, 200, 220, 10);
    assert_eq!(scans.len(), 1);
    assert!(driver.faults().framing >= 1);
    assert_eq!(driver.state(), UrgState::Streaming);
    port.finish();
}
