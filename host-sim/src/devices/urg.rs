//! An emulated Hokuyo URG-04LX-UG01 speaking SCIP 2.0, bytes only (docs/scip.md §7).
//!
//! The emulator keeps the sensor's state (laser, streams, time-adjust mode, motor speed,
//! sensitivity, bit rate, SCIP 1.1 or 2.0) and answers request lines with the replies a real
//! unit sends, built with `rota-protocol`'s encoders: the real VV/PP/II texts of a UG01, the
//! stateful statuses (BM when on gives `02`, CR00 at the default `03`, GD with the laser off
//! `10`...), MD/MS streams with the remaining-scans countdown, and `0E` for commands the URG-04LX
//! does not know. The sensor scans every 100 ms of simulated time; its timestamps are a 24-bit
//! millisecond counter. Same inputs, same bytes.
//!
//! Choices where docs/scip.md leaves a gap: unknown commands get `0E`; too few parameters `0C`,
//! extra parameters `0F`; a SCIP 1.1 unit answers everything but `SCIP2.0` with the one-character
//! status `E`; `SCIP2.0` sent in 2.0 mode gets the one-character status `0`; an MD/MS sent while
//! a stream runs gets `0B` (docs/scip.md §1 "Pipelining"); GD/GS are answered with the next whole scan:
//! the one that begins at or after the request, when it completes a scan period (100 ms) later,
//! so 100–200 ms after the request (docs/devices.md).

use std::collections::VecDeque;

use crate::truth::urg;

use rota_protocol::scip::{
    countdown_echo, Body, Command, Encoding, InfoLine, ReplyRepr, Request, RequestError,
    RequestSplitter, ScanRange, Status, StatusLine,
};

/// Steps the sensor reports, 0..=768; angle(step) = (step − 384)·2π/1024 radians,
/// counter-clockwise positive (docs/scip.md §3). The geometry is the simulator's
/// ([`crate::truth::urg`]).
pub const DEVICE_STEPS: usize = urg::STEPS;

/// Last step index, 768.
const LAST_STEP: u16 = urg::LAST_STEP;

/// One scan every 100 ms at 600 rpm (docs/scip.md §3 "Timing"), microseconds.
pub const SCAN_PERIOD_US: u64 = 100_000;

/// The measurement callback: fills the raw readings of every step.
type Measure<'a> = &'a mut dyn FnMut(&mut [u16; DEVICE_STEPS]);

/// Bit rate after power-up and RS, bits per second (R1 `SBPS`).
const DEFAULT_BIT_RATE: u32 = 19_200;

/// Bit rates SS accepts (docs/scip.md §2 SS), bits per second.
const BIT_RATES: [u32; 7] = [19_200, 38_400, 57_600, 115_200, 250_000, 500_000, 750_000];

/// Timestamps wrap at 2^24 ms (docs/scip.md §3 "Timestamp").
const TIMER_MASK: u64 = 0x00FF_FFFF;

/// Emulator options.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UrgEmulatorConfig {
    /// Start in SCIP 1.1, as a "Classic-URG" whose default is 1.1 (docs/scip.md §4).
    pub scip1_at_power_up: bool,
    /// Sensor timer value at simulated time zero, milliseconds (to test the 24-bit wrap).
    pub clock_offset_ms: u32,
    /// The SERI line's value.
    pub serial: String,
}

impl Default for UrgEmulatorConfig {
    fn default() -> Self {
        Self {
            scip1_at_power_up: false,
            clock_offset_ms: 0,
            serial: "H1510998".into(),
        }
    }
}

#[derive(Debug, Clone)]
struct Stream {
    /// The request line as received; scan messages echo it with the countdown.
    echo: Vec<u8>,
    encoding: Encoding,
    range: ScanRange,
    /// Scans between two sent, in scan periods.
    every: u64,
    /// Messages still to send; `None` until QT.
    left: Option<u8>,
    /// Start of the next scan to send, µs of simulated time.
    next_start_us: u64,
}

/// Request lines kept waiting for an answer at most (behind GD/GS waiting for their scan);
/// more are dropped and counted ([`UrgEmulator::overflowed_requests`]). A host that waits for
/// each reply, as SCIP clients do, never has more than one or two waiting.
pub const MAX_QUEUED_REQUESTS: usize = 16;

/// The emulated sensor.
pub struct UrgEmulator {
    config: UrgEmulatorConfig,
    splitter: RequestSplitter,
    /// Lines received but not answered yet (behind a GD/GS waiting for a measurement).
    /// With the simulated time each arrived, µs.
    pending: VecDeque<(u64, Vec<u8>)>,
    /// Request lines dropped because [`MAX_QUEUED_REQUESTS`] were already waiting.
    overflowed: u64,
    /// Start of the scan the GD/GS being answered reports, µs.
    single_scan_start_us: u64,
    out: Vec<u8>,
    scip1: bool,
    laser: bool,
    time_adjust: bool,
    /// 0 = default speed, 1..=10 levels.
    motor_level: u8,
    high_sensitivity: bool,
    bit_rate: u32,
    /// Simulated time at which the sensor timer read `timer_at_base_ms`, µs.
    timer_base_us: u64,
    timer_at_base_ms: u64,
    stream: Option<Stream>,
    readings: [u16; DEVICE_STEPS],
    now_us: u64,
}

impl UrgEmulator {
    /// A sensor just powered up.
    pub fn new(config: UrgEmulatorConfig) -> Self {
        Self {
            scip1: config.scip1_at_power_up,
            timer_at_base_ms: u64::from(config.clock_offset_ms),
            config,
            splitter: RequestSplitter::new(),
            pending: VecDeque::new(),
            overflowed: 0,
            single_scan_start_us: 0,
            out: Vec::new(),
            laser: false,
            time_adjust: false,
            motor_level: 0,
            high_sensitivity: false,
            bit_rate: DEFAULT_BIT_RATE,
            timer_base_us: 0,
            stream: None,
            readings: [0; DEVICE_STEPS],
            now_us: 0,
        }
    }

    /// Request lines lost so far because [`MAX_QUEUED_REQUESTS`] were already waiting for an
    /// answer (a host writing faster than the sensor answers).
    pub fn overflowed_requests(&self) -> u64 {
        self.overflowed
    }

    /// Whether the laser is lit.
    pub fn laser_on(&self) -> bool {
        self.laser
    }

    /// Whether an MD/MS stream is running.
    pub fn streaming(&self) -> bool {
        self.stream.is_some()
    }

    /// Whether the sensor is in SCIP 1.1.
    pub fn in_scip1(&self) -> bool {
        self.scip1
    }

    /// Whether the sensor is in time-adjust (TM0) mode.
    pub fn in_time_adjust(&self) -> bool {
        self.time_adjust
    }

    /// The sensor timer at simulated time `t_us`, milliseconds, 24 bits.
    pub fn sensor_time_ms(&self, t_us: u64) -> u32 {
        let ms = t_us.saturating_sub(self.timer_base_us) / 1000 + self.timer_at_base_ms;
        (ms & TIMER_MASK) as u32
    }

    /// Takes bytes from the host at simulated time `now_us`; answers each whole request line
    /// at once (GD/GS, and lines behind them, at the next [`UrgEmulator::poll`]).
    pub fn receive(&mut self, now_us: u64, bytes: &[u8]) {
        self.now_us = self.now_us.max(now_us);
        for &b in bytes {
            if let Ok(Some(line)) = self.splitter.push(b) {
                // A sensor's receive buffer is finite: lines past it are lost (and counted).
                if self.pending.len() >= MAX_QUEUED_REQUESTS {
                    self.overflowed += 1;
                    continue;
                }
                let line = line.to_vec();
                self.pending.push_back((self.now_us, line));
                // Lines that need no scan are answered at once, so only those behind a GD/GS
                // count against the limit.
                self.run_pending(None);
            }
        }
    }

    /// Advances to `now_us`: answers waiting GD/GS and sends every MD/MS message due. `measure`
    /// fills the raw readings of steps 0..=768 (millimetres, or error codes < 20) once per
    /// scan needed.
    pub fn poll(&mut self, now_us: u64, measure: &mut dyn FnMut(&mut [u16; DEVICE_STEPS])) {
        self.now_us = self.now_us.max(now_us);
        self.run_pending(Some(measure));
        while let Some(s) = &self.stream {
            if s.next_start_us + SCAN_PERIOD_US > self.now_us {
                break;
            }
            let start = s.next_start_us;
            measure(&mut self.readings);
            self.send_stream_message(start);
        }
    }

    /// Moves every byte the sensor has sent into `out`.
    pub fn drain_output(&mut self, out: &mut Vec<u8>) {
        out.append(&mut self.out);
    }

    fn run_pending(&mut self, mut measure: Option<Measure<'_>>) {
        while let Some((arrived_us, line)) = self.pending.front() {
            let needs_scan = !self.scip1
                && !self.time_adjust
                && self.laser
                && matches!(
                    Request::parse(line),
                    Ok(Request {
                        command: Command::Single { .. },
                        ..
                    })
                );
            if needs_scan {
                // The answer is the next whole scan: the one that begins at or after the
                // request, complete a scan period later (a URG-04LX answers GD in 100–200 ms;
                // a client asking again at once gets one scan per period).
                let start_us = arrived_us.div_ceil(SCAN_PERIOD_US) * SCAN_PERIOD_US;
                if self.now_us < start_us + SCAN_PERIOD_US {
                    return;
                }
                self.single_scan_start_us = start_us;
                let Some(m) = measure.as_mut() else {
                    return;
                };
                m(&mut self.readings);
            }
            let Some((_, line)) = self.pending.pop_front() else {
                return;
            };
            self.execute(&line);
        }
    }

    fn reply(&mut self, echo: &[u8], status: StatusLine, body: Body) {
        let repr = ReplyRepr { echo, status, body };
        let start = self.out.len();
        self.out.resize(start + repr.buffer_len(), 0);
        match repr.emit(&mut self.out[start..]) {
            Ok(n) => self.out.truncate(start + n),
            Err(_) => self.out.truncate(start),
        }
    }

    fn status(&mut self, echo: &[u8], status: Status) {
        self.reply(echo, StatusLine::Scip2(status), Body::Empty);
    }

    fn execute(&mut self, line: &[u8]) {
        if self.scip1 {
            if line == b"SCIP2.0" {
                self.scip1 = false;
                self.reply(line, StatusLine::Scip1(b'0'), Body::Empty);
            } else {
                self.reply(line, StatusLine::Scip1(b'E'), Body::Empty);
            }
            return;
        }
        let req = match Request::parse(line) {
            Ok(r) => r,
            Err(e) => {
                let status = match e {
                    RequestError::TagTooLong { .. } => Status::TagTooLong,
                    RequestError::TagInvalidChar { .. } => Status::TagInvalidChar,
                    RequestError::UnknownCommand { .. } => Status::UndefinedCommandAlt,
                    RequestError::TooFewParameters { .. } => Status::TooFewParameters,
                    RequestError::TrailingParameters { .. } => Status::TooFewParametersAlt,
                    RequestError::NotNumeric { symbol, field } => {
                        Status::Command(not_numeric_code(symbol, field))
                    }
                };
                self.status(line, status);
                return;
            }
        };
        if self.time_adjust && !matches!(req.command, Command::TimeAdjust(_)) {
            self.status(line, Status::UndefinedCommandAlt);
            return;
        }
        match req.command {
            Command::Version => self.info_reply(line, &self.version_lines()),
            Command::Parameters => self.info_reply(line, &parameter_lines()),
            Command::Info => self.info_reply(line, &self.status_lines()),
            Command::LaserOn => {
                if self.laser {
                    self.status(line, Status::Command(2));
                } else {
                    self.laser = true;
                    self.status(line, Status::Ok);
                }
            }
            Command::Quit => {
                self.stop();
                self.status(line, Status::Ok);
            }
            Command::Reset => {
                self.stop();
                self.motor_level = 0;
                self.bit_rate = DEFAULT_BIT_RATE;
                self.timer_base_us = self.now_us;
                self.timer_at_base_ms = 0;
                self.status(line, Status::Ok);
            }
            Command::TimeAdjust(code) => self.time_adjust_command(line, code),
            Command::BitRate(rate) => {
                let status = if !BIT_RATES.contains(&rate) {
                    Status::Command(2)
                } else if rate == self.bit_rate {
                    Status::Command(3)
                } else {
                    self.bit_rate = rate;
                    Status::Ok
                };
                self.status(line, status);
            }
            Command::MotorSpeed(level) => {
                let target = match level {
                    0 | 99 => Some(0),
                    1..=10 => Some(level),
                    _ => None,
                };
                let status = match target {
                    None => Status::Command(2),
                    Some(t) if t == self.motor_level => Status::Command(3),
                    Some(t) => {
                        self.motor_level = t;
                        Status::Ok
                    }
                };
                self.status(line, status);
            }
            Command::Sensitivity(mode) => {
                let status = match mode {
                    0 | 1 if (mode == 1) == self.high_sensitivity => Status::Command(2),
                    0 | 1 => {
                        self.high_sensitivity = mode == 1;
                        Status::Ok
                    }
                    _ => Status::Command(1),
                };
                self.status(line, status);
            }
            Command::Single { encoding, range } => {
                if let Some(code) = range_error(range) {
                    self.status(line, Status::Command(code));
                } else if !self.laser {
                    self.status(line, Status::Command(10));
                } else {
                    let values = self.cluster_values(encoding, range);
                    // The scan's own start time, as the sensor stamps it.
                    let timestamp = self.sensor_time_ms(self.single_scan_start_us);
                    self.reply(
                        line,
                        StatusLine::Scip2(Status::Ok),
                        Body::Scan {
                            timestamp,
                            encoding,
                            values: &values,
                        },
                    );
                }
            }
            Command::Stream {
                encoding,
                range,
                interval,
                scans,
            } => {
                if let Some(code) = range_error(range) {
                    self.status(line, Status::Command(code));
                } else if self.stream.is_some() {
                    self.status(line, Status::BufferShortage);
                } else {
                    self.laser = true;
                    let next_start_us = self.now_us.div_ceil(SCAN_PERIOD_US) * SCAN_PERIOD_US;
                    self.stream = Some(Stream {
                        echo: line.to_vec(),
                        encoding,
                        range,
                        every: u64::from(interval) + 1,
                        left: (scans != 0).then_some(scans),
                        next_start_us,
                    });
                    self.status(line, Status::Ok);
                }
            }
            Command::Scip2 => self.reply(line, StatusLine::Scip1(b'0'), Body::Empty),
        }
    }

    fn time_adjust_command(&mut self, line: &[u8], code: u8) {
        let in_mode = self.time_adjust;
        match (code, in_mode) {
            (0, true) => self.status(line, Status::Command(2)),
            (0, false) => {
                self.stop();
                self.time_adjust = true;
                self.status(line, Status::Ok);
            }
            (1, true) => {
                let t = self.sensor_time_ms(self.now_us);
                self.reply(line, StatusLine::Scip2(Status::Ok), Body::Timestamp(t));
            }
            (1, false) => self.status(line, Status::Command(4)),
            (2, true) => {
                self.time_adjust = false;
                self.status(line, Status::Ok);
            }
            (2, false) => self.status(line, Status::Command(3)),
            _ => self.status(line, Status::Command(1)),
        }
    }

    fn stop(&mut self) {
        self.stream = None;
        self.laser = false;
    }

    fn send_stream_message(&mut self, start_us: u64) {
        let Some(mut s) = self.stream.take() else {
            return;
        };
        let remaining_after = s.left.map_or(0, |n| n.saturating_sub(1));
        let mut echo = vec![0u8; s.echo.len()];
        let timestamp = self.sensor_time_ms(start_us);
        let values = self.cluster_values(s.encoding, s.range);
        if let Ok(n) = countdown_echo(&s.echo, remaining_after, &mut echo) {
            echo.truncate(n);
            self.reply(
                &echo,
                StatusLine::Scip2(Status::ScanData),
                Body::Scan {
                    timestamp,
                    encoding: s.encoding,
                    values: &values,
                },
            );
        }
        s.next_start_us = start_us + s.every * SCAN_PERIOD_US;
        match s.left {
            Some(n) if n <= 1 => self.laser = false,
            Some(n) => {
                s.left = Some(n - 1);
                self.stream = Some(s);
            }
            None => self.stream = Some(s),
        }
    }

    /// Values of `range` from the current readings: each group of `cluster` steps reports its
    /// smallest valid (≥ 20 mm) reading, or its smallest error code if none is valid
    /// (docs/scip.md §2 "Cluster count"); 2-character values are capped at 4095 (docs/scip.md §2 GD/GS).
    fn cluster_values(&self, encoding: Encoding, range: ScanRange) -> Vec<u16> {
        let cluster = usize::from(range.cluster.max(1));
        let start = usize::from(range.start);
        let end = usize::from(range.end).min(DEVICE_STEPS - 1);
        let steps = self.readings.get(start..=end).unwrap_or(&[]);
        let cap = encoding.max().min(u32::from(u16::MAX)) as u16;
        steps
            .chunks(cluster)
            .map(|group| {
                let valid = group.iter().copied().filter(|&v| v >= 20).min();
                let v = valid.or_else(|| group.iter().copied().min()).unwrap_or(0);
                v.min(cap)
            })
            .collect()
    }

    fn info_reply(&mut self, echo: &[u8], lines: &[(&str, String)]) {
        let info: Vec<InfoLine> = lines
            .iter()
            .map(|(name, value)| InfoLine {
                name: name.as_bytes(),
                value: value.as_bytes(),
            })
            .collect();
        self.reply(echo, StatusLine::Scip2(Status::Ok), Body::Info(&info));
    }

    /// VV of a real UG01 (docs/scip.md §2 VV, R3).
    fn version_lines(&self) -> Vec<(&'static str, String)> {
        vec![
            ("VEND", "Hokuyo Automatic Co.,Ltd.".into()),
            ("PROD", "SOKUIKI Sensor URG-04LX-UG01(Simple-URG)".into()),
            ("FIRM", "3.4.03(17/Dec./2012)".into()),
            ("PROT", "SCIP 2.0".into()),
            ("SERI", self.config.serial.clone()),
        ]
    }

    /// II (docs/scip.md §2 II: R1's shape, the UG01's MESM and STAT texts, TIME in 6 hex digits).
    fn status_lines(&self) -> Vec<(&'static str, String)> {
        let scsp = if self.motor_level == 0 {
            "Initial(600[rpm])<-Default setting by user".to_string()
        } else {
            format!("Level {}", self.motor_level)
        };
        let mesm = if self.high_sensitivity {
            "Measuring by High Sensitive Mode"
        } else {
            "Measuring by Normal Mode"
        };
        let sbps = if self.bit_rate == DEFAULT_BIT_RATE {
            format!("{}[bps]<-Default setting by user", self.bit_rate)
        } else {
            format!("{}[bps]", self.bit_rate)
        };
        vec![
            ("MODL", MODEL.into()),
            ("LASR", if self.laser { "ON" } else { "OFF" }.into()),
            ("SCSP", scsp),
            ("MESM", mesm.into()),
            ("SBPS", sbps),
            ("TIME", format!("{:06X}", self.sensor_time_ms(self.now_us))),
            ("STAT", "Sensor works well.".into()),
        ]
    }
}

/// MODL of the URG-04LX and the UG01 alike (docs/scip.md §3).
const MODEL: &str = "URG-04LX(Hokuyo Automatic Co.,Ltd.)";

/// PP of a real URG-04LX (docs/scip.md §2 PP, R1).
fn parameter_lines() -> Vec<(&'static str, String)> {
    vec![
        ("MODL", MODEL.into()),
        ("DMIN", urg::MIN_RANGE_MM.to_string()),
        ("DMAX", urg::MAX_RANGE_MM.to_string()),
        ("ARES", urg::STEPS_PER_REVOLUTION.to_string()),
        ("AMIN", urg::FIRST_MEASURED_STEP.to_string()),
        ("AMAX", urg::LAST_MEASURED_STEP.to_string()),
        ("AFRT", urg::FRONT_STEP.to_string()),
        ("SCAN", "600".into()),
    ]
}

/// GD/GS/MD/MS range statuses: `04` a step beyond 768, `05` end before start.
fn range_error(r: ScanRange) -> Option<u8> {
    if r.start > LAST_STEP || r.end > LAST_STEP {
        Some(4)
    } else if r.end < r.start {
        Some(5)
    } else {
        None
    }
}

/// Command-specific status for a non-decimal parameter field (docs/scip.md §2): GD/GS fields start,
/// end, cluster give `01`–`03`; MD/MS add interval `06` and scans `07`; the one-field commands
/// (SS, CR, TM, HS) give `01`.
fn not_numeric_code(symbol: [u8; 2], field: u8) -> u8 {
    match (&symbol, field) {
        (b"MD" | b"MS", 3) => 6,
        (b"MD" | b"MS", 4) => 7,
        (_, f) => (f + 1).min(3),
    }
}
