//! The youBot base: four TMCM-1632 wheel controllers on EtherCAT, seen at the process-data level
//! through [`BaseLink`] (docs/youbot.md §1, §6).
//!
//! - [`kinematics`]: mecanum inverse/forward kinematics and motor-rpm conversions.
//! - [`odometry`]: dead reckoning from wrapping encoder ticks.
//! - [`Wheel`]: the four wheels by name, in the wire order FL, FR, BL, BR.
//! - [`YoubotBase`]: the sans-IO driver, one [`YoubotBase::poll`] per cycle: start-up sequence,
//!   velocity setpoints, odometry, fault flags and the command watchdog.
//!
//! Start-up (docs/youbot.md §1.1, §1.8, `YouBotBase.cpp`): TMCL 136 on every wheel must answer
//! `<type>V<version>` with type 1632 or 174 and version 148 or 200, the same on all four; then
//! SAP 158 clears the EtherCAT-timeout flag on every wheel; then, if any wheel lacks status bit 15,
//! **the wheels turn**: 100 motor rpm on all four (firmware 2.00; mode 7 on 1.48) until all report
//! bit 15, at most 5 s; then velocity mode with the caller's setpoints. All four wheels at the same
//! +100 rpm spin the base in place, slowly (≈ 0.05 rad/s).
//!
//! Faults (docs/youbot.md §1.4, §1.8, §5 issue #10): an EtherCAT-timeout flag (bit 16) is cleared with
//! SAP 158 whenever it is seen; I²t (bit 17) stops the base, waits
//! [`YoubotBaseConfig::i2t_cooldown`] and then clears it with SAP 29; over-current, voltage,
//! temperature and sensor flags stop the base for as long as any wheel reports them. Those are
//! transient faults: the base returns to [`BaseState::Ready`] by itself. So does a lost link
//! ([`BaseFault::LinkLost`], zero setpoints while it lasts) once exchanges succeed again. A
//! firmware mismatch, a commutation timeout or a failed start-up mailbox are permanent: the base
//! sends motor-stop commands from then on.

pub mod kinematics;
pub mod odometry;
mod wheel;

#[cfg(test)]
mod tests;

pub use kinematics::{
    forward_kinematics, inverse_kinematics, motor_rpm_to_wheel_rad_s, wheel_rad_s_to_motor_rpm,
};
pub use odometry::{Odometry, OdometryTracker};
pub use wheel::Wheel;

use crate::geometry::BodyVelocity;
use crate::time::{Duration, Instant};
use rota_protocol::youbot::tmcl::param;
use rota_protocol::youbot::{
    ControllerMode, FirmwareVersion, Opcode, StatusFlags, TmclReplyRepr, TmclRequestRepr,
    TmclStatus, WheelCommandRepr, WheelStatusRepr, WHEEL_COMMAND_LEN,
};

/// Bytes of wheel status [`BaseLink::exchange`] delivers per wheel: the 16 every source agrees on
/// (ticks, mA, rpm, flags; docs/youbot.md §1.2). The real TxPDO is probably longer (youbot_driver
/// casts 32 bytes, microblx 20); a backend copies the first 16 bytes of each wheel's inputs.
pub const STATUS_LEN: usize = 16;

/// Number of wheels: the length of every per-wheel array, indexed by [`Wheel::index`] (FL, FR,
/// BL, BR).
pub const WHEELS: usize = Wheel::ALL.len();

/// A failure of one [`BaseLink`] call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkError<E> {
    /// The transport (socket, NIC, bus master) failed.
    Transport(E),
    /// The process-data frame came back with the wrong working counter.
    WorkingCounter {
        /// Working counter the frame should have had.
        expected: u16,
        /// Working counter it had.
        received: u16,
    },
    /// The slaves are not in OP.
    NotOperational,
    /// No mailbox reply in time.
    MailboxTimeout,
}

/// The base at the process-data level. Per-wheel arrays are in [`Wheel::ALL`]'s order (FL, FR,
/// BL, BR).
pub trait BaseLink {
    /// The transport's own error.
    type Error: core::fmt::Debug;

    /// One cycle: sends four wheel commands (5 bytes each, docs/youbot.md §1.2) and receives four
    /// wheel statuses.
    fn exchange(
        &mut self,
        commands: &[[u8; WHEEL_COMMAND_LEN]; WHEELS],
        statuses: &mut [[u8; STATUS_LEN]; WHEELS],
    ) -> Result<(), LinkError<Self::Error>>;

    /// One TMCL mailbox transaction with `wheel`: 8 request bytes out, 8 reply bytes back
    /// (docs/youbot.md §1.7).
    fn mailbox(
        &mut self,
        wheel: Wheel,
        request: &[u8; 8],
    ) -> Result<[u8; 8], LinkError<Self::Error>>;
}

/// A [`LinkError`] without the transport's payload, for [`BaseError`] and records of what a link
/// did (captures).
pub type LinkErrorKind = LinkError<()>;

impl<E> LinkError<E> {
    /// The same error with the transport's payload turned by `f`.
    pub fn map_transport<F>(self, f: impl FnOnce(E) -> F) -> LinkError<F> {
        match self {
            LinkError::Transport(e) => LinkError::Transport(f(e)),
            LinkError::WorkingCounter { expected, received } => {
                LinkError::WorkingCounter { expected, received }
            }
            LinkError::NotOperational => LinkError::NotOperational,
            LinkError::MailboxTimeout => LinkError::MailboxTimeout,
        }
    }

    /// The error without the transport's payload.
    pub fn kind(&self) -> LinkErrorKind {
        match *self {
            LinkError::Transport(_) => LinkError::Transport(()),
            LinkError::WorkingCounter { expected, received } => {
                LinkError::WorkingCounter { expected, received }
            }
            LinkError::NotOperational => LinkError::NotOperational,
            LinkError::MailboxTimeout => LinkError::MailboxTimeout,
        }
    }
}

impl<E: core::fmt::Debug> core::fmt::Display for LinkError<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LinkError::Transport(e) => write!(f, "base transport failed: {e:?}"),
            LinkError::WorkingCounter { expected, received } => write!(
                f,
                "process data came back with working counter {received}, {expected} expected"
            ),
            LinkError::NotOperational => f.write_str("the wheel controllers are not in OP"),
            LinkError::MailboxTimeout => f.write_str("no mailbox reply in time"),
        }
    }
}

impl<E: core::fmt::Debug> core::error::Error for LinkError<E> {}

/// What went wrong in one [`YoubotBase::poll`]; the base's lasting condition is
/// [`YoubotBase::state`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaseError {
    /// A link call failed.
    Link(LinkErrorKind),
    /// A mailbox reply carried a status other than 100.
    MailboxStatus {
        /// The wheel.
        wheel: Wheel,
        /// Opcode of the request.
        opcode: u8,
        /// Status byte received.
        status: u8,
    },
    /// A mailbox reply answered another opcode than the request's.
    MailboxMismatch {
        /// The wheel.
        wheel: Wheel,
        /// Opcode sent.
        sent: u8,
        /// Opcode in the reply.
        received: u8,
    },
    /// A firmware-version reply was not `<type>V<version>`.
    BadFirmwareReply {
        /// The wheel.
        wheel: Wheel,
    },
}

impl core::fmt::Display for BaseError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            BaseError::Link(e) => write!(f, "{e}"),
            BaseError::MailboxStatus {
                wheel,
                opcode,
                status,
            } => write!(
                f,
                "{wheel} wheel: TMCL opcode {opcode} answered with status {status}"
            ),
            BaseError::MailboxMismatch {
                wheel,
                sent,
                received,
            } => write!(
                f,
                "{wheel} wheel: TMCL reply to opcode {received}, {sent} was sent"
            ),
            BaseError::BadFirmwareReply { wheel } => {
                write!(
                    f,
                    "{wheel} wheel: firmware-version reply is not <type>V<version>"
                )
            }
        }
    }
}

impl core::error::Error for BaseError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            BaseError::Link(e) => Some(e),
            _ => None,
        }
    }
}

/// Why the base is not driving.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaseFault {
    /// A wheel's firmware is not an accepted type/version, or differs from the front-left
    /// wheel's.
    FirmwareMismatch {
        /// The wheel.
        wheel: Wheel,
        /// Controller type reported (0 if unreadable).
        controller_type: u16,
        /// Firmware version reported (0 if unreadable).
        version: u16,
    },
    /// Start-up mailbox transactions kept failing.
    StartupMailbox {
        /// The wheel.
        wheel: Wheel,
        /// Opcode that failed.
        opcode: u8,
    },
    /// Not all wheels reported "initialised" (bit 15) within the commutation timeout.
    CommutationTimeout {
        /// Bit [`Wheel::bit`] set: that wheel not initialised.
        uninitialised: u8,
    },
    /// Too many consecutive failed exchanges: transient, the next good exchange ends it
    /// (latched EtherCAT-timeout flags are then cleared as usual).
    LinkLost {
        /// Consecutive failures counted.
        consecutive_errors: u16,
    },
    /// Over-current flag (bit 0): transient.
    OverCurrent {
        /// The wheel.
        wheel: Wheel,
    },
    /// I²t exceeded (bit 17): transient, cleared with SAP 29 after a cool-down.
    I2tExceeded {
        /// The wheel.
        wheel: Wheel,
    },
    /// Under-/over-voltage or over-temperature (bits 1–3): transient.
    Power {
        /// The wheel.
        wheel: Wheel,
        /// The wheel's raw flags.
        flags: u32,
    },
    /// Hall, encoder or commutation-init error (bits 5–7): transient as long as it clears.
    Sensor {
        /// The wheel.
        wheel: Wheel,
        /// The wheel's raw flags.
        flags: u32,
    },
    /// The bus said the segment is not whole on the last exchange: a frame came back with the
    /// wrong working counter (a wheel missing or not exchanging), or a SubDevice is not in OP
    /// (a drop to SAFE-OP). Unlike a lost frame this is no reason to wait: the base stops at
    /// once. Transient: the next good exchange ends it.
    Segment {
        /// True for "not in OP", false for a working-counter mismatch.
        not_operational: bool,
    },
}

impl core::fmt::Display for BaseFault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            BaseFault::FirmwareMismatch {
                wheel,
                controller_type,
                version,
            } => write!(
                f,
                "{wheel} wheel: firmware {controller_type}V{version} is not accepted"
            ),
            BaseFault::StartupMailbox { wheel, opcode } => write!(
                f,
                "{wheel} wheel: start-up TMCL opcode {opcode} kept failing"
            ),
            BaseFault::CommutationTimeout { uninitialised } => write!(
                f,
                "wheels {uninitialised:#06b} (bit per wheel, front-left lowest) never finished commutation"
            ),
            BaseFault::LinkLost { consecutive_errors } => {
                write!(
                    f,
                    "base link lost: {consecutive_errors} exchanges in a row failed"
                )
            }
            BaseFault::OverCurrent { wheel } => write!(f, "{wheel} wheel: over-current"),
            BaseFault::I2tExceeded { wheel } => write!(f, "{wheel} wheel: I2t limit exceeded"),
            BaseFault::Power { wheel, flags } => write!(
                f,
                "{wheel} wheel: supply voltage or temperature out of range (flags {flags:#010x})"
            ),
            BaseFault::Sensor { wheel, flags } => write!(
                f,
                "{wheel} wheel: hall, encoder or commutation error (flags {flags:#010x})"
            ),
            BaseFault::Segment {
                not_operational: true,
            } => f.write_str("a wheel controller dropped out of OP"),
            BaseFault::Segment {
                not_operational: false,
            } => f.write_str("the EtherCAT segment is not whole (working counter)"),
        }
    }
}

impl core::error::Error for BaseFault {}

impl BaseFault {
    /// True for faults the base recovers from by itself when the flags clear.
    pub fn is_transient(&self) -> bool {
        matches!(
            self,
            BaseFault::OverCurrent { .. }
                | BaseFault::I2tExceeded { .. }
                | BaseFault::Power { .. }
                | BaseFault::Sensor { .. }
                | BaseFault::LinkLost { .. }
                | BaseFault::Segment { .. }
        )
    }
}

/// The base's condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaseState {
    /// Running the start-up sequence (see [`YoubotBase::init_step`]).
    Initialising,
    /// Driving: velocity mode, setpoints applied.
    Ready,
    /// Not driving; transient faults clear by themselves (see [`BaseFault::is_transient`]).
    Fault(BaseFault),
}

/// Where the start-up sequence is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitStep {
    /// Asking each wheel for its firmware (TMCL 136).
    CheckFirmware,
    /// Clearing the EtherCAT-timeout flag (SAP 158) on each wheel.
    ClearTimeout,
    /// Turning the wheels until every one reports bit 15.
    Commutation,
    /// Start-up is over.
    Done,
}

/// Event counters, for diagnostics. All counts since [`YoubotBase::new`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BaseFaults {
    /// Failed exchanges.
    pub link_errors: u32,
    /// Failed exchanges in a row, now.
    pub consecutive_link_errors: u16,
    /// Failed mailbox transactions (link error, bad status or mismatched reply).
    pub mailbox_errors: u32,
    /// EtherCAT-timeout flags seen and cleared (SAP 158 sent), all wheels.
    pub ethercat_timeouts: u32,
    /// I²t-exceeded events (rising edges), all wheels.
    pub i2t_events: u32,
    /// I²t clears sent (SAP 29).
    pub i2t_clears: u32,
    /// Over-current events (rising edges), all wheels.
    pub over_current_events: u32,
    /// Power (voltage/temperature) flag events (rising edges), all wheels.
    pub power_events: u32,
    /// Sensor (Hall/encoder/init) flag events (rising edges), all wheels.
    pub sensor_events: u32,
    /// Times the command watchdog zeroed the wheels.
    pub watchdog_stops: u32,
}

/// Settings of [`YoubotBase`].
#[derive(Debug, Clone, PartialEq)]
pub struct YoubotBaseConfig {
    /// Limit on the linear speed √(vx² + vy²), m/s (thesis: 0.8).
    pub max_linear_m_s: f32,
    /// Limit on |ω|, rad/s.
    pub max_angular_rad_s: f32,
    /// Limit on any wheel's speed, rad/s; commands are scaled down uniformly to respect it.
    pub max_wheel_rad_s: f32,
    /// No fresh [`YoubotBase::command`] for this long → wheels to 0 (ISSE driver: 200 ms).
    pub watchdog: Duration,
    /// Commutation speed, motor rpm (youbot_driver: 100).
    pub commutation_rpm: i32,
    /// Longest commutation before a fault (youbot_driver: 5 s).
    pub commutation_timeout: Duration,
    /// Consecutive failed exchanges before [`BaseFault::LinkLost`] (youbot_driver: 100 at 1 ms).
    pub max_consecutive_link_errors: u16,
    /// Start-up mailbox attempts per step before [`BaseFault::StartupMailbox`].
    pub startup_mailbox_attempts: u8,
    /// Wait after an I²t event before clearing it with SAP 29, to let the motor cool.
    pub i2t_cooldown: Duration,
    /// Accepted controller types (youbot_driver: 174, 1632).
    pub accepted_types: [u16; 2],
    /// Accepted firmware versions (youbot_driver: 148, 200).
    pub accepted_versions: [u16; 2],
}

impl Default for YoubotBaseConfig {
    fn default() -> Self {
        Self {
            max_linear_m_s: 0.8,
            max_angular_rad_s: 2.0,
            max_wheel_rad_s: kinematics::MOTOR_NOMINAL_RPM
                * kinematics::GEAR_RATIO
                * 2.0
                * core::f32::consts::PI
                / 60.0,
            watchdog: Duration::from_millis(200),
            commutation_rpm: 100,
            commutation_timeout: Duration::from_millis(5000),
            max_consecutive_link_errors: 20,
            startup_mailbox_attempts: 5,
            i2t_cooldown: Duration::from_millis(1000),
            accepted_types: [1632, 174],
            accepted_versions: [200, 148],
        }
    }
}

/// The youBot base driver. See the module docs for the sequence and the fault policy.
#[derive(Debug, Clone)]
pub struct YoubotBase {
    config: YoubotBaseConfig,
    step: InitStep,
    state: BaseState,
    firmware: Option<FirmwareVersion>,
    startup_attempts: u8,
    commutation_since: Option<Instant>,
    flags: [StatusFlags; WHEELS],
    have_status: bool,
    i2t_since: [Option<Instant>; WHEELS],
    setpoint: BodyVelocity,
    last_command: Option<Instant>,
    watchdog_tripped: bool,
    odometry: OdometryTracker,
    faults: BaseFaults,
}

const HOLD_POWER: StatusFlags = StatusFlags(
    StatusFlags::UNDER_VOLTAGE.0 | StatusFlags::OVER_VOLTAGE.0 | StatusFlags::OVER_TEMPERATURE.0,
);
const HOLD_SENSOR: StatusFlags = StatusFlags(
    StatusFlags::HALL_SENSOR_ERROR.0 | StatusFlags::ENCODER_ERROR.0 | StatusFlags::INIT_ERROR.0,
);

fn command_bytes(setpoint: i32, mode: ControllerMode) -> [u8; WHEEL_COMMAND_LEN] {
    WheelCommandRepr { setpoint, mode }.to_bytes()
}

impl YoubotBase {
    /// A driver at the start of its start-up sequence.
    pub fn new(config: YoubotBaseConfig) -> Self {
        Self {
            config,
            step: InitStep::CheckFirmware,
            state: BaseState::Initialising,
            firmware: None,
            startup_attempts: 0,
            commutation_since: None,
            flags: [StatusFlags::empty(); WHEELS],
            have_status: false,
            i2t_since: [None; WHEELS],
            setpoint: BodyVelocity::default(),
            last_command: None,
            watchdog_tripped: false,
            odometry: OdometryTracker::new(),
            faults: BaseFaults::default(),
        }
    }

    /// The settings.
    pub fn config(&self) -> &YoubotBaseConfig {
        &self.config
    }

    /// The firmware the wheels reported, once checked.
    pub fn firmware(&self) -> Option<FirmwareVersion> {
        self.firmware
    }

    /// Where the start-up sequence is.
    pub fn init_step(&self) -> InitStep {
        self.step
    }

    /// The base's condition.
    pub fn state(&self) -> BaseState {
        self.state
    }

    /// Event counters.
    pub fn faults(&self) -> &BaseFaults {
        &self.faults
    }

    /// Dead-reckoned pose and sensed velocity.
    pub fn odometry(&self) -> &Odometry {
        self.odometry.odometry()
    }

    /// The last flags each wheel reported, FL, FR, BL, BR.
    pub fn wheel_flags(&self) -> [StatusFlags; WHEELS] {
        self.flags
    }

    /// The setpoint after clamping (what the wheels get while the command is fresh).
    pub fn setpoint(&self) -> BodyVelocity {
        self.setpoint
    }

    /// Sets the robot-frame velocity (x forward, y left, CCW), clamped to the configured limits;
    /// a non-finite component stops the base. Refreshes the watchdog.
    pub fn command(&mut self, now: Instant, v: BodyVelocity) {
        self.setpoint = self.clamp(v);
        self.last_command = Some(now);
    }

    /// Wheels to zero until the next [`command`](Self::command).
    pub fn stop(&mut self) {
        self.setpoint = BodyVelocity::default();
        self.last_command = None;
    }

    fn clamp(&self, v: BodyVelocity) -> BodyVelocity {
        if !v.is_finite() {
            return BodyVelocity::default();
        }
        let c = &self.config;
        let mut out = v;
        let lin = libm::sqrtf(v.vx_m_s * v.vx_m_s + v.vy_m_s * v.vy_m_s);
        if lin > c.max_linear_m_s && lin > 0.0 {
            let k = c.max_linear_m_s / lin;
            out.vx_m_s *= k;
            out.vy_m_s *= k;
        }
        out.omega_rad_s = out
            .omega_rad_s
            .clamp(-c.max_angular_rad_s, c.max_angular_rad_s);
        let fastest = inverse_kinematics(out)
            .iter()
            .fold(0.0f32, |m, w| m.max(libm::fabsf(*w)));
        if fastest > c.max_wheel_rad_s && fastest > 0.0 {
            out = out.scaled(c.max_wheel_rad_s / fastest);
        }
        out
    }

    /// One cycle: start-up mailbox work, then one exchange of setpoints for statuses, odometry,
    /// fault flags (possibly a SAP 158/29 per wheel) and the watchdog. An `Err` reports this
    /// cycle's link or mailbox failure; the lasting condition is [`state`](Self::state).
    pub fn poll<L: BaseLink>(&mut self, now: Instant, link: &mut L) -> Result<(), BaseError> {
        let mut result = Ok(());
        match self.step {
            InitStep::CheckFirmware if !self.is_permanently_faulted() => {
                if let Err(e) = self.check_firmware(link) {
                    result = Err(e);
                }
            }
            InitStep::ClearTimeout if !self.is_permanently_faulted() => {
                if let Err(e) = self.clear_all_timeouts(link) {
                    result = Err(e);
                }
            }
            _ => {}
        }

        let commands = self.build_commands(now);
        let mut raw = [[0u8; STATUS_LEN]; WHEELS];
        match link.exchange(&commands, &mut raw) {
            Ok(()) => {
                self.faults.consecutive_link_errors = 0;
                if let BaseState::Fault(BaseFault::LinkLost { .. } | BaseFault::Segment { .. }) =
                    self.state
                {
                    self.state = if self.step == InitStep::Done {
                        BaseState::Ready
                    } else {
                        BaseState::Initialising
                    };
                }
                let r = self.take_statuses(now, &raw, link);
                result = result.and(r);
            }
            Err(e) => {
                self.faults.link_errors = self.faults.link_errors.saturating_add(1);
                self.faults.consecutive_link_errors =
                    self.faults.consecutive_link_errors.saturating_add(1);
                let segment = match e {
                    LinkError::WorkingCounter { .. } => Some(false),
                    LinkError::NotOperational => Some(true),
                    _ => None,
                };
                if let (Some(not_operational), false) = (segment, self.is_permanently_faulted()) {
                    self.state = BaseState::Fault(BaseFault::Segment { not_operational });
                } else if self.faults.consecutive_link_errors
                    >= self.config.max_consecutive_link_errors
                    && !self.is_permanently_faulted()
                {
                    self.state = BaseState::Fault(BaseFault::LinkLost {
                        consecutive_errors: self.faults.consecutive_link_errors,
                    });
                }
                return Err(BaseError::Link(e.kind()));
            }
        }
        result
    }

    fn is_permanently_faulted(&self) -> bool {
        matches!(self.state, BaseState::Fault(f) if !f.is_transient())
    }

    /// One mailbox transaction with reply checks.
    fn transact<L: BaseLink>(
        &mut self,
        link: &mut L,
        wheel: Wheel,
        req: TmclRequestRepr,
    ) -> Result<[u8; 8], BaseError> {
        let sent: u8 = req.opcode.into();
        let reply = link.mailbox(wheel, &req.to_bytes()).map_err(|e| {
            self.faults.mailbox_errors = self.faults.mailbox_errors.saturating_add(1);
            BaseError::Link(e.kind())
        })?;
        if req.opcode == Opcode::FirmwareVersion {
            return Ok(reply);
        }
        // 8-byte arrays always parse.
        let r =
            TmclReplyRepr::from_bytes(&reply).map_err(|_| BaseError::BadFirmwareReply { wheel })?;
        let err = if r.status != TmclStatus::Ok {
            Some(BaseError::MailboxStatus {
                wheel,
                opcode: sent,
                status: r.status.into(),
            })
        } else if r.opcode != req.opcode {
            Some(BaseError::MailboxMismatch {
                wheel,
                sent,
                received: r.opcode.into(),
            })
        } else {
            None
        };
        match err {
            Some(e) => {
                self.faults.mailbox_errors = self.faults.mailbox_errors.saturating_add(1);
                Err(e)
            }
            None => Ok(reply),
        }
    }

    /// Counts a failed start-up attempt; faults after the configured number.
    fn startup_failure(&mut self, wheel: Wheel, opcode: Opcode, e: BaseError) -> BaseError {
        self.startup_attempts = self.startup_attempts.saturating_add(1);
        if self.startup_attempts >= self.config.startup_mailbox_attempts {
            self.state = BaseState::Fault(BaseFault::StartupMailbox {
                wheel,
                opcode: opcode.into(),
            });
        }
        e
    }

    fn check_firmware<L: BaseLink>(&mut self, link: &mut L) -> Result<(), BaseError> {
        let req = TmclRequestRepr::drive(Opcode::FirmwareVersion, 0, 0);
        let mut first: Option<FirmwareVersion> = None;
        for wheel in Wheel::ALL {
            let reply = match self.transact(link, wheel, req) {
                Ok(r) => r,
                Err(e) => return Err(self.startup_failure(wheel, Opcode::FirmwareVersion, e)),
            };
            let Ok(fw) = FirmwareVersion::parse(&reply) else {
                self.state = BaseState::Fault(BaseFault::FirmwareMismatch {
                    wheel,
                    controller_type: 0,
                    version: 0,
                });
                return Err(BaseError::BadFirmwareReply { wheel });
            };
            let accepted = self.config.accepted_types.contains(&fw.controller_type)
                && self.config.accepted_versions.contains(&fw.version)
                && first.is_none_or(|f| f == fw);
            if !accepted {
                self.state = BaseState::Fault(BaseFault::FirmwareMismatch {
                    wheel,
                    controller_type: fw.controller_type,
                    version: fw.version,
                });
                return Ok(());
            }
            first = Some(fw);
        }
        self.firmware = first;
        self.startup_attempts = 0;
        self.step = InitStep::ClearTimeout;
        Ok(())
    }

    fn clear_all_timeouts<L: BaseLink>(&mut self, link: &mut L) -> Result<(), BaseError> {
        let req = TmclRequestRepr::drive(Opcode::Sap, param::CLEAR_ETHERCAT_TIMEOUT, 1);
        for wheel in Wheel::ALL {
            if let Err(e) = self.transact(link, wheel, req) {
                return Err(self.startup_failure(wheel, Opcode::Sap, e));
            }
        }
        self.startup_attempts = 0;
        self.step = InitStep::Commutation;
        Ok(())
    }

    fn uninitialised_mask(&self) -> u8 {
        let mut mask = 0u8;
        for w in Wheel::ALL {
            // Before the first status every wheel counts as not initialised.
            if !self.have_status || !self.flags[w.index()].contains(StatusFlags::INITIALIZED) {
                mask |= w.bit();
            }
        }
        mask
    }

    fn build_commands(&mut self, now: Instant) -> [[u8; WHEEL_COMMAND_LEN]; WHEELS] {
        let stop = [command_bytes(0, ControllerMode::MotorStop); WHEELS];
        let zero = [command_bytes(0, ControllerMode::Velocity); WHEELS];
        if self.is_permanently_faulted() {
            return stop;
        }
        match self.step {
            InitStep::CheckFirmware | InitStep::ClearTimeout => stop,
            InitStep::Commutation => {
                if self.uninitialised_mask() == 0 {
                    zero
                } else if self.firmware.is_some_and(|f| f.version == 148) {
                    [command_bytes(0, ControllerMode::Initialize); WHEELS]
                } else {
                    [command_bytes(self.config.commutation_rpm, ControllerMode::Velocity); WHEELS]
                }
            }
            InitStep::Done => {
                let fresh = self
                    .last_command
                    .is_some_and(|t| now.saturating_since(t) <= self.config.watchdog);
                if !fresh && self.last_command.is_some() && !self.watchdog_tripped {
                    self.watchdog_tripped = true;
                    self.faults.watchdog_stops = self.faults.watchdog_stops.saturating_add(1);
                }
                if fresh {
                    self.watchdog_tripped = false;
                }
                if !fresh || self.state != BaseState::Ready {
                    return zero;
                }
                let w = inverse_kinematics(self.setpoint);
                w.map(|w| command_bytes(wheel_rad_s_to_motor_rpm(w), ControllerMode::Velocity))
            }
        }
    }

    fn take_statuses<L: BaseLink>(
        &mut self,
        now: Instant,
        raw: &[[u8; STATUS_LEN]; WHEELS],
        link: &mut L,
    ) -> Result<(), BaseError> {
        let mut ticks = [0i32; WHEELS];
        let mut rpm = [0i32; WHEELS];
        let mut flags = [StatusFlags::empty(); WHEELS];
        for (i, bytes) in raw.iter().enumerate() {
            // STATUS_LEN ≥ the certain length, so this parses; keep zeros otherwise.
            let s = WheelStatusRepr::from_bytes(bytes).unwrap_or_default();
            ticks[i] = s.position_ticks;
            rpm[i] = s.velocity_rpm;
            flags[i] = s.flags;
        }
        let previous = if self.have_status {
            self.flags
        } else {
            [StatusFlags::empty(); WHEELS]
        };
        self.flags = flags;
        self.have_status = true;
        self.odometry.update(now, ticks, rpm);

        if self.is_permanently_faulted() {
            return Ok(());
        }
        match self.step {
            InitStep::CheckFirmware | InitStep::ClearTimeout => Ok(()),
            InitStep::Commutation => {
                let since = *self.commutation_since.get_or_insert(now);
                let result = self.clear_timeout_flags(link);
                let mask = self.uninitialised_mask();
                if mask == 0 {
                    self.step = InitStep::Done;
                    self.state = BaseState::Ready;
                } else if now.saturating_since(since) > self.config.commutation_timeout {
                    self.state = BaseState::Fault(BaseFault::CommutationTimeout {
                        uninitialised: mask,
                    });
                }
                result
            }
            InitStep::Done => {
                self.count_edges(&previous);
                let result = self.clear_timeout_flags(link);
                let result = result.and(self.handle_i2t(now, link));
                self.state = match self.hold_fault() {
                    Some(f) => BaseState::Fault(f),
                    None => BaseState::Ready,
                };
                result
            }
        }
    }

    fn count_edges(&mut self, previous: &[StatusFlags; WHEELS]) {
        for (now, before) in self.flags.iter().zip(previous.iter()) {
            let rising = now.difference(*before);
            let f = &mut self.faults;
            if rising.intersects(StatusFlags::OVER_CURRENT) {
                f.over_current_events = f.over_current_events.saturating_add(1);
            }
            if rising.intersects(HOLD_POWER) {
                f.power_events = f.power_events.saturating_add(1);
            }
            if rising.intersects(HOLD_SENSOR) {
                f.sensor_events = f.sensor_events.saturating_add(1);
            }
        }
    }

    /// SAP 158 on every wheel reporting bit 16 (docs/youbot.md §5 issue #10).
    fn clear_timeout_flags<L: BaseLink>(&mut self, link: &mut L) -> Result<(), BaseError> {
        let mut result = Ok(());
        for wheel in Wheel::ALL {
            if self.flags[wheel.index()].contains(StatusFlags::ETHERCAT_TIMEOUT) {
                self.faults.ethercat_timeouts = self.faults.ethercat_timeouts.saturating_add(1);
                let req = TmclRequestRepr::drive(Opcode::Sap, param::CLEAR_ETHERCAT_TIMEOUT, 1);
                if let Err(e) = self.transact(link, wheel, req) {
                    result = Err(e);
                }
            }
        }
        result
    }

    /// I²t: note the event, wait the cool-down, then SAP 29.
    fn handle_i2t<L: BaseLink>(&mut self, now: Instant, link: &mut L) -> Result<(), BaseError> {
        let mut result = Ok(());
        for wheel in Wheel::ALL {
            let i = wheel.index();
            if !self.flags[i].contains(StatusFlags::I2T_EXCEEDED) {
                self.i2t_since[i] = None;
                continue;
            }
            match self.i2t_since[i] {
                None => {
                    self.faults.i2t_events = self.faults.i2t_events.saturating_add(1);
                    self.i2t_since[i] = Some(now);
                }
                Some(t) if now.saturating_since(t) >= self.config.i2t_cooldown => {
                    let req = TmclRequestRepr::drive(Opcode::Sap, param::CLEAR_I2T, 1);
                    self.faults.i2t_clears = self.faults.i2t_clears.saturating_add(1);
                    // Restart the cool-down: if the flag persists, clear again only later.
                    self.i2t_since[i] = Some(now);
                    if let Err(e) = self.transact(link, wheel, req) {
                        result = Err(e);
                    }
                }
                Some(_) => {}
            }
        }
        result
    }

    /// The first transient fault any wheel reports, if any.
    fn hold_fault(&self) -> Option<BaseFault> {
        for (wheel, f) in Wheel::ALL.into_iter().zip(self.flags.iter()) {
            if f.intersects(StatusFlags::I2T_EXCEEDED) {
                return Some(BaseFault::I2tExceeded { wheel });
            }
            if f.intersects(StatusFlags::OVER_CURRENT) {
                return Some(BaseFault::OverCurrent { wheel });
            }
            if f.intersects(HOLD_POWER) {
                return Some(BaseFault::Power {
                    wheel,
                    flags: f.bits(),
                });
            }
            if f.intersects(HOLD_SENSOR) {
                return Some(BaseFault::Sensor {
                    wheel,
                    flags: f.bits(),
                });
            }
        }
        None
    }
}
