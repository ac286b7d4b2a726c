//! CH Robotics GP9 GPS-aided AHRS: a sans-IO driver over an `embedded-hal-nb` serial port.
//!
//! Start-up (docs/gp9.md §2 broadcast-rate registers, §3 lessons from the ROS drivers): write
//! CREG_COM_RATES1..7 so the unit broadcasts only what Rota uses (Euler and position at
//! [`Gp9Config::euler_hz`] / [`Gp9Config::position_hz`], health at code
//! [`Gp9Config::health_code`], everything else off, RATES7 ASCII sentences included because they
//! are junk to a binary parser), then batch-read CREG_HOME_NORTH/EAST. Each write must be
//! acknowledged by COMMAND_COMPLETE (PT 0x00, same address); COMMAND_FAILED (CF bit) and silence
//! past [`Gp9Config::ack_timeout`] are retried up to [`Gp9Config::max_attempts`] times, then the
//! driver faults ([`Gp9State::Faulted`]).
//!
//! Broadcasts are decoded in every state, stored by register address: the unit keeps
//! broadcasting whatever it was last configured with, and those values are as good as any.
//! [`Gp9Driver::fix`] hands out a pose only while both position and heading are younger than
//! [`Gp9Config::max_age`] and, if [`Gp9Config::require_gps_lock`], DREG_HEALTH says GPS_ST = 3.
//!
//! Frames (docs/interfaces.md): the GP9 is NED, yaw ψ from north clockwise; the world heading is
//! θ = wrap(π/2 − ψ), counter-clockwise from east.

mod geo;
#[cfg(test)]
mod tests;

pub use geo::{latlon_to_north_east, north_east_to_latlon, GeoPoint};
pub use rota_protocol::gp9::GpsStatus;

/// The GP9's position accuracy: circular error probable, metres (docs/gp9.md §5). The estimator's
/// GPS σ and a mission's goal uncertainty both follow from it.
pub const CEP_M: f32 = 2.5;
/// A circular Gaussian's CEP (its median radial error) in units of its σ per axis:
/// `σ = CEP / CEP_PER_SIGMA`.
pub const CEP_PER_SIGMA: f32 = 1.1774;
/// The radius that holds 99.9 % of a circular Gaussian's errors, in units of its CEP:
/// `√(−2 ln 0.001) / CEP_PER_SIGMA` (3.717 σ). Twice the CEP holds only 94 %: one fix in
/// sixteen lies farther off.
pub const NEAR_CERTAIN_PER_CEP: f32 = 3.157;

use embedded_hal_nb::nb;
use embedded_hal_nb::serial::{Read, Write};
use rota_protocol::gp9::registers::{
    self, ComRates1, ComRates2, ComRates3, ComRates4, ComRates5, ComRates6, ComRates7, Health,
    RateCode,
};
use rota_protocol::gp9::{Address, Framer, FramerEvent, PacketRepr, MAX_PACKET_LEN};

use crate::geometry::wrap_angle;
use crate::time::{Duration, Instant};

/// Most bytes taken from the port in one `poll`, so a babbling port cannot stall the loop.
const MAX_READ_PER_POLL: usize = 1024;

/// Driver settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Gp9Config {
    /// Refuse a fix unless DREG_HEALTH reports a good GPS lock (GPS_ST = 3).
    pub require_gps_lock: bool,
    /// Oldest position or heading [`Gp9Driver::fix`] accepts (default 250 ms).
    pub max_age: Duration,
    /// Oldest DREG_HEALTH that still vouches for the lock (default 3 s; health comes at 1 Hz).
    pub max_health_age: Duration,
    /// Euler broadcast rate written to COM_RATES5, Hz (default 25).
    pub euler_hz: u8,
    /// Position broadcast rate written to COM_RATES5, Hz (default 25, the GPS's own rate).
    pub position_hz: u8,
    /// Health rate code written to COM_RATES6 (default 4 = 1 Hz; docs/gp9.md §2 code table).
    pub health_code: u8,
    /// Time to wait for an acknowledgement after a request has left, before resending.
    pub ack_timeout: Duration,
    /// Sends of one request before the driver faults (default 3).
    pub max_attempts: u8,
    /// Time in [`Gp9State::Faulted`] before the configuration starts again from the first step
    /// (default 2 s): a unit that was silent at power-up, or unplugged for a while, is brought
    /// back without anyone calling [`Gp9Driver::restart`].
    pub retry_after: Duration,
}

impl Default for Gp9Config {
    fn default() -> Self {
        Self {
            require_gps_lock: true,
            max_age: Duration::from_millis(250),
            max_health_age: Duration::from_millis(3000),
            euler_hz: 25,
            position_hz: 25,
            health_code: 4,
            ack_timeout: Duration::from_millis(100),
            max_attempts: 3,
            retry_after: Duration::from_millis(2000),
        }
    }
}

/// A pose from the GP9, in both its NED frame and Rota's world frame.
#[derive(Clone, Copy, Debug)]
pub struct Gp9Fix {
    /// POSITION_N: metres north of the GP9's home (world y).
    pub north_m: f32,
    /// POSITION_E: metres east of the GP9's home (world x).
    pub east_m: f32,
    /// POSITION_UP: altitude, metres.
    pub up_m: f32,
    /// Yaw ψ, radians from north, clockwise (GP9 NED).
    pub yaw_ned_rad: f32,
    /// World heading θ = wrap(π/2 − ψ), radians counter-clockwise from east.
    pub heading_rad: f32,
    /// When the position was received.
    pub position_at: Instant,
    /// When the heading was received.
    pub heading_at: Instant,
    /// GPS_ST from the latest DREG_HEALTH (`Unknown(0)` before the first one).
    pub gps_status: GpsStatus,
    /// Satellites used, from the latest DREG_HEALTH.
    pub sats_used: u8,
}

/// A step of the start-up configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConfigStep {
    /// Writing CREG_COM_RATES`n` (1..=7).
    WriteRates(u8),
    /// Batch-reading CREG_HOME_NORTH and CREG_HOME_EAST.
    ReadHome,
}

/// Where the driver is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gp9State {
    /// Configuring the unit; broadcasts are already decoded.
    Configuring(ConfigStep),
    /// Configured; decoding broadcasts.
    Running,
    /// A step was not acknowledged after [`Gp9Config::max_attempts`] sends; broadcasts are
    /// still decoded. [`Gp9Driver::restart`] tries again.
    Faulted(ConfigStep),
}

/// Counts of what went wrong (saturating).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Gp9Faults {
    /// Configurations started again after [`Gp9Config::retry_after`] in the faulted state.
    pub restarts: u32,
    /// Candidate packets with a bad checksum.
    pub bad_checksums: u32,
    /// Bytes discarded between packets.
    pub junk_bytes: u32,
    /// Candidate packets with an impossible PT byte.
    pub invalid_headers: u32,
    /// COMMAND_FAILED answers to our requests.
    pub nacks: u32,
    /// Requests that got no answer within the timeout.
    pub timeouts: u32,
    /// Errors (other than WouldBlock) reported by the serial port.
    pub port_errors: u32,
    /// Register values that decode to NaN or infinity, ignored.
    pub invalid_values: u32,
    /// DREG_HEALTH reports with the TX overflow bit (rates too high for the baud rate).
    pub overflows: u32,
}

fn bump(c: &mut u32) {
    *c = c.saturating_add(1);
}

#[derive(Clone, Copy, Debug)]
struct Pending {
    step: ConfigStep,
    attempts: u8,
    /// When the request's last byte left; `None` while it is still being written.
    sent_at: Option<Instant>,
}

/// The GP9 driver. Owns no port: hand one to [`Gp9Driver::poll`] each cycle.
pub struct Gp9Driver {
    config: Gp9Config,
    state: Gp9State,
    framer: Framer,
    faults: Gp9Faults,
    pending: Option<Pending>,
    tx: [u8; MAX_PACKET_LEN],
    tx_len: usize,
    tx_pos: usize,
    roll_rad: f32,
    pitch_rad: f32,
    yaw_rad: f32,
    heading_at: Option<Instant>,
    north_m: f32,
    east_m: f32,
    up_m: f32,
    position_at: Option<Instant>,
    health: Option<(Health, Instant)>,
    home_lat: Option<f32>,
    home_lon: Option<f32>,
    faulted_at: Option<Instant>,
}

impl Gp9Driver {
    /// A driver that starts configuring the unit on its first `poll`.
    pub fn new(config: Gp9Config) -> Self {
        Self {
            config,
            state: Gp9State::Configuring(ConfigStep::WriteRates(1)),
            framer: Framer::new(),
            faults: Gp9Faults::default(),
            pending: None,
            tx: [0; MAX_PACKET_LEN],
            tx_len: 0,
            tx_pos: 0,
            roll_rad: 0.0,
            pitch_rad: 0.0,
            yaw_rad: 0.0,
            heading_at: None,
            north_m: 0.0,
            east_m: 0.0,
            up_m: 0.0,
            position_at: None,
            health: None,
            home_lat: None,
            home_lon: None,
            faulted_at: None,
        }
    }

    /// Starts the configuration again from the first step (after a fault, or a unit reset).
    pub fn restart(&mut self) {
        self.state = Gp9State::Configuring(ConfigStep::WriteRates(1));
        self.pending = None;
        self.faulted_at = None;
    }

    /// One cycle: read what the port has, answer the protocol, write what is queued.
    pub fn poll<S: Read<u8> + Write<u8>>(&mut self, now: Instant, port: &mut S) {
        self.pump_rx(now, port);
        self.advance(now);
        self.pump_tx(now, port);
    }

    /// The latest fix, or `None` if position or heading is older than `max_age`, or GPS lock is
    /// required and missing (no DREG_HEALTH within `max_health_age`, GPS_ST ≠ 3, or the
    /// "no GPS packet for 2 s" bit).
    pub fn fix(&self, now: Instant) -> Option<Gp9Fix> {
        let heading_at = self.heading_at?;
        let position_at = self.position_at?;
        if now - heading_at > self.config.max_age || now - position_at > self.config.max_age {
            return None;
        }
        let health = self
            .health
            .filter(|(_, at)| now - *at <= self.config.max_health_age)
            .map(|(h, _)| h);
        if self.config.require_gps_lock {
            let h = health?;
            if h.gps_status != GpsStatus::Good || h.gps_timeout {
                return None;
            }
        }
        Some(Gp9Fix {
            north_m: self.north_m,
            east_m: self.east_m,
            up_m: self.up_m,
            yaw_ned_rad: self.yaw_rad,
            heading_rad: wrap_angle(core::f32::consts::FRAC_PI_2 - self.yaw_rad),
            position_at,
            heading_at,
            gps_status: health.map_or(GpsStatus::Unknown(0), |h| h.gps_status),
            sats_used: health.map_or(0, |h| h.sats_used),
        })
    }

    /// The unit's home, read back from CREG_HOME_NORTH/EAST at start-up (float32 degrees, so
    /// about 0.4 m coarse; docs/gp9.md §2 precision note).
    pub fn home(&self) -> Option<GeoPoint> {
        Some(GeoPoint {
            lat_deg: f64::from(self.home_lat?),
            lon_deg: f64::from(self.home_lon?),
        })
    }

    /// The latest DREG_HEALTH and when it arrived.
    pub fn health(&self) -> Option<(Health, Instant)> {
        self.health
    }

    /// Latest roll and pitch, radians (NED), whatever their age.
    pub fn attitude(&self) -> (f32, f32) {
        (self.roll_rad, self.pitch_rad)
    }

    /// Where the driver is.
    pub fn state(&self) -> Gp9State {
        self.state
    }

    /// Fault counters.
    pub fn faults(&self) -> &Gp9Faults {
        &self.faults
    }

    /// The packet a configuration step sends.
    fn request(&self, step: ConfigStep) -> PacketRepr {
        let c = &self.config;
        match step {
            ConfigStep::WriteRates(n) => {
                let word = match n {
                    1 => ComRates1::default().to_word(),
                    2 => ComRates2::default().to_word(),
                    3 => ComRates3::default().to_word(),
                    4 => ComRates4::default().to_word(),
                    5 => ComRates5 {
                        quat: 0,
                        euler: c.euler_hz,
                        position: c.position_hz,
                        velocity: 0,
                    }
                    .to_word(),
                    6 => ComRates6 {
                        pose: 0,
                        health: RateCode(c.health_code),
                        variance: 0,
                        gyro_bias: 0,
                    }
                    .to_word(),
                    _ => ComRates7::default().to_word(),
                };
                // RATES1..7 are addresses 0x01..=0x07.
                PacketRepr::write(Address::from(n), word)
            }
            ConfigStep::ReadHome => PacketRepr::batch_read(Address::HomeNorth, 2)
                .unwrap_or_else(|| PacketRepr::read(Address::HomeNorth)),
        }
    }

    fn next_step(step: ConfigStep) -> Option<ConfigStep> {
        match step {
            ConfigStep::WriteRates(n) if n < 7 => Some(ConfigStep::WriteRates(n + 1)),
            ConfigStep::WriteRates(_) => Some(ConfigStep::ReadHome),
            ConfigStep::ReadHome => None,
        }
    }

    fn queue(&mut self, repr: &PacketRepr) {
        match repr.emit_into(&mut self.tx) {
            Ok(n) => {
                self.tx_len = n;
                self.tx_pos = 0;
            }
            // Our own requests always fit; should one not, send nothing and let it time out.
            Err(_) => {
                self.tx_len = 0;
                self.tx_pos = 0;
            }
        }
    }

    fn send_step(&mut self, step: ConfigStep, attempts: u8) {
        let repr = self.request(step);
        self.queue(&repr);
        self.pending = Some(Pending {
            step,
            attempts,
            sent_at: None,
        });
        self.state = Gp9State::Configuring(step);
    }

    /// A request failed (nack or timeout): resend, or fault after `max_attempts` sends.
    fn retry(&mut self, p: Pending) {
        if p.attempts >= self.config.max_attempts {
            self.pending = None;
            self.state = Gp9State::Faulted(p.step);
        } else {
            self.send_step(p.step, p.attempts.saturating_add(1));
        }
    }

    fn advance(&mut self, now: Instant) {
        match (self.state, self.pending) {
            (Gp9State::Configuring(step), None) => self.send_step(step, 1),
            (Gp9State::Configuring(_), Some(p)) => {
                if let Some(at) = p.sent_at {
                    if now - at > self.config.ack_timeout {
                        bump(&mut self.faults.timeouts);
                        self.retry(p);
                    }
                }
            }
            (Gp9State::Faulted(_), _) => {
                let since = *self.faulted_at.get_or_insert(now);
                if now - since >= self.config.retry_after {
                    bump(&mut self.faults.restarts);
                    self.restart();
                }
            }
            _ => {}
        }
    }

    fn pump_tx<S: Write<u8>>(&mut self, now: Instant, port: &mut S) {
        while self.tx_pos < self.tx_len {
            match port.write(self.tx[self.tx_pos]) {
                Ok(()) => self.tx_pos += 1,
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(_)) => {
                    bump(&mut self.faults.port_errors);
                    break;
                }
            }
        }
        if self.tx_pos >= self.tx_len {
            if let Some(p) = self.pending.as_mut() {
                if p.sent_at.is_none() {
                    p.sent_at = Some(now);
                }
            }
        }
    }

    fn pump_rx<S: Read<u8>>(&mut self, now: Instant, port: &mut S) {
        let mut chunk = [0u8; 64];
        let mut total = 0;
        while total < MAX_READ_PER_POLL {
            let mut n = 0;
            while n < chunk.len() {
                match port.read() {
                    Ok(b) => {
                        chunk[n] = b;
                        n += 1;
                    }
                    Err(nb::Error::WouldBlock) => break,
                    Err(nb::Error::Other(_)) => {
                        bump(&mut self.faults.port_errors);
                        break;
                    }
                }
            }
            if n == 0 {
                break;
            }
            total += n;
            let mut framer = core::mem::take(&mut self.framer);
            framer.push(&chunk[..n], |ev| self.on_event(now, ev));
            self.framer = framer;
            if n < chunk.len() {
                break;
            }
        }
    }

    fn on_event(&mut self, now: Instant, ev: FramerEvent) {
        match ev {
            FramerEvent::Packet(frame) => {
                if let Ok(repr) = frame.repr() {
                    self.on_packet(now, &repr);
                }
            }
            FramerEvent::Junk { bytes } => {
                self.faults.junk_bytes = self
                    .faults
                    .junk_bytes
                    .saturating_add(u32::try_from(bytes).unwrap_or(u32::MAX));
            }
            FramerEvent::BadChecksum { .. } => bump(&mut self.faults.bad_checksums),
            FramerEvent::InvalidHeader { .. } => bump(&mut self.faults.invalid_headers),
        }
    }

    fn on_packet(&mut self, now: Instant, repr: &PacketRepr) {
        self.match_reply(repr);
        if repr.packet_type.has_data && !repr.packet_type.command_failed {
            self.store(now, repr);
        }
    }

    /// Checks `repr` against the outstanding request.
    fn match_reply(&mut self, repr: &PacketRepr) {
        let Some(p) = self.pending else { return };
        let sent = self.request(p.step);
        if repr.address != sent.address || repr.packet_type.hidden {
            return;
        }
        if repr.packet_type.command_failed {
            bump(&mut self.faults.nacks);
            self.retry(p);
            return;
        }
        let answered = if sent.packet_type.has_data {
            // A write: COMMAND_COMPLETE is PT 0x00 at the written address (DS p.21).
            repr.is_command_complete()
        } else {
            // A read: the data reply covers as many registers as asked.
            repr.packet_type.has_data
                && repr.packet_type.register_count() == sent.packet_type.register_count()
        };
        if answered {
            self.pending = None;
            self.state = match Self::next_step(p.step) {
                Some(next) => Gp9State::Configuring(next),
                None => Gp9State::Running,
            };
        }
    }

    /// Stores data registers by address (as GP9ROS does), whatever packet carried them.
    fn store(&mut self, now: Instant, repr: &PacketRepr) {
        let float = |w: u32, bad: &mut u32| {
            let v = registers::word_to_f32(w);
            if v.is_finite() {
                Some(v)
            } else {
                bump(bad);
                None
            }
        };
        let (mut north, mut east) = (None, None);
        for (addr, w) in repr.registers() {
            match addr {
                Address::Health => {
                    let h = Health::from_word(w);
                    if h.overflow {
                        bump(&mut self.faults.overflows);
                    }
                    self.health = Some((h, now));
                }
                Address::EulerPhiTheta => {
                    self.roll_rad = registers::euler_from_raw(registers::high_i16(w));
                    self.pitch_rad = registers::euler_from_raw(registers::low_i16(w));
                }
                Address::EulerPsi => {
                    self.yaw_rad = registers::euler_from_raw(registers::high_i16(w));
                    self.heading_at = Some(now);
                }
                Address::PositionN => north = float(w, &mut self.faults.invalid_values),
                Address::PositionE => east = float(w, &mut self.faults.invalid_values),
                Address::PositionUp => {
                    if let Some(v) = float(w, &mut self.faults.invalid_values) {
                        self.up_m = v;
                    }
                }
                Address::HomeNorth => {
                    if let Some(v) = float(w, &mut self.faults.invalid_values) {
                        self.home_lat = Some(v).filter(|v| v.abs() <= 90.0);
                    }
                }
                Address::HomeEast => {
                    if let Some(v) = float(w, &mut self.faults.invalid_values) {
                        self.home_lon = Some(v).filter(|v| v.abs() <= 180.0);
                    }
                }
                _ => {}
            }
        }
        // A position is only fresh when north and east came together.
        if let (Some(n), Some(e)) = (north, east) {
            self.north_m = n;
            self.east_m = e;
            self.position_at = Some(now);
        }
    }
}
