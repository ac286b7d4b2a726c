//! Per-wheel process data of a TMCM-1632 as youbot_driver lays it out (docs/youbot.md §1.2–§1.4).
//!
//! ```text
//! wheel command (RxPDO, master → wheel), 5 bytes, little-endian, packed
//!  0      4   5
//! +------+---+
//! | i32  |u8 |  setpoint (unit set by the mode: ticks, motor rpm, mA, PWM), controller mode
//! +------+---+
//!
//! wheel status (TxPDO, wheel → master), first 16 bytes certain
//!  0      4      8      12     16 ............................ 32
//! +------+------+------+------+--------------------------------+
//! | i32  | i32  | i32  | u32  | tail: length and layout unsure |
//! +------+------+------+------+--------------------------------+
//!  ticks   mA    motor  flags
//!                rpm
//! ```
//!
//! The tail is uncertain: youbot_driver casts SOEM's input pointer to a 32-byte struct (target
//! position, target current, target velocity, ramp-generator velocity at 16, 20, 24, 28), while
//! microblx's firmware-2 struct ends at 20 with a PWM word. Only bytes 0–15 are parsed as
//! fact; [`WheelStatus::youbot_driver_tail`] reads the youbot_driver interpretation when the
//! buffer is long enough, labelled as such.

use super::{check_len, read4, write4, Error};

/// Length of a wheel command, bytes.
pub const WHEEL_COMMAND_LEN: usize = 5;
/// Length of the part of a wheel status every source agrees on, bytes.
pub const WHEEL_STATUS_CERTAIN_LEN: usize = 16;
/// Length of the wheel status as youbot_driver's `SlaveMessageInput` casts it, bytes
/// (unverified against a real SII; see the module docs).
pub const WHEEL_STATUS_YOUBOT_DRIVER_LEN: usize = 32;

mod field {
    pub const SETPOINT: usize = 0;
    pub const MODE: usize = 4;

    pub const POSITION: usize = 0;
    pub const CURRENT: usize = 4;
    pub const VELOCITY: usize = 8;
    pub const FLAGS: usize = 12;
    pub const TARGET_POSITION: usize = 16;
    pub const TARGET_CURRENT: usize = 20;
    pub const TARGET_VELOCITY: usize = 24;
    pub const RAMP_VELOCITY: usize = 28;
}

enum_with_unknown! {
    /// Controller mode byte of the wheel command (docs/youbot.md §1.3).
    pub enum ControllerMode {
        /// 0: motor stop.
        MotorStop = 0,
        /// 1: position control, setpoint in encoder ticks.
        Position = 1,
        /// 2: velocity control, setpoint in motor rpm.
        Velocity = 2,
        /// 3: no more action (keep doing what it does).
        NoMoreAction = 3,
        /// 4: set the current position as reference (zero the encoder).
        SetPositionToReference = 4,
        /// 5: PWM (named only in microblx).
        Pwm = 5,
        /// 6: current control, setpoint in mA.
        Current = 6,
        /// 7: initialise (commutation, firmware 1.48).
        Initialize = 7,
    }
}

/// The u32 error/status flags of a wheel status, also TMCL parameter 156 (docs/youbot.md §1.4).
/// Unknown bits are kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct StatusFlags(pub u32);

impl StatusFlags {
    /// Bit 0: over-current.
    pub const OVER_CURRENT: Self = Self(1 << 0);
    /// Bit 1: under-voltage.
    pub const UNDER_VOLTAGE: Self = Self(1 << 1);
    /// Bit 2: over-voltage.
    pub const OVER_VOLTAGE: Self = Self(1 << 2);
    /// Bit 3: over-temperature.
    pub const OVER_TEMPERATURE: Self = Self(1 << 3);
    /// Bit 4: motor halted.
    pub const MOTOR_HALTED: Self = Self(1 << 4);
    /// Bit 5: Hall sensor error.
    pub const HALL_SENSOR_ERROR: Self = Self(1 << 5);
    /// Bit 6: encoder error.
    pub const ENCODER_ERROR: Self = Self(1 << 6);
    /// Bit 7: sine-commutation initialisation error.
    pub const INIT_ERROR: Self = Self(1 << 7);
    /// Bit 8: PWM mode active.
    pub const PWM_MODE: Self = Self(1 << 8);
    /// Bit 9: velocity mode active.
    pub const VELOCITY_MODE: Self = Self(1 << 9);
    /// Bit 10: position mode active.
    pub const POSITION_MODE: Self = Self(1 << 10);
    /// Bit 11: current (torque) mode active.
    pub const CURRENT_MODE: Self = Self(1 << 11);
    /// Bit 12: emergency stop.
    pub const EMERGENCY_STOP: Self = Self(1 << 12);
    /// Bit 13: freerunning.
    pub const FREERUNNING: Self = Self(1 << 13);
    /// Bit 14: position reached.
    pub const POSITION_REACHED: Self = Self(1 << 14);
    /// Bit 15: module initialised (commutated).
    pub const INITIALIZED: Self = Self(1 << 15);
    /// Bit 16: EtherCAT timeout, latched; cleared by SAP 158.
    pub const ETHERCAT_TIMEOUT: Self = Self(1 << 16);
    /// Bit 17: I²t exceeded, latched; cleared by SAP 29.
    pub const I2T_EXCEEDED: Self = Self(1 << 17);

    /// No bit set.
    pub const fn empty() -> Self {
        Self(0)
    }

    /// The raw u32.
    pub const fn bits(self) -> u32 {
        self.0
    }

    /// True when every bit of `other` is set in `self`.
    pub const fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }

    /// True when any bit of `other` is set in `self`.
    pub const fn intersects(self, other: Self) -> bool {
        self.0 & other.0 != 0
    }

    /// Bits set in either.
    pub const fn union(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }

    /// Bits set in both.
    pub const fn intersection(self, other: Self) -> Self {
        Self(self.0 & other.0)
    }

    /// Bits of `self` not in `other`.
    pub const fn difference(self, other: Self) -> Self {
        Self(self.0 & !other.0)
    }

    /// Sets or clears the bits of `other`.
    pub fn set(&mut self, other: Self, on: bool) {
        if on {
            self.0 |= other.0;
        } else {
            self.0 &= !other.0;
        }
    }
}

impl core::ops::BitOr for StatusFlags {
    type Output = Self;
    fn bitor(self, rhs: Self) -> Self {
        self.union(rhs)
    }
}

impl core::ops::BitAnd for StatusFlags {
    type Output = Self;
    fn bitand(self, rhs: Self) -> Self {
        self.intersection(rhs)
    }
}

/// A zero-copy view of a wheel command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WheelCommand<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> WheelCommand<T> {
    /// Wraps a buffer without checking its length (for emit targets the caller sized).
    pub const fn new_unchecked(buffer: T) -> Self {
        Self { buffer }
    }

    /// Wraps a buffer after checking it holds a whole command.
    pub fn new_checked(buffer: T) -> Result<Self, Error> {
        let p = Self::new_unchecked(buffer);
        p.check_len()?;
        Ok(p)
    }

    /// Checks the buffer holds [`WHEEL_COMMAND_LEN`] bytes.
    pub fn check_len(&self) -> Result<(), Error> {
        check_len(self.buffer.as_ref(), WHEEL_COMMAND_LEN)
    }

    /// The wrapped buffer.
    pub fn into_inner(self) -> T {
        self.buffer
    }

    /// Setpoint (ticks, motor rpm, mA or PWM, as the mode says).
    pub fn setpoint(&self) -> i32 {
        i32::from_le_bytes(read4(self.buffer.as_ref(), field::SETPOINT))
    }

    /// Controller mode.
    pub fn mode(&self) -> ControllerMode {
        ControllerMode::from(self.buffer.as_ref().get(field::MODE).copied().unwrap_or(0))
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> WheelCommand<T> {
    /// Sets the setpoint.
    pub fn set_setpoint(&mut self, value: i32) {
        write4(self.buffer.as_mut(), field::SETPOINT, value.to_le_bytes());
    }

    /// Sets the controller mode.
    pub fn set_mode(&mut self, mode: ControllerMode) {
        if let Some(b) = self.buffer.as_mut().get_mut(field::MODE) {
            *b = mode.into();
        }
    }
}

/// A wheel command, validated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WheelCommandRepr {
    /// Setpoint; motor rpm in velocity mode, encoder ticks in position mode, mA in current mode.
    pub setpoint: i32,
    /// Controller mode.
    pub mode: ControllerMode,
}

impl WheelCommandRepr {
    /// Reads a command from a checked view.
    pub fn parse<T: AsRef<[u8]>>(packet: &WheelCommand<T>) -> Result<Self, Error> {
        packet.check_len()?;
        Ok(Self {
            setpoint: packet.setpoint(),
            mode: packet.mode(),
        })
    }

    /// Bytes [`emit`](Self::emit) writes.
    pub const fn buffer_len(&self) -> usize {
        WHEEL_COMMAND_LEN
    }

    /// Writes the command into a view of at least [`WHEEL_COMMAND_LEN`] bytes.
    pub fn emit<T: AsRef<[u8]> + AsMut<[u8]>>(&self, packet: &mut WheelCommand<T>) {
        packet.set_setpoint(self.setpoint);
        packet.set_mode(self.mode);
    }

    /// The command as its 5 wire bytes.
    pub fn to_bytes(&self) -> [u8; WHEEL_COMMAND_LEN] {
        let mut out = [0u8; WHEEL_COMMAND_LEN];
        self.emit(&mut WheelCommand::new_unchecked(&mut out[..]));
        out
    }
}

/// The youbot_driver reading of the status tail (bytes 16–31); unverified (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct YoubotDriverTail {
    /// Target position, encoder ticks.
    pub target_position_ticks: i32,
    /// Target current, mA.
    pub target_current_ma: i32,
    /// Target velocity, motor rpm.
    pub target_velocity_rpm: i32,
    /// Ramp-generator velocity, motor rpm.
    pub ramp_velocity_rpm: i32,
}

/// A zero-copy view of a wheel status of any length ≥ [`WHEEL_STATUS_CERTAIN_LEN`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WheelStatus<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> WheelStatus<T> {
    /// Wraps a buffer without checking its length (for emit targets the caller sized).
    pub const fn new_unchecked(buffer: T) -> Self {
        Self { buffer }
    }

    /// Wraps a buffer after checking it holds the certain 16 bytes.
    pub fn new_checked(buffer: T) -> Result<Self, Error> {
        let p = Self::new_unchecked(buffer);
        p.check_len()?;
        Ok(p)
    }

    /// Checks the buffer holds [`WHEEL_STATUS_CERTAIN_LEN`] bytes.
    pub fn check_len(&self) -> Result<(), Error> {
        check_len(self.buffer.as_ref(), WHEEL_STATUS_CERTAIN_LEN)
    }

    /// The wrapped buffer.
    pub fn into_inner(self) -> T {
        self.buffer
    }

    /// Actual position, encoder ticks (4000 per motor revolution, wraps as i32).
    pub fn position_ticks(&self) -> i32 {
        i32::from_le_bytes(read4(self.buffer.as_ref(), field::POSITION))
    }

    /// Actual motor current, mA.
    pub fn current_ma(&self) -> i32 {
        i32::from_le_bytes(read4(self.buffer.as_ref(), field::CURRENT))
    }

    /// Actual velocity, motor rpm.
    pub fn velocity_rpm(&self) -> i32 {
        i32::from_le_bytes(read4(self.buffer.as_ref(), field::VELOCITY))
    }

    /// Error/status flags.
    pub fn flags(&self) -> StatusFlags {
        StatusFlags(u32::from_le_bytes(read4(
            self.buffer.as_ref(),
            field::FLAGS,
        )))
    }

    /// The bytes after the certain 16 (may be empty).
    pub fn tail(&self) -> &[u8] {
        self.buffer
            .as_ref()
            .get(WHEEL_STATUS_CERTAIN_LEN..)
            .unwrap_or(&[])
    }

    /// The tail as youbot_driver reads it, when the buffer holds its 32 bytes.
    pub fn youbot_driver_tail(&self) -> Option<YoubotDriverTail> {
        let b = self.buffer.as_ref();
        if b.len() < WHEEL_STATUS_YOUBOT_DRIVER_LEN {
            return None;
        }
        Some(YoubotDriverTail {
            target_position_ticks: i32::from_le_bytes(read4(b, field::TARGET_POSITION)),
            target_current_ma: i32::from_le_bytes(read4(b, field::TARGET_CURRENT)),
            target_velocity_rpm: i32::from_le_bytes(read4(b, field::TARGET_VELOCITY)),
            ramp_velocity_rpm: i32::from_le_bytes(read4(b, field::RAMP_VELOCITY)),
        })
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> WheelStatus<T> {
    /// Sets the position, encoder ticks.
    pub fn set_position_ticks(&mut self, v: i32) {
        write4(self.buffer.as_mut(), field::POSITION, v.to_le_bytes());
    }

    /// Sets the current, mA.
    pub fn set_current_ma(&mut self, v: i32) {
        write4(self.buffer.as_mut(), field::CURRENT, v.to_le_bytes());
    }

    /// Sets the velocity, motor rpm.
    pub fn set_velocity_rpm(&mut self, v: i32) {
        write4(self.buffer.as_mut(), field::VELOCITY, v.to_le_bytes());
    }

    /// Sets the flags.
    pub fn set_flags(&mut self, v: StatusFlags) {
        write4(self.buffer.as_mut(), field::FLAGS, v.0.to_le_bytes());
    }

    /// Writes the youbot_driver tail; does nothing if the buffer is shorter than 32 bytes.
    pub fn set_youbot_driver_tail(&mut self, t: &YoubotDriverTail) {
        let b = self.buffer.as_mut();
        if b.len() < WHEEL_STATUS_YOUBOT_DRIVER_LEN {
            return;
        }
        write4(
            b,
            field::TARGET_POSITION,
            t.target_position_ticks.to_le_bytes(),
        );
        write4(b, field::TARGET_CURRENT, t.target_current_ma.to_le_bytes());
        write4(
            b,
            field::TARGET_VELOCITY,
            t.target_velocity_rpm.to_le_bytes(),
        );
        write4(b, field::RAMP_VELOCITY, t.ramp_velocity_rpm.to_le_bytes());
    }
}

/// The certain part of a wheel status, validated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WheelStatusRepr {
    /// Actual position, encoder ticks (wrapping i32).
    pub position_ticks: i32,
    /// Actual motor current, mA.
    pub current_ma: i32,
    /// Actual velocity, motor rpm.
    pub velocity_rpm: i32,
    /// Error/status flags.
    pub flags: StatusFlags,
}

impl WheelStatusRepr {
    /// Reads the certain 16 bytes of a status; the tail is ignored.
    pub fn parse<T: AsRef<[u8]>>(packet: &WheelStatus<T>) -> Result<Self, Error> {
        packet.check_len()?;
        Ok(Self {
            position_ticks: packet.position_ticks(),
            current_ma: packet.current_ma(),
            velocity_rpm: packet.velocity_rpm(),
            flags: packet.flags(),
        })
    }

    /// Parses the first 16 bytes of `bytes`.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, Error> {
        Self::parse(&WheelStatus::new_checked(bytes)?)
    }

    /// Bytes [`emit`](Self::emit) writes (the tail is left untouched).
    pub const fn buffer_len(&self) -> usize {
        WHEEL_STATUS_CERTAIN_LEN
    }

    /// Writes the certain 16 bytes into a view; the tail is left as it is.
    pub fn emit<T: AsRef<[u8]> + AsMut<[u8]>>(&self, packet: &mut WheelStatus<T>) {
        packet.set_position_ticks(self.position_ticks);
        packet.set_current_ma(self.current_ma);
        packet.set_velocity_rpm(self.velocity_rpm);
        packet.set_flags(self.flags);
    }

    /// The status as `N` wire bytes: the certain 16, zeros after (`N` < 16 truncates).
    pub fn to_bytes<const N: usize>(&self) -> [u8; N] {
        let mut out = [0u8; N];
        self.emit(&mut WheelStatus::new_unchecked(&mut out[..]));
        out
    }
}
