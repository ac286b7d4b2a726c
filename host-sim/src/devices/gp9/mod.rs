//! An emulated CH Robotics GP9, bytes in and bytes out through `rota-protocol` (docs/gp9.md §1–§2).
//!
//! - Register reads, single and batch, answered with a data packet carrying the same batch
//!   bits; configuration registers 0x00..=0x4D are writable (COMMAND_COMPLETE ack), data
//!   registers 0x55..=0x9A are computed from the current [`Gp9Reading`] and read-only.
//! - Commands sent as PT 0x00 (ROS drivers) or as writes with data (rsl-comm-py, docs/gp9.md §1):
//!   GET_FW_REVISION answers a data packet with [`Gp9EmulatorConfig::firmware`]; FLASH_COMMIT,
//!   RESET_TO_FACTORY, ZERO_GYROS, SET_HOME_POSITION and RESET_EKF answer COMMAND_COMPLETE;
//!   any other command address, a write to a data register, a range past the register arrays,
//!   a hidden-space address or a host packet with CF set answers COMMAND_FAILED (the
//!   BAD_CHECKSUM/UNKNOWN_ADDRESS error packets are not emitted: their form is unconfirmed).
//! - Broadcasts per COM_RATES5/6 and the COM_SETTINGS GPS bit: quaternion 0x75/BL3, Euler
//!   0x78/BL3, position 0x7B/BL4, velocity 0x7F/BL4 (as DS p.33 words it, so without
//!   VELOCITY_TIME, inconsistency 3), pose 0x78/BL7 (replaces Euler and position), health 0x55
//!   per the RATES6 code table, variance 0x94/BL7, gyro bias 0x91/BL3, GPS 0x84/BL6 at the
//!   GPS's 25 Hz (inconsistency 1, read as 132/BL6). Raw/processed sensor rates (RATES1–4) and
//!   RATES7 ASCII sentences are stored but not emitted.
//! - From power-up it broadcasts Euler at 20 Hz, position at 10 Hz and health at 1 Hz, because
//!   rsl-comm-py only cuts a reply once the next `snp` arrives (docs/gp9.md §4).
//! - Position is the reading's north/east/up relative to the current home; latitude and
//!   longitude come from the configured home ([`Gp9EmulatorConfig::home`], the world origin).
//!   Until the home is changed POSITION_N/E equal the reading exactly (docs/interfaces.md).
//! - `*_TIME` registers: seconds since power-up, power-up being `now_us = 0`.
//! - Health sets OVF when the enabled broadcasts need more than the baud rate carries
//!   (10 bits per byte).
//!
//! Deterministic: the same calls give the same bytes.

#[cfg(test)]
mod tests;

use crate::truth::geodesy::{latlon_at, north_east_of};
pub use rota_firmware::drivers::gp9::GeoPoint;
use rota_protocol::gp9::registers::{
    self, ComRates5, ComRates6, ComSettings, Euler, Health, Ned3, Quaternion, FIRST_DATA_ADDRESS,
    LAST_CONFIG_ADDRESS, LAST_DATA_ADDRESS,
};
use rota_protocol::gp9::{Address, Framer, FramerEvent, PacketRepr, PacketType};

/// Emulator settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gp9EmulatorConfig {
    /// Latitude/longitude of the reading's origin (north = east = 0), also the power-up home.
    pub home: GeoPoint,
    /// Altitude of the home, metres.
    pub home_up_m: f64,
    /// GET_FW_REVISION answer, 4 ASCII bytes.
    pub firmware: [u8; 4],
    /// CREG_COM_SETTINGS at power-up.
    pub com_settings: u32,
    /// CREG_COM_RATES1..7 at power-up.
    pub com_rates: [u32; 7],
    /// CREG_FILTER_SETTINGS at power-up.
    pub filter_settings: u32,
}

impl Default for Gp9EmulatorConfig {
    /// ISEL, Lisbon; `OR1A`; 115200 baud; Euler 20 Hz, position 10 Hz, health 1 Hz; filter GPS
    /// and ACC on.
    fn default() -> Self {
        Self {
            home: GeoPoint {
                lat_deg: 38.7567,
                lon_deg: -9.1164,
            },
            home_up_m: 0.0,
            firmware: *b"OR1A",
            com_settings: ComSettings::default().to_word(),
            com_rates: [
                0,
                0,
                0,
                0,
                ComRates5 {
                    quat: 0,
                    euler: 20,
                    position: 10,
                    velocity: 0,
                }
                .to_word(),
                ComRates6 {
                    pose: 0,
                    health: registers::RateCode::ONE_HZ,
                    variance: 0,
                    gyro_bias: 0,
                }
                .to_word(),
                0,
            ],
            filter_settings: registers::FilterSettings::default().to_word(),
        }
    }
}

/// What the unit measures now (the simulator adds noise before handing it over).
#[derive(Clone, Copy, Debug, Default)]
pub struct Gp9Reading {
    /// Metres north of the configured home (world y).
    pub north_m: f64,
    /// Metres east of the configured home (world x).
    pub east_m: f64,
    /// Metres above the configured home.
    pub up_m: f64,
    /// Roll φ, radians.
    pub roll_rad: f64,
    /// Pitch θ, radians.
    pub pitch_rad: f64,
    /// Yaw ψ, radians from north, clockwise.
    pub yaw_ned_rad: f64,
    /// Velocity north, m/s.
    pub vel_north_m_s: f64,
    /// Velocity east, m/s.
    pub vel_east_m_s: f64,
    /// GPS_ST: 1 no lock, 2 low quality, 3 good (0: no GPS data, sets the GPS timeout bit).
    pub gps_status: u8,
    /// Satellites used.
    pub sats_used: u8,
    /// Horizontal dilution of precision.
    pub hdop: f32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Quat,
    Euler,
    Position,
    Velocity,
    Pose,
    Health,
    Variance,
    GyroBias,
    Gps,
}

const KINDS: [Kind; 9] = [
    Kind::Health,
    Kind::Pose,
    Kind::Euler,
    Kind::Position,
    Kind::Quat,
    Kind::Velocity,
    Kind::Gps,
    Kind::GyroBias,
    Kind::Variance,
];

/// The GPS feeds the GP9 at 25 Hz (DS p.14).
const GPS_PERIOD_US: u64 = 40_000;

impl Kind {
    /// First register and register count of the broadcast.
    fn block(self) -> (u8, u8) {
        match self {
            Kind::Quat => (0x75, 3),
            Kind::Euler => (0x78, 3),
            Kind::Position => (0x7B, 4),
            Kind::Velocity => (0x7F, 4),
            Kind::Pose => (0x78, 7),
            Kind::Health => (0x55, 1),
            Kind::Variance => (0x94, 7),
            Kind::GyroBias => (0x91, 3),
            Kind::Gps => (0x84, 6),
        }
    }
}

fn hz_period(hz: u8) -> Option<u64> {
    (hz > 0).then(|| 1_000_000 / u64::from(hz))
}

/// The emulated GP9.
pub struct Gp9Emulator {
    config: Gp9EmulatorConfig,
    creg: [u32; LAST_CONFIG_ADDRESS as usize + 1],
    home: GeoPoint,
    home_up_m: f64,
    /// Reading coordinates of the current home (zero until the home moves).
    home_offset: (f64, f64),
    framer: Framer,
    rx: Vec<u8>,
    out: Vec<u8>,
    reading: Gp9Reading,
    now_us: u64,
    /// Period and next due time per broadcast kind, in `KINDS` order.
    schedule: [(Option<u64>, u64); KINDS.len()],
}

impl Gp9Emulator {
    /// A unit at power-up.
    pub fn new(config: Gp9EmulatorConfig) -> Self {
        let mut e = Self {
            config,
            creg: [0; LAST_CONFIG_ADDRESS as usize + 1],
            home: config.home,
            home_up_m: config.home_up_m,
            home_offset: (0.0, 0.0),
            framer: Framer::new(),
            rx: Vec::new(),
            out: Vec::new(),
            reading: Gp9Reading::default(),
            now_us: 0,
            schedule: [(None, 0); KINDS.len()],
        };
        e.factory_reset();
        e
    }

    fn factory_reset(&mut self) {
        self.creg = [0; LAST_CONFIG_ADDRESS as usize + 1];
        self.creg[0] = self.config.com_settings;
        self.creg[1..=7].copy_from_slice(&self.config.com_rates);
        self.creg[8] = self.config.filter_settings;
        self.set_home(self.config.home, self.config.home_up_m);
        self.reschedule();
    }

    fn set_home(&mut self, home: GeoPoint, up_m: f64) {
        self.home = home;
        self.home_up_m = up_m;
        self.home_offset = north_east_of(self.config.home, home);
    }

    /// Bytes from the host; they are answered by the next [`Gp9Emulator::poll`].
    pub fn receive(&mut self, now_us: u64, bytes: &[u8]) {
        self.now_us = self.now_us.max(now_us);
        self.rx.extend_from_slice(bytes);
    }

    /// Answers what has been received, then queues every broadcast that is due at `now_us`.
    pub fn poll(&mut self, now_us: u64, reading: &Gp9Reading) {
        self.now_us = self.now_us.max(now_us);
        self.reading = *reading;
        let rx = std::mem::take(&mut self.rx);
        let mut requests = Vec::new();
        self.framer.push(&rx, |ev| {
            if let FramerEvent::Packet(frame) = ev {
                if let Ok(r) = frame.repr() {
                    requests.push(r);
                }
            }
        });
        for r in &requests {
            self.answer(r);
        }
        self.broadcast();
    }

    /// Moves every queued output byte to `out`.
    pub fn drain_output(&mut self, out: &mut Vec<u8>) {
        out.append(&mut self.out);
    }

    /// Current CREG register value, if `address` is a configuration register.
    pub fn config_register(&self, address: u8) -> Option<u32> {
        (address <= LAST_CONFIG_ADDRESS).then(|| self.read_word(address))
    }

    /// The current home (changed by SET_HOME_POSITION or writes to CREG_HOME_*).
    pub fn home(&self) -> GeoPoint {
        self.home
    }

    fn emit(&mut self, repr: &PacketRepr) {
        let mut buf = [0u8; rota_protocol::gp9::MAX_PACKET_LEN];
        if let Ok(n) = repr.emit_into(&mut buf) {
            self.out.extend_from_slice(&buf[..n]);
        }
    }

    fn fail(&mut self, address: Address) {
        self.emit(&PacketRepr::command_failed(address));
    }

    fn answer(&mut self, r: &PacketRepr) {
        let pt = r.packet_type;
        let start: u8 = r.address.into();
        if pt.hidden || pt.command_failed {
            return self.fail(r.address);
        }
        if r.address.is_command() {
            return self.command(r.address);
        }
        let count = pt.register_count();
        let Some(last) = start.checked_add(count.saturating_sub(1)) else {
            return self.fail(r.address);
        };
        let config = last <= LAST_CONFIG_ADDRESS;
        let data = start >= FIRST_DATA_ADDRESS && last <= LAST_DATA_ADDRESS;
        if pt.has_data {
            if !config {
                return self.fail(r.address);
            }
            for (addr, w) in r.registers() {
                self.write_word(addr.into(), w);
            }
            self.emit(&PacketRepr::command_complete(r.address));
        } else {
            if !(config || data) {
                return self.fail(r.address);
            }
            let words: Vec<u32> = (start..=last).map(|a| self.read_word(a)).collect();
            let mut reply = match PacketRepr::with_data(r.address, &words) {
                Some(reply) => reply,
                None => return self.fail(r.address),
            };
            // Same batch bits as the request (DS p.21), even for a batch of one.
            reply.packet_type = PacketType {
                has_data: true,
                ..pt
            };
            self.emit(&reply);
        }
    }

    fn command(&mut self, address: Address) {
        match address {
            Address::GetFwRevision => {
                let fw = u32::from_be_bytes(self.config.firmware);
                self.emit(&PacketRepr::write(Address::GetFwRevision, fw));
                return;
            }
            Address::ResetToFactory => self.factory_reset(),
            Address::SetHomePosition => {
                let here = latlon_at(self.config.home, self.reading.north_m, self.reading.east_m);
                // The reading is relative to the configured home; keep its offset exact.
                self.home = here;
                self.home_offset = (self.reading.north_m, self.reading.east_m);
                self.home_up_m = self.config.home_up_m + self.reading.up_m;
            }
            Address::FlashCommit | Address::ZeroGyros | Address::ResetEkf => {}
            _ => return self.fail(address),
        }
        self.emit(&PacketRepr::command_complete(address));
    }

    fn write_word(&mut self, address: u8, w: u32) {
        let f = f64::from(registers::word_to_f32(w));
        match Address::from(address) {
            Address::HomeNorth if f.is_finite() => self.set_home(
                GeoPoint {
                    lat_deg: f,
                    ..self.home
                },
                self.home_up_m,
            ),
            Address::HomeEast if f.is_finite() => self.set_home(
                GeoPoint {
                    lon_deg: f,
                    ..self.home
                },
                self.home_up_m,
            ),
            Address::HomeUp if f.is_finite() => self.home_up_m = f,
            _ => {}
        }
        if let Some(slot) = self.creg.get_mut(usize::from(address)) {
            *slot = w;
        }
        if address <= 0x07 {
            self.reschedule();
        }
    }

    fn time_s(&self) -> f32 {
        (self.now_us as f64 * 1e-6) as f32
    }

    fn gps_point(&self) -> GeoPoint {
        latlon_at(self.config.home, self.reading.north_m, self.reading.east_m)
    }

    fn position(&self) -> (f64, f64, f64) {
        let r = &self.reading;
        (
            r.north_m - self.home_offset.0,
            r.east_m - self.home_offset.1,
            self.config.home_up_m + r.up_m - self.home_up_m,
        )
    }

    fn euler(&self) -> Euler {
        let r = &self.reading;
        let wrap = |a: f64| {
            let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU);
            (w - std::f64::consts::PI) as f32
        };
        Euler {
            roll_rad: wrap(r.roll_rad),
            pitch_rad: wrap(r.pitch_rad),
            yaw_rad: wrap(r.yaw_ned_rad),
            time_s: self.time_s(),
        }
    }

    fn quaternion(&self) -> Quaternion {
        // Yaw → pitch → roll (DS p.13), inertial to body.
        let r = &self.reading;
        let (sr, cr) = (r.roll_rad / 2.0).sin_cos();
        let (sp, cp) = (r.pitch_rad / 2.0).sin_cos();
        let (sy, cy) = (r.yaw_ned_rad / 2.0).sin_cos();
        Quaternion {
            a: (cr * cp * cy + sr * sp * sy) as f32,
            b: (sr * cp * cy - cr * sp * sy) as f32,
            c: (cr * sp * cy + sr * cp * sy) as f32,
            d: (cr * cp * sy - sr * sp * cy) as f32,
            time_s: self.time_s(),
        }
    }

    fn overflowing(&self) -> bool {
        let bps = ComSettings::from_word(self.creg[0])
            .baud
            .bits_per_second()
            .unwrap_or(115_200);
        let needed: u64 = KINDS
            .iter()
            .zip(self.schedule.iter())
            .filter_map(|(k, (p, _))| {
                let len = 7 + 4 * u64::from(k.block().1);
                p.map(|p| len * 1_000_000 / p.max(1))
            })
            .sum();
        needed * 10 > u64::from(bps)
    }

    fn health(&self) -> Health {
        let r = &self.reading;
        Health {
            sats_used: r.sats_used.min(63),
            hdop_x10: (r.hdop * 10.0).round().clamp(0.0, 1023.0) as u16,
            sats_in_view: r.sats_used.saturating_add(2).min(63),
            overflow: self.overflowing(),
            gps_status: registers::GpsStatus::from(r.gps_status & 0x3),
            pressure_failed: false,
            accel_failed: false,
            gyro_failed: false,
            mag_failed: false,
            gps_timeout: r.gps_status == 0,
        }
    }

    fn read_word(&self, address: u8) -> u32 {
        let f = |v: f64| registers::f32_to_word(v as f32);
        let r = &self.reading;
        let (n, e, u) = self.position();
        match address {
            0x09 => f(self.home.lat_deg),
            0x0A => f(self.home.lon_deg),
            0x0B => f(self.home_up_m),
            a if a <= LAST_CONFIG_ADDRESS => self.creg[usize::from(a)],
            0x55 => self.health().to_word(),
            0x75..=0x77 => self.quaternion().to_words()[usize::from(address - 0x75)],
            0x78..=0x7A => self.euler().to_words()[usize::from(address - 0x78)],
            0x7B..=0x7E => Ned3 {
                north: n as f32,
                east: e as f32,
                up: u as f32,
                time_s: self.time_s(),
            }
            .to_words()[usize::from(address - 0x7B)],
            0x7F => f(r.vel_north_m_s),
            0x80 => f(r.vel_east_m_s),
            0x81 => f(0.0),
            0x83 => registers::f32_to_word(self.time_s()),
            0x84 => f(self.gps_point().lat_deg),
            0x85 => f(self.gps_point().lon_deg),
            0x86 => f(self.config.home_up_m + r.up_m),
            0x87 => {
                let course = r.vel_east_m_s.atan2(r.vel_north_m_s).to_degrees();
                f(course.rem_euclid(360.0))
            }
            0x88 => f(r.vel_north_m_s.hypot(r.vel_east_m_s)),
            0x89 => registers::f32_to_word(self.time_s()),
            _ => 0,
        }
    }

    fn period(&self, kind: Kind) -> Option<u64> {
        let r5 = ComRates5::from_word(self.creg[5]);
        let r6 = ComRates6::from_word(self.creg[6]);
        match kind {
            Kind::Quat => hz_period(r5.quat),
            // POSE replaces the Euler and position broadcasts (DS, RATES6).
            Kind::Euler if r6.pose == 0 => hz_period(r5.euler),
            Kind::Position if r6.pose == 0 => hz_period(r5.position),
            Kind::Euler | Kind::Position => None,
            Kind::Velocity => hz_period(r5.velocity),
            Kind::Pose => hz_period(r6.pose),
            Kind::Health => r6.health.health_period_us(),
            Kind::Variance => hz_period(r6.variance),
            Kind::GyroBias => hz_period(r6.gyro_bias),
            Kind::Gps => ComSettings::from_word(self.creg[0])
                .gps
                .then_some(GPS_PERIOD_US),
        }
    }

    /// Recomputes broadcast periods; a changed rate starts a fresh period now.
    fn reschedule(&mut self) {
        for (i, kind) in KINDS.iter().enumerate() {
            let p = self.period(*kind);
            if p != self.schedule[i].0 {
                self.schedule[i] = (p, self.now_us);
            }
        }
    }

    fn broadcast(&mut self) {
        for (i, kind) in KINDS.iter().enumerate() {
            let (Some(period), due) = self.schedule[i] else {
                continue;
            };
            if self.now_us < due {
                continue;
            }
            let (start, count) = kind.block();
            let words: Vec<u32> = (start..start + count).map(|a| self.read_word(a)).collect();
            if let Some(repr) = PacketRepr::with_data(Address::from(start), &words) {
                self.emit(&repr);
            }
            let next = due + period;
            // After a long gap, skip the missed broadcasts instead of bursting them.
            self.schedule[i].1 = if next <= self.now_us {
                self.now_us + period
            } else {
                next
            };
        }
    }
}
