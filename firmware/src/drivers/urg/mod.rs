//! Hokuyo URG-04LX-UG01 driver over SCIP 2.0 (docs/scip.md), sans-IO.
//!
//! Two layers: [`machine`] is the protocol state machine (whole replies in, request bytes and
//! scans out, time passed in); [`UrgDriver`] pumps an `embedded-hal-nb` serial port through a
//! [`ReplyFramer`] into it and writes what it queues, never blocking (`WouldBlock` on write
//! leaves the rest queued for the next poll).
//!
//! Connecting follows Hokuyo's library (docs/scip.md §5 urg_c/urg_library): drain stale bytes, `QT`;
//! a one-character status after the QT echo means SCIP 1.1, answered with `SCIP2.0`; `0E` means
//! time-adjust mode, left with `TM2`; then `PP` (model and every parameter this code relies on
//! checked), `VV`, and the continuous `MD0044072501000` (steps 44..=725, no clustering, until
//! QT). A bad checksum drops that scan; a wrong echo, an error status or 300 ms of silence sends
//! `QT` and reconnects after a bounded exponential back-off. Every fault is counted.

pub mod machine;

use embedded_hal_nb::nb;
use embedded_hal_nb::serial::{Read, Write};
use rota_protocol::scip::ReplyFramer;

use crate::geometry::ScanRay;
use crate::time::{Duration, Instant};

pub use machine::{UrgMachine, UrgState};

/// Values per scan: steps AMIN 44 ..= AMAX 725 (docs/scip.md §3).
pub const STEPS: usize = 682;
/// Step of index 0 (AMIN).
pub const FIRST_STEP: u16 = 44;
/// Step of the last index (AMAX).
pub const LAST_STEP: u16 = 725;
/// Step straight ahead (AFRT).
pub const FRONT_STEP: u16 = 384;
/// Steps per revolution (ARES).
pub const STEPS_PER_TURN: u16 = 1024;
/// Angle between neighbouring steps, radians (360° / [`STEPS_PER_TURN`] ≈ 0.352°).
pub const STEP_RAD: f32 = 2.0 * core::f32::consts::PI / STEPS_PER_TURN as f32;
/// Shortest valid range, millimetres (DMIN); smaller values are error codes (docs/scip.md §3).
pub const MIN_RANGE_MM: u16 = 20;
/// Longest valid range, millimetres (DMAX).
pub const MAX_RANGE_MM: u16 = 5600;

/// The URG-04LX's range error bound at a reading of `range_m` metres, metres: ±30 mm below 1 m,
/// ±3 % of the reading beyond (docs/devices.md). Rota takes it as 3σ of a Gaussian error.
pub fn range_error_bound_m(range_m: f32) -> f32 {
    if range_m < 1.0 {
        0.03
    } else {
        0.03 * range_m
    }
}

/// The σ of the URG-04LX's range error at a reading of `range_m` metres, metres: a third of
/// [`range_error_bound_m`] (10 mm below 1 m, 1 % of the reading beyond).
pub fn range_sigma_m(range_m: f32) -> f32 {
    if range_m < 1.0 {
        0.01
    } else {
        0.01 * range_m
    }
}

/// Bytes read from the port at most per poll, so a port that never runs dry cannot hold the
/// loop (a full MD scan message is 2137 bytes).
const MAX_READS_PER_POLL: usize = 8192;

/// Driver timings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UrgConfig {
    /// Time spent discarding stale bytes before the first `QT` of a connect (urg_library
    /// drains for 140 ms, docs/scip.md §5).
    pub drain: Duration,
    /// Silence after which the sensor is declared lost: no byte for this long while a reply or
    /// a scan is due (a scan comes every 100 ms).
    pub silence_timeout: Duration,
    /// First back-off before reconnecting after a fault.
    pub backoff_initial: Duration,
    /// Longest back-off; each fault in a row doubles it up to this.
    pub backoff_max: Duration,
}

impl Default for UrgConfig {
    fn default() -> Self {
        Self {
            drain: Duration::from_millis(140),
            silence_timeout: Duration::from_millis(300),
            backoff_initial: Duration::from_millis(100),
            backoff_max: Duration::from_millis(3200),
        }
    }
}

/// Fault counters, one per kind, each saturating.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct UrgFaults {
    /// Replies with a wrong status or line sum (the scan is dropped, the stream kept).
    pub checksum: u32,
    /// Replies whose echo is not the request's (reconnects).
    pub wrong_echo: u32,
    /// Replies with an error status (reconnects).
    pub error_status: u32,
    /// Silences longer than [`UrgConfig::silence_timeout`] (reconnects).
    pub silence: u32,
    /// Bytes the framer dropped (invalid byte, overlong line or reply) and replies of a broken
    /// shape.
    pub framing: u32,
    /// Scans with a value count other than [`STEPS`] (dropped).
    pub bad_length: u32,
    /// PP replies whose model or parameters differ from the URG-04LX's (reconnects).
    pub bad_parameters: u32,
    /// Replies to an earlier exchange skipped while connecting (e.g. a stream still running).
    pub stale_replies: u32,
    /// SCIP 1.1 units switched to 2.0.
    pub scip1_switches: u32,
    /// Exits from time-adjust mode (`TM2` after `0E` to `QT`).
    pub time_adjust_exits: u32,
    /// Serial port errors on read or write.
    pub serial: u32,
    /// Reconnects started after a fault.
    pub reconnects: u32,
}

/// One scan of steps 44..=725.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Scan {
    /// Sensor time at step 0, milliseconds, the 24-bit counter unwrapped across its wraps.
    pub sensor_time_ms: u64,
    /// When the poll that completed the scan ran.
    pub received_at: Instant,
    /// Raw values, millimetres, index `i` = step 44 + i; values below 20 are error codes
    /// (docs/scip.md §3 table), never distances.
    pub ranges_mm: [u16; STEPS],
}

impl Scan {
    /// A scan with every value 0.
    pub const fn empty() -> Self {
        Self {
            sensor_time_ms: 0,
            received_at: Instant::ZERO,
            ranges_mm: [0; STEPS],
        }
    }

    /// Bearing of value `index`, radians counter-clockwise from straight ahead:
    /// (step − 384)·2π/1024 with step = 44 + index (docs/scip.md §3).
    pub fn bearing_rad(index: usize) -> f32 {
        let step = i32::from(FIRST_STEP) + index as i32;
        (step - i32::from(FRONT_STEP)) as f32 * STEP_RAD
    }

    /// Rays for the map: valid ranges (20..=5600 mm) give `Some(range_m)` in metres; error code
    /// 0 ("no object, possibly 22 m") gives `None` (seen free); other error codes are skipped.
    pub fn rays(&self) -> impl Iterator<Item = ScanRay> + '_ {
        self.ranges_mm.iter().enumerate().filter_map(|(i, &mm)| {
            let range_m = match mm {
                0 => None,
                MIN_RANGE_MM..=MAX_RANGE_MM => Some(f32::from(mm) * 1e-3),
                _ => return None,
            };
            Some(ScanRay {
                // `i` < STEPS = 682, so it fits.
                beam: i as u16,
                bearing_rad: Scan::bearing_rad(i),
                range_m,
            })
        })
    }
}

/// The URG driver: a [`ReplyFramer`] and the [`UrgMachine`], pumped by [`UrgDriver::poll`].
pub struct UrgDriver {
    framer: ReplyFramer,
    machine: UrgMachine,
}

impl UrgDriver {
    /// A driver that starts connecting at its first poll.
    pub fn new(config: UrgConfig) -> Self {
        Self {
            framer: ReplyFramer::new(),
            machine: UrgMachine::new(config),
        }
    }

    /// Pumps the port (writes what is queued, reads what is available until a scan completes,
    /// writes again) and advances the state machine; returns the scan completed in this call, if
    /// any. Reading stops after one scan so none is overwritten unseen: the rest waits in the
    /// port for the next poll.
    pub fn poll<S: Read<u8> + Write<u8>>(&mut self, now: Instant, port: &mut S) -> Option<&Scan> {
        // Read before checking timers, so bytes that waited in the port count as activity.
        self.pump_writes(port);
        let mut completed = false;
        for _ in 0..MAX_READS_PER_POLL {
            let byte = match port.read() {
                Ok(b) => b,
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(_)) => {
                    self.machine.count_serial_error();
                    break;
                }
            };
            if !self.machine.on_byte(now) {
                // Draining or backing off: stale bytes are dropped unframed.
                self.framer.reset();
                continue;
            }
            match self.framer.push(byte) {
                Ok(Some(reply)) => {
                    let scan = self.machine.on_reply(now, reply);
                    self.sync_framer();
                    if scan {
                        completed = true;
                        break;
                    }
                }
                Ok(None) => {}
                Err(_) => self.machine.count_framing_error(),
            }
        }
        self.machine.tick(now);
        self.sync_framer();
        self.pump_writes(port);
        if completed {
            self.machine.last_scan()
        } else {
            None
        }
    }

    fn sync_framer(&mut self) {
        if self.machine.take_framer_reset() {
            self.framer.reset();
        }
    }

    fn pump_writes<S: Write<u8>>(&mut self, port: &mut S) {
        while let Some(b) = self.machine.peek_tx() {
            match port.write(b) {
                Ok(()) => self.machine.pop_tx(),
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(_)) => {
                    self.machine.count_serial_error();
                    break;
                }
            }
        }
    }

    /// The connection state.
    pub fn state(&self) -> UrgState {
        self.machine.state()
    }

    /// Fault counters.
    pub fn faults(&self) -> &UrgFaults {
        self.machine.faults()
    }

    /// The latest good scan, if any.
    pub fn last_scan(&self) -> Option<&Scan> {
        self.machine.last_scan()
    }

    /// The protocol state machine, for inspection.
    pub fn machine(&self) -> &UrgMachine {
        &self.machine
    }
}
