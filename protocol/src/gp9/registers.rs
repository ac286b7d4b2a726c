//! The GP9 register map Rota uses, and typed register values (docs/gp9.md §2, DS pp. 22–61).
//!
//! Config registers start at 0x00, data registers at 0x55, commands at 0xAA. Every register is a
//! 32-bit word; a field in bits 31:16 is sent first.

enum_with_unknown! {
    /// A register or command address. Unknown addresses are kept as [`Address::Unknown`].
    #[derive(PartialOrd, Ord)]
    pub enum Address {
        /// CREG_COM_SETTINGS: baud code and GPS/SAT relay bits ([`ComSettings`]).
        ComSettings = 0x00,
        /// CREG_COM_RATES1: raw accel/gyro/mag/pressure rates, Hz.
        ComRates1 = 0x01,
        /// CREG_COM_RATES2: raw temperature and all-raw rates, Hz.
        ComRates2 = 0x02,
        /// CREG_COM_RATES3: processed accel/gyro/mag/pressure rates, Hz.
        ComRates3 = 0x03,
        /// CREG_COM_RATES4: processed temperature and all-processed rates, Hz.
        ComRates4 = 0x04,
        /// CREG_COM_RATES5: quaternion, Euler, position, velocity rates, Hz ([`ComRates5`]).
        ComRates5 = 0x05,
        /// CREG_COM_RATES6: pose rate (Hz), health rate code, variance and gyro-bias rates (Hz).
        ComRates6 = 0x06,
        /// CREG_COM_RATES7: NMEA-style ASCII sentence rate codes.
        ComRates7 = 0x07,
        /// CREG_FILTER_SETTINGS: GPS/MAG/ACC filter bits ([`FilterSettings`]).
        FilterSettings = 0x08,
        /// CREG_HOME_NORTH: home latitude, degrees, float.
        HomeNorth = 0x09,
        /// CREG_HOME_EAST: home longitude, degrees, float.
        HomeEast = 0x0A,
        /// CREG_HOME_UP: home altitude, metres, float.
        HomeUp = 0x0B,
        /// DREG_HEALTH: GPS and sensor health bitfield ([`Health`]).
        Health = 0x55,
        /// DREG_QUAT_AB: quaternion a (scalar) and b, int16 ÷ 29789.09091.
        QuatAb = 0x75,
        /// DREG_QUAT_CD: quaternion c and d, int16 ÷ 29789.09091.
        QuatCd = 0x76,
        /// DREG_QUAT_TIME: seconds, float.
        QuatTime = 0x77,
        /// DREG_EULER_PHI_THETA: roll (31:16) and pitch (15:0), int16 ÷ 5215.18917 = radians.
        EulerPhiTheta = 0x78,
        /// DREG_EULER_PSI: yaw (31:16), int16 ÷ 5215.18917 = radians from north, clockwise.
        EulerPsi = 0x79,
        /// DREG_EULER_TIME: seconds, float.
        EulerTime = 0x7A,
        /// DREG_POSITION_N: metres north of home, float.
        PositionN = 0x7B,
        /// DREG_POSITION_E: metres east of home, float.
        PositionE = 0x7C,
        /// DREG_POSITION_UP: altitude, metres, float.
        PositionUp = 0x7D,
        /// DREG_POSITION_TIME: seconds, float.
        PositionTime = 0x7E,
        /// DREG_VELOCITY_N: m/s north, float.
        VelocityN = 0x7F,
        /// DREG_VELOCITY_E: m/s east, float.
        VelocityE = 0x80,
        /// DREG_VELOCITY_UP: m/s up, float.
        VelocityUp = 0x81,
        /// DREG_VELOCITY_TIME: seconds, float (0x82 is reserved).
        VelocityTime = 0x83,
        /// DREG_GPS_LATITUDE: degrees, float.
        GpsLatitude = 0x84,
        /// DREG_GPS_LONGITUDE: degrees, float.
        GpsLongitude = 0x85,
        /// DREG_GPS_ALTITUDE: metres, float.
        GpsAltitude = 0x86,
        /// DREG_GPS_COURSE: degrees, float.
        GpsCourse = 0x87,
        /// DREG_GPS_SPEED: m/s, float.
        GpsSpeed = 0x88,
        /// DREG_GPS_TIME: seconds from the last epoch, float.
        GpsTime = 0x89,
        /// DREG_GYRO_BIAS_X: bias estimate, float (X; Y and Z follow).
        GyroBiasX = 0x91,
        /// DREG_BIAS_X_VARIANCE: first of seven variance registers, float.
        BiasXVariance = 0x94,
        /// Command: answer with the 4-byte ASCII firmware revision (e.g. `OR1A`).
        GetFwRevision = 0xAA,
        /// Command: store the configuration registers in flash.
        FlashCommit = 0xAB,
        /// Command: restore factory configuration.
        ResetToFactory = 0xAC,
        /// Command: measure and remove gyro biases (keep the unit still).
        ZeroGyros = 0xAD,
        /// Command: make the current GPS position the home.
        SetHomePosition = 0xAE,
        /// Command: restart the Kalman filter.
        ResetEkf = 0xB3,
        /// Error reply (firmware header, form unconfirmed): bad checksum.
        BadChecksum = 0xFD,
        /// Error reply (firmware header, form unconfirmed): unknown address.
        UnknownAddress = 0xFE,
        /// Error reply (firmware header, form unconfirmed): batch runs past the register array.
        InvalidBatchSize = 0xFF,
    }
}

/// First data register (docs/gp9.md §2).
pub const FIRST_DATA_ADDRESS: u8 = 0x55;
/// Last data register (DS: data registers run 85–154).
pub const LAST_DATA_ADDRESS: u8 = 0x9A;
/// Last configuration register (CREG_MAG_BIAS_Z).
pub const LAST_CONFIG_ADDRESS: u8 = 0x4D;
/// First command address.
pub const FIRST_COMMAND_ADDRESS: u8 = 0xAA;

/// Euler angle scale: raw int16 ÷ this = radians (32768 / 2π; docs/gp9.md §2 "Euler scaling").
pub const EULER_SCALE: f32 = 5_215.189;
/// Quaternion scale: raw int16 ÷ this = component (32768 / 1.1).
pub const QUAT_SCALE: f32 = 29_789.09;

impl Address {
    /// True for command addresses (0xAA and above, docs/gp9.md §2 Commands), known or not.
    pub fn is_command(self) -> bool {
        let b: u8 = self.into();
        // 0xFD..=0xFF are the error replies, not commands.
        (FIRST_COMMAND_ADDRESS..0xFD).contains(&b)
    }

    /// The address `offset` registers after this one, if it exists.
    pub fn offset(self, offset: u8) -> Option<Address> {
        let b: u8 = self.into();
        b.checked_add(offset).map(Address::from)
    }
}

/// The upper half (bits 31:16) of a register as int16.
pub const fn high_i16(word: u32) -> i16 {
    (word >> 16) as u16 as i16
}

/// The lower half (bits 15:0) of a register as int16.
pub const fn low_i16(word: u32) -> i16 {
    word as u16 as i16
}

/// A register holding two int16 fields, `high` in bits 31:16.
pub const fn i16_pair(high: i16, low: i16) -> u32 {
    ((high as u16 as u32) << 16) | low as u16 as u32
}

/// A float register's value.
pub fn word_to_f32(word: u32) -> f32 {
    f32::from_bits(word)
}

/// A float's register word.
pub fn f32_to_word(value: f32) -> u32 {
    value.to_bits()
}

/// Scales and rounds `value` into int16, saturating at the ends (NaN → 0).
fn scaled_i16(value: f32, scale: f32) -> i16 {
    let v = value * scale;
    // Round half away from zero; `as` saturates and maps NaN to 0.
    let r = if v >= 0.0 { v + 0.5 } else { v - 0.5 };
    r as i16
}

/// Radians → raw Euler int16.
pub fn euler_to_raw(rad: f32) -> i16 {
    scaled_i16(rad, EULER_SCALE)
}

/// Raw Euler int16 → radians.
pub fn euler_from_raw(raw: i16) -> f32 {
    f32::from(raw) / EULER_SCALE
}

/// Quaternion component → raw int16.
pub fn quat_to_raw(q: f32) -> i16 {
    scaled_i16(q, QUAT_SCALE)
}

/// Raw quaternion int16 → component.
pub fn quat_from_raw(raw: i16) -> f32 {
    f32::from(raw) / QUAT_SCALE
}

/// CREG_COM_SETTINGS baud-rate code, bits 31:28 (DS pp. 27–28).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BaudRate {
    /// Code 0.
    B9600,
    /// Code 1.
    B14400,
    /// Code 2.
    B19200,
    /// Code 3.
    B38400,
    /// Code 4.
    B57600,
    /// Code 5, the default.
    B115200,
    /// Code 6.
    B128000,
    /// Code 7.
    B153600,
    /// Code 8.
    B230400,
    /// Code 9.
    B256000,
    /// Code 10.
    B460800,
    /// Code 11.
    B921600,
    /// Codes 12–15, reserved.
    Unknown(u8),
}

const BAUDS: [(u8, BaudRate, u32); 12] = [
    (0, BaudRate::B9600, 9600),
    (1, BaudRate::B14400, 14400),
    (2, BaudRate::B19200, 19200),
    (3, BaudRate::B38400, 38400),
    (4, BaudRate::B57600, 57600),
    (5, BaudRate::B115200, 115_200),
    (6, BaudRate::B128000, 128_000),
    (7, BaudRate::B153600, 153_600),
    (8, BaudRate::B230400, 230_400),
    (9, BaudRate::B256000, 256_000),
    (10, BaudRate::B460800, 460_800),
    (11, BaudRate::B921600, 921_600),
];

impl BaudRate {
    /// Decodes a 4-bit code.
    pub fn from_code(code: u8) -> Self {
        BAUDS
            .iter()
            .find(|(c, _, _)| *c == code & 0x0F)
            .map(|(_, b, _)| *b)
            .unwrap_or(BaudRate::Unknown(code & 0x0F))
    }

    /// The 4-bit code.
    pub fn code(self) -> u8 {
        match self {
            BaudRate::Unknown(c) => c & 0x0F,
            known => BAUDS
                .iter()
                .find(|(_, b, _)| *b == known)
                .map(|(c, _, _)| *c)
                .unwrap_or(0),
        }
    }

    /// Bits per second, or `None` for a reserved code.
    pub fn bits_per_second(self) -> Option<u32> {
        BAUDS
            .iter()
            .find(|(_, b, _)| *b == self)
            .map(|(_, _, bps)| *bps)
    }
}

/// CREG_COM_SETTINGS (0x00).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ComSettings {
    /// Bits 31:28.
    pub baud: BaudRate,
    /// Bit 8: relay GPS data whenever new GPS data arrives.
    pub gps: bool,
    /// Bit 4: relay satellite details.
    pub sat: bool,
}

impl ComSettings {
    /// Decodes the register.
    pub fn from_word(w: u32) -> Self {
        Self {
            baud: BaudRate::from_code((w >> 28) as u8),
            gps: w & (1 << 8) != 0,
            sat: w & (1 << 4) != 0,
        }
    }

    /// Encodes the register.
    pub fn to_word(self) -> u32 {
        (u32::from(self.baud.code()) << 28)
            | if self.gps { 1 << 8 } else { 0 }
            | if self.sat { 1 << 4 } else { 0 }
    }
}

impl Default for ComSettings {
    /// 115200 baud, no GPS or satellite relay.
    fn default() -> Self {
        Self {
            baud: BaudRate::B115200,
            gps: false,
            sat: false,
        }
    }
}

fn bytes4(w: u32) -> [u8; 4] {
    w.to_be_bytes()
}

macro_rules! four_byte_register {
    ($(#[$doc:meta])* $name:ident { $( $(#[$fdoc:meta])* $f:ident ),+ }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
        pub struct $name {
            $( $(#[$fdoc])* pub $f: u8, )+
        }

        impl $name {
            /// Decodes the register (first field in bits 31:24).
            pub fn from_word(w: u32) -> Self {
                let [$($f),+] = bytes4(w);
                Self { $($f),+ }
            }

            /// Encodes the register.
            pub fn to_word(self) -> u32 {
                u32::from_be_bytes([$(self.$f),+])
            }
        }
    };
}

four_byte_register!(
    /// CREG_COM_RATES1 (0x01), each rate in Hz (0 = off).
    ComRates1 {
        /// Bits 31:24, Hz.
        raw_accel,
        /// Bits 23:16, Hz.
        raw_gyro,
        /// Bits 15:8, Hz.
        raw_mag,
        /// Bits 7:0, Hz.
        raw_pressure
    }
);

four_byte_register!(
    /// CREG_COM_RATES2 (0x02), Hz; bits 23:8 unused.
    ComRates2 {
        /// Bits 31:24, Hz.
        raw_temp,
        /// Bits 23:16, unused.
        reserved1,
        /// Bits 15:8, unused.
        reserved2,
        /// Bits 7:0, Hz (overrides RATES1).
        all_raw
    }
);

four_byte_register!(
    /// CREG_COM_RATES3 (0x03), Hz.
    ComRates3 {
        /// Bits 31:24, Hz.
        proc_accel,
        /// Bits 23:16, Hz.
        proc_gyro,
        /// Bits 15:8, Hz.
        proc_mag,
        /// Bits 7:0, Hz.
        proc_pressure
    }
);

four_byte_register!(
    /// CREG_COM_RATES4 (0x04), Hz; bits 23:8 unused.
    ComRates4 {
        /// Bits 31:24, Hz.
        proc_temp,
        /// Bits 23:16, unused.
        reserved1,
        /// Bits 15:8, unused.
        reserved2,
        /// Bits 7:0, Hz.
        all_proc
    }
);

four_byte_register!(
    /// CREG_COM_RATES5 (0x05), Hz: the broadcasts Rota navigates with.
    ComRates5 {
        /// Bits 31:24: quaternion (0x75, batch of 3), Hz.
        quat,
        /// Bits 23:16: Euler (0x78, batch of 3), Hz.
        euler,
        /// Bits 15:8: position (0x7B, batch of 4), Hz.
        position,
        /// Bits 7:0: velocity (0x7F, batch of 4), Hz.
        velocity
    }
);

/// A health-broadcast rate code (CREG_COM_RATES6 bits 19:16, RATES7 nibbles).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct RateCode(pub u8);

impl RateCode {
    /// Code 4: 1 Hz.
    pub const ONE_HZ: RateCode = RateCode(4);

    /// Broadcast period for the RATES6 health table, microseconds; `None` when off.
    /// Codes 0 off, 1 0.125 Hz, 2 0.25, 3 0.5, 4 1, 5 2, 6 4 Hz, 7–15 → 1 Hz (docs/gp9.md §2).
    pub fn health_period_us(self) -> Option<u64> {
        match self.0 & 0x0F {
            0 => None,
            1 => Some(8_000_000),
            2 => Some(4_000_000),
            3 => Some(2_000_000),
            5 => Some(500_000),
            6 => Some(250_000),
            _ => Some(1_000_000),
        }
    }

    /// Broadcast period for the RATES7 (NMEA-style) table, microseconds: as the health table
    /// but code 7 = 8 Hz.
    pub fn nmea_period_us(self) -> Option<u64> {
        if self.0 & 0x0F == 7 {
            Some(125_000)
        } else {
            self.health_period_us()
        }
    }
}

/// CREG_COM_RATES6 (0x06).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ComRates6 {
    /// Bits 31:24: pose (0x78, batch of 7; overrides Euler and position), Hz.
    pub pose: u8,
    /// Bits 19:16: health rate code.
    pub health: RateCode,
    /// Bits 15:8: variance (0x94, batch of 7), Hz.
    pub variance: u8,
    /// Bits 7:0: gyro bias (0x91, batch of 3), Hz.
    pub gyro_bias: u8,
}

impl ComRates6 {
    /// Decodes the register (bits 23:20 ignored).
    pub fn from_word(w: u32) -> Self {
        Self {
            pose: (w >> 24) as u8,
            health: RateCode(((w >> 16) & 0x0F) as u8),
            variance: (w >> 8) as u8,
            gyro_bias: w as u8,
        }
    }

    /// Encodes the register.
    pub fn to_word(self) -> u32 {
        (u32::from(self.pose) << 24)
            | (u32::from(self.health.0 & 0x0F) << 16)
            | (u32::from(self.variance) << 8)
            | u32::from(self.gyro_bias)
    }
}

/// CREG_COM_RATES7 (0x07): NMEA-style ASCII sentence rate codes (bits 15:0 unused).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ComRates7 {
    /// Bits 31:28.
    pub health: RateCode,
    /// Bits 27:24.
    pub pose: RateCode,
    /// Bits 23:20.
    pub attitude: RateCode,
    /// Bits 19:16.
    pub sensor: RateCode,
}

impl ComRates7 {
    /// Decodes the register.
    pub fn from_word(w: u32) -> Self {
        let n = |s: u32| RateCode(((w >> s) & 0x0F) as u8);
        Self {
            health: n(28),
            pose: n(24),
            attitude: n(20),
            sensor: n(16),
        }
    }

    /// Encodes the register.
    pub fn to_word(self) -> u32 {
        let n = |c: RateCode, s: u32| u32::from(c.0 & 0x0F) << s;
        n(self.health, 28) | n(self.pose, 24) | n(self.attitude, 20) | n(self.sensor, 16)
    }
}

/// CREG_FILTER_SETTINGS (0x08, GP9 only; UM7 has MISC_SETTINGS here).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FilterSettings {
    /// Bit 30: use GPS (default on).
    pub gps: bool,
    /// Bit 29: use the magnetometer (default off).
    pub mag: bool,
    /// Bit 28: use the accelerometer when there is no GPS lock (default on).
    pub acc: bool,
}

impl FilterSettings {
    /// Decodes the register.
    pub fn from_word(w: u32) -> Self {
        Self {
            gps: w & (1 << 30) != 0,
            mag: w & (1 << 29) != 0,
            acc: w & (1 << 28) != 0,
        }
    }

    /// Encodes the register.
    pub fn to_word(self) -> u32 {
        (u32::from(self.gps) << 30) | (u32::from(self.mag) << 29) | (u32::from(self.acc) << 28)
    }
}

impl Default for FilterSettings {
    /// The datasheet defaults: GPS and ACC on, MAG off.
    fn default() -> Self {
        Self {
            gps: true,
            mag: false,
            acc: true,
        }
    }
}

/// DREG_HEALTH GPS_ST field, bits 6:5.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GpsStatus {
    /// 1: no lock.
    NoLock,
    /// 2: low-quality lock; the filter does not use the GPS.
    LowQuality,
    /// 3: good lock.
    Good,
    /// Any other value (0).
    Unknown(u8),
}

impl From<u8> for GpsStatus {
    fn from(v: u8) -> Self {
        match v {
            1 => GpsStatus::NoLock,
            2 => GpsStatus::LowQuality,
            3 => GpsStatus::Good,
            other => GpsStatus::Unknown(other),
        }
    }
}

impl From<GpsStatus> for u8 {
    fn from(s: GpsStatus) -> u8 {
        match s {
            GpsStatus::NoLock => 1,
            GpsStatus::LowQuality => 2,
            GpsStatus::Good => 3,
            GpsStatus::Unknown(v) => v,
        }
    }
}

/// DREG_HEALTH (0x55), DS p.41.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Health {
    /// Bits 31:26: satellites used in the fix.
    pub sats_used: u8,
    /// Bits 25:16: horizontal dilution of precision × 10.
    pub hdop_x10: u16,
    /// Bits 15:10: satellites in view.
    pub sats_in_view: u8,
    /// Bit 9: transmit overflow (broadcast rates too high for the baud rate).
    pub overflow: bool,
    /// Bits 6:5.
    pub gps_status: GpsStatus,
    /// Bit 4: pressure sensor init failure.
    pub pressure_failed: bool,
    /// Bit 3: accelerometer init failure.
    pub accel_failed: bool,
    /// Bit 2: gyro init failure.
    pub gyro_failed: bool,
    /// Bit 1: magnetometer init failure.
    pub mag_failed: bool,
    /// Bit 0: no GPS packet for more than 2 s.
    pub gps_timeout: bool,
}

impl Health {
    /// Decodes the register.
    pub fn from_word(w: u32) -> Self {
        let bit = |n: u32| w & (1 << n) != 0;
        Self {
            sats_used: (w >> 26) as u8 & 0x3F,
            hdop_x10: ((w >> 16) & 0x3FF) as u16,
            sats_in_view: ((w >> 10) & 0x3F) as u8,
            overflow: bit(9),
            gps_status: GpsStatus::from(((w >> 5) & 0x3) as u8),
            pressure_failed: bit(4),
            accel_failed: bit(3),
            gyro_failed: bit(2),
            mag_failed: bit(1),
            gps_timeout: bit(0),
        }
    }

    /// Encodes the register; fields wider than their bits are truncated.
    pub fn to_word(self) -> u32 {
        let b = |v: bool, n: u32| u32::from(v) << n;
        (u32::from(self.sats_used & 0x3F) << 26)
            | (u32::from(self.hdop_x10 & 0x3FF) << 16)
            | (u32::from(self.sats_in_view & 0x3F) << 10)
            | b(self.overflow, 9)
            | (u32::from(u8::from(self.gps_status) & 0x3) << 5)
            | b(self.pressure_failed, 4)
            | b(self.accel_failed, 3)
            | b(self.gyro_failed, 2)
            | b(self.mag_failed, 1)
            | b(self.gps_timeout, 0)
    }

    /// HDOP as a number.
    pub fn hdop(self) -> f32 {
        f32::from(self.hdop_x10) / 10.0
    }
}

/// Euler angles from DREG_EULER_PHI_THETA / PSI / TIME (0x78–0x7A); radians, NED frame
/// (yaw from north, clockwise; DS p.13).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Euler {
    /// Roll φ, radians.
    pub roll_rad: f32,
    /// Pitch θ, radians.
    pub pitch_rad: f32,
    /// Yaw ψ, radians from north, clockwise.
    pub yaw_rad: f32,
    /// DREG_EULER_TIME, seconds.
    pub time_s: f32,
}

impl Euler {
    /// Decodes the three registers starting at 0x78.
    pub fn from_words(w: [u32; 3]) -> Self {
        Self {
            roll_rad: euler_from_raw(high_i16(w[0])),
            pitch_rad: euler_from_raw(low_i16(w[0])),
            yaw_rad: euler_from_raw(high_i16(w[1])),
            time_s: word_to_f32(w[2]),
        }
    }

    /// Encodes the three registers starting at 0x78 (angles rounded to the LSB, saturating).
    pub fn to_words(self) -> [u32; 3] {
        [
            i16_pair(euler_to_raw(self.roll_rad), euler_to_raw(self.pitch_rad)),
            i16_pair(euler_to_raw(self.yaw_rad), 0),
            f32_to_word(self.time_s),
        ]
    }
}

/// Quaternion from DREG_QUAT_AB / CD / TIME (0x75–0x77), rotating inertial (NED) to body.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Quaternion {
    /// Scalar part.
    pub a: f32,
    /// x part.
    pub b: f32,
    /// y part.
    pub c: f32,
    /// z part.
    pub d: f32,
    /// DREG_QUAT_TIME, seconds.
    pub time_s: f32,
}

impl Quaternion {
    /// Decodes the three registers starting at 0x75.
    pub fn from_words(w: [u32; 3]) -> Self {
        Self {
            a: quat_from_raw(high_i16(w[0])),
            b: quat_from_raw(low_i16(w[0])),
            c: quat_from_raw(high_i16(w[1])),
            d: quat_from_raw(low_i16(w[1])),
            time_s: word_to_f32(w[2]),
        }
    }

    /// Encodes the three registers starting at 0x75.
    pub fn to_words(self) -> [u32; 3] {
        [
            i16_pair(quat_to_raw(self.a), quat_to_raw(self.b)),
            i16_pair(quat_to_raw(self.c), quat_to_raw(self.d)),
            f32_to_word(self.time_s),
        ]
    }
}

/// Three floats and a timestamp: POSITION_N/E/UP/TIME (0x7B–0x7E, metres) or
/// VELOCITY_N/E/UP (0x7F–0x81, m/s) with VELOCITY_TIME (0x83).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ned3 {
    /// North component (metres from home, or m/s).
    pub north: f32,
    /// East component (metres from home, or m/s).
    pub east: f32,
    /// Up component (altitude in metres, or m/s).
    pub up: f32,
    /// Timestamp, seconds.
    pub time_s: f32,
}

impl Ned3 {
    /// Decodes position registers 0x7B..=0x7E.
    pub fn from_words(w: [u32; 4]) -> Self {
        Self {
            north: word_to_f32(w[0]),
            east: word_to_f32(w[1]),
            up: word_to_f32(w[2]),
            time_s: word_to_f32(w[3]),
        }
    }

    /// Encodes position registers 0x7B..=0x7E.
    pub fn to_words(self) -> [u32; 4] {
        [
            f32_to_word(self.north),
            f32_to_word(self.east),
            f32_to_word(self.up),
            f32_to_word(self.time_s),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_keep_unknown_values() {
        for b in 0..=255u8 {
            assert_eq!(u8::from(Address::from(b)), b);
        }
        assert_eq!(Address::from(0x79), Address::EulerPsi);
        assert_eq!(Address::from(0x4E), Address::Unknown(0x4E));
        assert!(Address::from(0xAF).is_command());
        assert!(!Address::Health.is_command());
    }

    #[test]
    fn health_example_decodes() {
        let h = Health::from_word(0x200C_2C60);
        assert_eq!((h.sats_used, h.hdop_x10, h.sats_in_view), (8, 12, 11));
        assert_eq!(h.gps_status, GpsStatus::Good);
        assert!(!h.overflow && !h.gps_timeout);
        assert_eq!(h.to_word(), 0x200C_2C60);
    }

    #[test]
    fn rates_and_settings_round_trip() {
        let r5 = ComRates5::from_word(0x0032_0A0A);
        assert_eq!(
            (r5.quat, r5.euler, r5.position, r5.velocity),
            (0, 50, 10, 10)
        );
        assert_eq!(r5.to_word(), 0x0032_0A0A);
        let cs = ComSettings::from_word(0x5000_0100);
        assert_eq!(cs.baud, BaudRate::B115200);
        assert!(cs.gps && !cs.sat);
        assert_eq!(cs.to_word(), 0x5000_0100);
        assert_eq!(BaudRate::from_code(13), BaudRate::Unknown(13));
        let r6 = ComRates6::from_word(0x0004_0000);
        assert_eq!(r6.health.health_period_us(), Some(1_000_000));
        assert_eq!(RateCode(7).nmea_period_us(), Some(125_000));
        assert_eq!(RateCode(7).health_period_us(), Some(1_000_000));
    }

    #[test]
    fn ninety_degrees_is_0x2000() {
        assert_eq!(euler_to_raw(core::f32::consts::FRAC_PI_2), 0x2000);
        assert_eq!(euler_to_raw(1e9), i16::MAX);
        assert_eq!(euler_to_raw(f32::NAN), 0);
    }
}
