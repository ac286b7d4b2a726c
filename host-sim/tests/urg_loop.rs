//! The firmware's URG driver against the emulated URG over an in-memory byte link.

use std::cell::RefCell;
use std::rc::Rc;

use rota_firmware::drivers::urg::{UrgConfig, UrgDriver, UrgState, STEPS};
use rota_firmware::time::Instant;
use rota_host_sim::devices::urg::{UrgEmulator, UrgEmulatorConfig, DEVICE_STEPS};
use rota_host_sim::link::ByteLink;

/// Readings of scan `k`: distances with some error codes mixed in.
fn pattern(k: u32, out: &mut [u16; DEVICE_STEPS]) {
    for (step, v) in out.iter_mut().enumerate() {
        let s = step as u32;
        *v = match (s + k) % 50 {
            0 => 0,
            1 => 7,
            _ => (20 + (s * 13 + k * 101) % 5581) as u16,
        };
    }
}

struct Run {
    scans: Vec<(u64, Vec<u16>)>,
    expected: Rc<RefCell<Vec<Vec<u16>>>>,
    driver: UrgDriver,
}

fn run(config: UrgEmulatorConfig, millis: u64) -> Run {
    let (mut host, mut dev) = ByteLink::new().split();
    let mut emu = UrgEmulator::new(config);
    let mut driver = UrgDriver::new(UrgConfig::default());
    let expected = Rc::new(RefCell::new(Vec::new()));
    let mut k = 0u32;
    let mut scans = Vec::new();
    let mut buf = Vec::new();
    let mut out = Vec::new();
    for ms in (0..millis).step_by(5) {
        let now = Instant::from_millis(ms);
        if let Some(scan) = driver.poll(now, &mut host) {
            scans.push((scan.sensor_time_ms, scan.ranges_mm.to_vec()));
        }
        buf.clear();
        dev.read_all(&mut buf);
        emu.receive(ms * 1000, &buf);
        let exp = expected.clone();
        emu.poll(ms * 1000, &mut |r: &mut [u16; DEVICE_STEPS]| {
            pattern(k, r);
            exp.borrow_mut().push(r[44..=725].to_vec());
            k += 1;
        });
        out.clear();
        emu.drain_output(&mut out);
        dev.write(&out);
    }
    Run {
        scans,
        expected,
        driver,
    }
}

fn check_scans(run: &Run, min_scans: usize) {
    assert!(
        run.scans.len() >= min_scans,
        "only {} scans, faults {:?}",
        run.scans.len(),
        run.driver.faults()
    );
    let expected = run.expected.borrow();
    // Every scan the driver handed out is one the emulator measured, in order.
    let first = expected
        .iter()
        .position(|e| *e == run.scans[0].1)
        .expect("first scan was measured");
    for (i, (_, ranges)) in run.scans.iter().enumerate() {
        assert_eq!(ranges.len(), STEPS);
        assert_eq!(*ranges, expected[first + i], "scan {i}");
    }
    for w in run.scans.windows(2) {
        assert_eq!(w[1].0 - w[0].0, 100, "100 ms between scans");
    }
    assert_eq!(run.driver.state(), UrgState::Streaming);
}

#[test]
fn driver_streams_scans_from_the_emulator() {
    let run = run(UrgEmulatorConfig::default(), 3000);
    check_scans(&run, 25);
    let f = run.driver.faults();
    assert_eq!(f.checksum, 0);
    assert_eq!(f.reconnects, 0);
    assert_eq!(f.scip1_switches, 0);
}

#[test]
fn driver_switches_a_scip1_unit_and_unwraps_time() {
    let run = run(
        UrgEmulatorConfig {
            scip1_at_power_up: true,
            clock_offset_ms: (1 << 24) - 1500,
            ..Default::default()
        },
        4000,
    );
    check_scans(&run, 25);
    assert_eq!(run.driver.faults().scip1_switches, 1);
    assert_eq!(run.driver.faults().reconnects, 0);
    // The run crossed the 24-bit wrap and time kept growing.
    assert!(run.scans.last().unwrap().0 > 1 << 24);
    assert!(run.scans.first().unwrap().0 < 1 << 24);
}
