//! The URG protocol state machine: whole replies in (from a framer), request bytes and scans
//! out. No I/O; time is passed in.

use heapless::Deque;
use rota_protocol::scip::{Encoding, Reply, ReplyError, Status, StatusLine};

use super::{Scan, UrgConfig, UrgFaults, STEPS};
use crate::time::{Duration, Instant};

/// The continuous scan request: steps 44..=725, cluster 1, interval 0, unlimited
/// (docs/scip.md §2 MD/MS; what urg_library's `get_distance` sends).
pub const STREAM_REQUEST: &[u8] = b"MD0044072501000";

/// Parameters checked in the PP reply (docs/scip.md §3): the code relies on every one.
const EXPECTED_PARAMETERS: [(&[u8], &[u8]); 7] = [
    (b"DMIN", b"20"),
    (b"DMAX", b"5600"),
    (b"ARES", b"1024"),
    (b"AMIN", b"44"),
    (b"AMAX", b"725"),
    (b"AFRT", b"384"),
    (b"SCAN", b"600"),
];

/// Stale replies skipped while waiting for the QT echo before giving up (a stream that QT does
/// not stop).
const MAX_STALE_REPLIES: u8 = 16;

/// Mode switches (SCIP 1.1, time adjust) allowed in one connect before it counts as a fault.
const MAX_CONNECT_ROUNDS: u8 = 3;

/// Bytes of requests that can wait to be written; the longest request is 16 bytes.
const TX_CAPACITY: usize = 64;

/// Connection state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum UrgState {
    /// Draining stale bytes or running the connect handshake.
    Connecting,
    /// Scans arriving from the MD stream.
    Streaming,
    /// Waiting after a fault before reconnecting.
    Backoff,
}

/// The request a connect step waits for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Step {
    Quit,
    Scip2,
    LeaveTimeAdjust,
    Parameters,
    Version,
    StreamAck,
}

impl Step {
    fn request(self) -> &'static [u8] {
        match self {
            Step::Quit => b"QT",
            Step::Scip2 => b"SCIP2.0",
            Step::LeaveTimeAdjust => b"TM2",
            Step::Parameters => b"PP",
            Step::Version => b"VV",
            Step::StreamAck => STREAM_REQUEST,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Idle,
    Backoff { until: Instant },
    Draining { until: Instant },
    Awaiting(Step),
    Streaming,
}

/// Unwraps the sensor's 24-bit millisecond timer (docs/scip.md §3 "Timestamp").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct TimeUnwrap {
    last: Option<u32>,
    high: u64,
}

impl TimeUnwrap {
    /// A raw value more than half the range below the previous one is a wrap; a smaller step
    /// back (jitter, a reconnect) is not.
    fn unwrap(&mut self, raw: u32) -> u64 {
        let raw = raw & 0x00FF_FFFF;
        if let Some(last) = self.last {
            if raw < last && last - raw > (1 << 23) {
                self.high += 1 << 24;
            }
        }
        self.last = Some(raw);
        self.high + u64::from(raw)
    }
}

/// The protocol state machine behind [`super::UrgDriver`].
pub struct UrgMachine {
    config: UrgConfig,
    phase: Phase,
    faults: UrgFaults,
    tx: Deque<u8, TX_CAPACITY>,
    /// Last byte received or request queued: the silence timer's start.
    last_activity: Instant,
    backoff: Duration,
    stale: u8,
    rounds: u8,
    time: TimeUnwrap,
    work: [u16; STEPS],
    scan: Scan,
    has_scan: bool,
    framer_reset: bool,
}

fn bump(counter: &mut u32) {
    *counter = counter.saturating_add(1);
}

impl UrgMachine {
    /// A machine that starts draining at its first tick.
    pub fn new(config: UrgConfig) -> Self {
        Self {
            backoff: config.backoff_initial,
            config,
            phase: Phase::Idle,
            faults: UrgFaults::default(),
            tx: Deque::new(),
            last_activity: Instant::ZERO,
            stale: 0,
            rounds: 0,
            time: TimeUnwrap::default(),
            work: [0; STEPS],
            scan: Scan::empty(),
            has_scan: false,
            framer_reset: false,
        }
    }

    /// Connection state.
    pub fn state(&self) -> UrgState {
        match self.phase {
            Phase::Idle | Phase::Draining { .. } | Phase::Awaiting(_) => UrgState::Connecting,
            Phase::Backoff { .. } => UrgState::Backoff,
            Phase::Streaming => UrgState::Streaming,
        }
    }

    /// Fault counters.
    pub fn faults(&self) -> &UrgFaults {
        &self.faults
    }

    /// The latest good scan.
    pub fn last_scan(&self) -> Option<&Scan> {
        self.has_scan.then_some(&self.scan)
    }

    /// The back-off the next fault will wait.
    pub fn next_backoff(&self) -> Duration {
        self.backoff
    }

    /// The next byte to write, if any.
    pub fn peek_tx(&self) -> Option<u8> {
        self.tx.front().copied()
    }

    /// Marks the byte from [`UrgMachine::peek_tx`] as written.
    pub fn pop_tx(&mut self) {
        self.tx.pop_front();
    }

    /// Notes a byte received at `now`; returns whether it should go to the framer (false while
    /// draining or backing off, when bytes are stale).
    pub fn on_byte(&mut self, now: Instant) -> bool {
        self.last_activity = now;
        matches!(self.phase, Phase::Awaiting(_) | Phase::Streaming)
    }

    /// Whether the framer must forget its partial reply (set at each fresh start); clears it.
    pub fn take_framer_reset(&mut self) -> bool {
        core::mem::take(&mut self.framer_reset)
    }

    /// Counts a serial port error.
    pub fn count_serial_error(&mut self) {
        bump(&mut self.faults.serial);
    }

    /// Counts bytes the framer dropped.
    pub fn count_framing_error(&mut self) {
        bump(&mut self.faults.framing);
    }

    /// Advances timers: back-off and drain ends, silence.
    pub fn tick(&mut self, now: Instant) {
        match self.phase {
            Phase::Idle => self.start_drain(now),
            Phase::Backoff { until } if now >= until => self.start_drain(now),
            Phase::Draining { until } if now >= until => {
                self.framer_reset = true;
                self.rounds = 0;
                self.request(now, Step::Quit);
            }
            Phase::Awaiting(_) | Phase::Streaming
                if now.saturating_since(self.last_activity) > self.config.silence_timeout =>
            {
                bump(&mut self.faults.silence);
                self.restart(now);
            }
            _ => {}
        }
    }

    fn start_drain(&mut self, now: Instant) {
        self.phase = Phase::Draining {
            until: now + self.config.drain,
        };
    }

    fn queue(&mut self, bytes: &[u8]) {
        for &b in bytes.iter().chain(b"\n") {
            if self.tx.push_back(b).is_err() {
                bump(&mut self.faults.serial);
                return;
            }
        }
    }

    fn request(&mut self, now: Instant, step: Step) {
        self.queue(step.request());
        self.last_activity = now;
        self.stale = 0;
        self.phase = Phase::Awaiting(step);
    }

    /// Gives up on the current exchange: `QT` (stops any stream), then back off.
    fn restart(&mut self, now: Instant) {
        self.tx.clear();
        self.queue(b"QT");
        self.framer_reset = true;
        self.phase = Phase::Backoff {
            until: now + self.backoff,
        };
        let doubled = Duration::from_micros(self.backoff.as_micros().saturating_mul(2));
        self.backoff = doubled.min(self.config.backoff_max);
        bump(&mut self.faults.reconnects);
    }

    /// Handles one whole reply from the framer; returns whether it completed a good scan.
    pub fn on_reply(&mut self, now: Instant, bytes: &[u8]) -> bool {
        let reply = match Reply::parse(bytes) {
            Ok(r) => r,
            Err(ReplyError::StatusChecksum { .. } | ReplyError::LineChecksum { .. }) => {
                bump(&mut self.faults.checksum);
                return false;
            }
            Err(_) => {
                bump(&mut self.faults.framing);
                return false;
            }
        };
        match self.phase {
            Phase::Awaiting(step) => {
                self.on_connect_reply(now, step, &reply);
                false
            }
            Phase::Streaming => self.on_stream_reply(now, &reply),
            _ => false,
        }
    }

    fn fault_echo(&mut self, now: Instant) {
        bump(&mut self.faults.wrong_echo);
        self.restart(now);
    }

    fn fault_status(&mut self, now: Instant) {
        bump(&mut self.faults.error_status);
        self.restart(now);
    }

    fn on_connect_reply(&mut self, now: Instant, step: Step, reply: &Reply) {
        if reply.echo() != step.request() {
            if step == Step::Quit && self.stale < MAX_STALE_REPLIES {
                // Leftovers of an earlier exchange, e.g. a stream QT has not stopped yet.
                self.stale += 1;
                bump(&mut self.faults.stale_replies);
            } else {
                self.fault_echo(now);
            }
            return;
        }
        let status = reply.status();
        let ok = status == StatusLine::Scip2(Status::Ok);
        match step {
            Step::Quit => match status {
                _ if ok => self.request(now, Step::Parameters),
                StatusLine::Scip1(_) if self.rounds < MAX_CONNECT_ROUNDS => {
                    self.rounds += 1;
                    self.request(now, Step::Scip2);
                }
                StatusLine::Scip2(Status::UndefinedCommandAlt)
                    if self.rounds < MAX_CONNECT_ROUNDS =>
                {
                    self.rounds += 1;
                    self.request(now, Step::LeaveTimeAdjust);
                }
                _ => self.fault_status(now),
            },
            Step::Scip2 => {
                if ok || status == StatusLine::Scip1(b'0') {
                    bump(&mut self.faults.scip1_switches);
                    self.request(now, Step::Quit);
                } else {
                    self.fault_status(now);
                }
            }
            Step::LeaveTimeAdjust => {
                // `03` is "not in the mode": also fine, the next QT tells.
                if ok || status == StatusLine::Scip2(Status::Command(3)) {
                    bump(&mut self.faults.time_adjust_exits);
                    self.request(now, Step::Quit);
                } else {
                    self.fault_status(now);
                }
            }
            Step::Parameters => {
                if !ok {
                    self.fault_status(now);
                } else if parameters_ok(reply) {
                    self.request(now, Step::Version);
                } else {
                    bump(&mut self.faults.bad_parameters);
                    self.restart(now);
                }
            }
            Step::Version => {
                if ok {
                    self.request(now, Step::StreamAck);
                } else {
                    self.fault_status(now);
                }
            }
            Step::StreamAck => {
                if ok {
                    self.phase = Phase::Streaming;
                } else {
                    self.fault_status(now);
                }
            }
        }
    }

    fn on_stream_reply(&mut self, now: Instant, reply: &Reply) -> bool {
        if reply.echo() != STREAM_REQUEST {
            self.fault_echo(now);
            return false;
        }
        match reply.status() {
            StatusLine::Scip2(Status::ScanData | Status::Resumed) => {}
            // A repeated acknowledgement carries no data.
            StatusLine::Scip2(Status::Ok) => return false,
            _ => {
                self.fault_status(now);
                return false;
            }
        }
        let data = match reply.scan(Encoding::Three) {
            Ok(d) => d,
            Err(_) => {
                bump(&mut self.faults.framing);
                return false;
            }
        };
        if data.len() != STEPS {
            bump(&mut self.faults.bad_length);
            return false;
        }
        if data.decode_into(&mut self.work).is_err() {
            bump(&mut self.faults.framing);
            return false;
        }
        self.scan.sensor_time_ms = self.time.unwrap(data.timestamp);
        self.scan.received_at = now;
        self.scan.ranges_mm = self.work;
        self.has_scan = true;
        self.backoff = self.config.backoff_initial;
        true
    }
}

fn parameters_ok(reply: &Reply) -> bool {
    let model_ok = reply
        .info(b"MODL")
        .is_some_and(|m| m.starts_with(b"URG-04LX"));
    model_ok
        && EXPECTED_PARAMETERS
            .iter()
            .all(|(name, value)| reply.info(name) == Some(*value))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_unwrap_across_the_24_bit_wrap() {
        let mut t = TimeUnwrap::default();
        assert_eq!(t.unwrap(0xFF_FF00), 0xFF_FF00);
        assert_eq!(t.unwrap(0x00_0010), (1 << 24) + 0x10);
        assert_eq!(t.unwrap(0x00_0005), (1 << 24) + 5);
        assert_eq!(t.unwrap(0x00_0100), (1 << 24) + 0x100);
    }
}
