//! Four simulated TMCM-1632 wheel controllers behind the firmware's [`BaseLink`], consuming and
//! producing the exact process-data and TMCL bytes of docs/youbot.md §1.2–§1.7.
//!
//! This models youbot_driver's documented behaviour, not the real bus; every modelling choice
//! below is ours where docs/youbot.md says "unverified":
//! - Velocity mode (2) follows the setpoint in motor rpm with a ramp limited to
//!   [`SimBaseConfig::accel_rpm_per_s`] (10 000 rpm/s by default ≈ 1.9 m/s² at the tyre; the
//!   TMCM's real acceleration parameter was not read). Setpoints are whole rpm (the wire's
//!   quantisation); the reported velocity is the actual speed rounded to whole rpm.
//! - Motor stop (0), initialise (7), set-reference (4, zeroes the encoder) and the unmodelled
//!   modes (position, current, PWM, unknown) all ramp the motor to 0; "no more action" (3) keeps
//!   the previous target.
//! - Encoders count 4000 ticks per motor revolution into a wrapping i32.
//! - Bit 15 (initialised) is set once a wheel has turned [`SimBaseConfig::commutation_revs`]
//!   motor revolutions (youbot_driver commutates by driving 100 rpm), or after 0.2 s in mode 7.
//! - Bit 16 (EtherCAT timeout) latches on every wheel when `exchange()` has not been called for
//!   longer than parameter 90 (GGP/SGP 90, milliseconds; default [`SimBaseConfig::timeout_ms`]).
//!   While latched a wheel ignores commands and ramps to 0; SAP 158 clears it.
//! - Bit 17 (I²t) and any other flag come only from [`SimBase::inject_fault`]; I²t and
//!   over-current stop the motor. I²t is cleared by SAP 29, bit 16 by SAP 158, the others by
//!   [`SimBase::clear_fault`].
//! - Wheel slip: each wheel's ground speed is its rim speed times (1 − slip·u), u uniform in
//!   [0, 1) drawn per wheel per [`SimBase::advance`] from a seeded splitmix64 ([`crate::rng`]), minus the wheel's
//!   constant [`SimBaseConfig::grip_bias`]. Encoders see the motor, so slip makes odometry
//!   overestimate motion.
//!
//! The true body velocity comes from this module's own mecanum forward kinematics in f64
//! (docs/youbot.md §2), written independently of the firmware's f32 code.

use crate::rng::Rng;
use core::convert::Infallible;

use rota_firmware::drivers::base::{BaseLink, LinkError, Wheel, STATUS_LEN, WHEELS};
use rota_protocol::youbot::tmcl::param;
use rota_protocol::youbot::{
    ControllerMode, FirmwareVersion, Opcode, StatusFlags, TmclReplyRepr, TmclRequestRepr,
    TmclStatus, WheelCommandRepr, WheelStatusRepr,
};

/// Wheel radius, metres (youbot_driver `youbot-base.cfg`).
const WHEEL_RADIUS_M: f64 = 0.0475;
/// (front–rear + left–right) / 2, metres: (0.47 + 0.30) / 2.
const LEVER_M: f64 = 0.385;
/// Motor revolutions per wheel revolution, 9405/364.
const GEARBOX: f64 = 9405.0 / 364.0;
/// Encoder ticks per motor revolution.
const TICKS_PER_MOTOR_REV: f64 = 4000.0;
/// Time in mode 7 until a wheel reports initialised, seconds (our choice).
const MODE7_INIT_S: f64 = 0.2;
/// Reply address of TMCL replies (host address; youbot_driver does not check it).
const REPLY_ADDRESS: u8 = 2;
/// Module address in TMCL replies.
const REPLY_MODULE: u8 = 1;

/// Settings of [`SimBase`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimBaseConfig {
    /// Wheel slip: 0 = none; the largest fraction of rim speed lost to the ground.
    pub slip: f64,
    /// Constant grip loss per wheel (FL, FR, BL, BR), fractions of rim speed, subtracted on top
    /// of the random slip (a worn or under-inflated wheel); 0 = none.
    pub grip_bias: [f64; 4],
    /// Seed of the slip generator.
    pub seed: u64,
    /// Motor acceleration limit, rpm per second.
    pub accel_rpm_per_s: f64,
    /// Largest motor speed the controller follows, rpm.
    pub max_rpm: f64,
    /// Initial value of global parameter 90 (EtherCAT timeout), milliseconds.
    pub timeout_ms: i32,
    /// Motor revolutions of travel before a wheel reports initialised (bit 15).
    pub commutation_revs: f64,
    /// Start already commutated (a base that ran before).
    pub start_initialised: bool,
    /// What TMCL 136 answers.
    pub firmware: FirmwareVersion,
}

impl Default for SimBaseConfig {
    fn default() -> Self {
        Self {
            slip: 0.0,
            grip_bias: [0.0; 4],
            seed: 1,
            accel_rpm_per_s: 10_000.0,
            max_rpm: 6000.0,
            timeout_ms: 100,
            commutation_revs: 0.5,
            start_initialised: false,
            firmware: FirmwareVersion {
                controller_type: 1632,
                version: 200,
            },
        }
    }
}

/// One TMCM-1632.
#[derive(Debug, Clone)]
struct Tmcm {
    mode: ControllerMode,
    setpoint: i32,
    target_rpm: f64,
    rpm: f64,
    /// Motor position, ticks, unwrapped; the wire shows it wrapped into i32.
    ticks: f64,
    current_ma: f64,
    initialised: bool,
    commutation_travel_rev: f64,
    mode7_s: f64,
    /// Latched and injected flags (bits 16, 17 and anything injected).
    latched: StatusFlags,
    commutation_mode: i32,
    encoder_steps: i32,
    motor_poles: i32,
    /// Ground speed over rim speed in the last step.
    grip: f64,
}

impl Tmcm {
    fn new(initialised: bool) -> Self {
        Self {
            mode: ControllerMode::MotorStop,
            setpoint: 0,
            target_rpm: 0.0,
            rpm: 0.0,
            ticks: 0.0,
            current_ma: 0.0,
            initialised,
            commutation_travel_rev: 0.0,
            mode7_s: 0.0,
            latched: StatusFlags::empty(),
            commutation_mode: 0,
            encoder_steps: 4000,
            motor_poles: 16,
            grip: 1.0,
        }
    }

    fn stopped_by_flags(&self) -> bool {
        self.latched.intersects(
            StatusFlags::ETHERCAT_TIMEOUT | StatusFlags::I2T_EXCEEDED | StatusFlags::OVER_CURRENT,
        )
    }

    fn flags(&self) -> StatusFlags {
        let mut f = self.latched;
        match self.mode {
            ControllerMode::Velocity => f.set(StatusFlags::VELOCITY_MODE, true),
            ControllerMode::Position => f.set(StatusFlags::POSITION_MODE, true),
            ControllerMode::Current => f.set(StatusFlags::CURRENT_MODE, true),
            ControllerMode::Pwm => f.set(StatusFlags::PWM_MODE, true),
            _ => {}
        }
        f.set(StatusFlags::INITIALIZED, self.initialised);
        f
    }

    fn status(&self) -> WheelStatusRepr {
        WheelStatusRepr {
            // Wrapping i32, like the controller's register.
            position_ticks: (self.ticks.round() as i64) as i32,
            current_ma: self.current_ma.round() as i32,
            velocity_rpm: self.rpm.round() as i32,
            flags: self.flags(),
        }
    }

    fn take_command(&mut self, c: WheelCommandRepr) {
        if self.latched.contains(StatusFlags::ETHERCAT_TIMEOUT) {
            return;
        }
        self.mode = c.mode;
        self.setpoint = c.setpoint;
        match c.mode {
            ControllerMode::Velocity => self.target_rpm = c.setpoint as f64,
            ControllerMode::NoMoreAction => {}
            ControllerMode::SetPositionToReference => {
                self.ticks = 0.0;
                self.target_rpm = 0.0;
            }
            _ => self.target_rpm = 0.0,
        }
        if c.mode != ControllerMode::Initialize {
            self.mode7_s = 0.0;
        }
    }

    /// Advances by `dt` seconds; returns the mean motor speed over the step, rpm.
    fn advance(&mut self, dt: f64, accel: f64, max_rpm: f64) -> f64 {
        let target = if self.stopped_by_flags() {
            0.0
        } else {
            self.target_rpm.clamp(-max_rpm, max_rpm)
        };
        let before = self.rpm;
        let step = (target - before).clamp(-accel * dt, accel * dt);
        self.rpm = before + step;
        // Exact for a linear ramp inside the step.
        let mean = 0.5 * (before + self.rpm);
        let revs = mean * dt / 60.0;
        self.ticks += revs * TICKS_PER_MOTOR_REV;
        // Crude: a friction term plus an acceleration term, mA.
        self.current_ma = if dt > 0.0 {
            150.0 * self.rpm.signum() * f64::from(self.rpm != 0.0) + step / dt / 20.0
        } else {
            self.current_ma
        };
        if self.mode == ControllerMode::Initialize {
            self.mode7_s += dt;
            if self.mode7_s >= MODE7_INIT_S {
                self.initialised = true;
            }
        }
        mean
    }
}

/// The four wheel controllers of a simulated youBot base, FL, FR, BL, BR.
#[derive(Debug, Clone)]
pub struct SimBase {
    config: SimBaseConfig,
    wheels: [Tmcm; WHEELS],
    rng: Rng,
    time_s: f64,
    last_exchange_s: f64,
    timeout_ms: i32,
    /// Mean ground speed per wheel over the last step, rad/s.
    mean_ground_rad_s: [f64; 4],
    last_dt: f64,
    /// A wrong encoder count to report once for one wheel (fault injection).
    corrupt: Option<(Wheel, i32)>,
}

/// Mecanum forward kinematics, f64: wheel rad/s (FL, FR, BL, BR) → (vx, vy, ω).
fn body_from_wheels(w: [f64; 4]) -> (f64, f64, f64) {
    let [fl, fr, bl, br] = w;
    let r4 = WHEEL_RADIUS_M / 4.0;
    (
        r4 * (fr + br - fl - bl),
        r4 * (fl + fr - bl - br),
        r4 / LEVER_M * (fl + fr + bl + br),
    )
}

fn rpm_to_wheel_rad_s(rpm: f64) -> f64 {
    rpm / GEARBOX * 2.0 * std::f64::consts::PI / 60.0
}

impl SimBase {
    /// Four controllers at rest, encoders at 0, time 0.
    pub fn new(config: SimBaseConfig) -> Self {
        let w = Tmcm::new(config.start_initialised);
        Self {
            config,
            wheels: [w.clone(), w.clone(), w.clone(), w],
            rng: Rng::from_state(config.seed),
            time_s: 0.0,
            last_exchange_s: 0.0,
            timeout_ms: config.timeout_ms,
            mean_ground_rad_s: [0.0; 4],
            last_dt: 0.0,
            corrupt: None,
        }
    }

    /// Simulated time, seconds since [`new`](Self::new).
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Makes the next wheel status report `ticks` as `wheel`'s encoder count (a well-formed but
    /// wrong reading, for fault injection).
    pub fn corrupt_next_status(&mut self, wheel: Wheel, ticks: i32) {
        self.corrupt = Some((wheel, ticks));
    }

    /// Lets `dt_s` seconds of simulated time pass: timeout latch, ramps, ticks, commutation.
    pub fn advance(&mut self, dt_s: f64) {
        let dt = if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 };
        self.time_s += dt;
        let timeout_s = f64::from(self.timeout_ms.max(0)) / 1000.0;
        if self.timeout_ms > 0 && self.time_s - self.last_exchange_s > timeout_s {
            for w in &mut self.wheels {
                w.latched.set(StatusFlags::ETHERCAT_TIMEOUT, true);
            }
        }
        let (accel, max_rpm, slip) = (
            self.config.accel_rpm_per_s,
            self.config.max_rpm,
            self.config.slip,
        );
        for (i, w) in self.wheels.iter_mut().enumerate() {
            let mean_rpm = w.advance(dt, accel, max_rpm);
            if !w.initialised {
                w.commutation_travel_rev += (mean_rpm * dt / 60.0).abs();
                if w.commutation_travel_rev >= self.config.commutation_revs {
                    w.initialised = true;
                }
            }
            w.grip = if slip > 0.0 {
                1.0 - slip * self.rng.uniform()
            } else {
                1.0
            } - self.config.grip_bias[i];
            self.mean_ground_rad_s[i] = rpm_to_wheel_rad_s(mean_rpm) * w.grip;
        }
        self.last_dt = dt;
    }

    /// Wheel (rim) speeds now, rad/s, FL, FR, BL, BR.
    pub fn wheel_speeds_rad_s(&self) -> [f64; 4] {
        self.wheels.each_ref().map(|w| rpm_to_wheel_rad_s(w.rpm))
    }

    /// True body velocity now (with the last step's slip): vx, vy m/s in the robot frame, ω
    /// rad/s CCW.
    pub fn body_velocity(&self) -> (f64, f64, f64) {
        body_from_wheels(
            self.wheels
                .each_ref()
                .map(|w| rpm_to_wheel_rad_s(w.rpm) * w.grip),
        )
    }

    /// True motion during the last [`advance`](Self::advance): the mean body velocity times the
    /// step, (dx, dy) metres in the robot frame, dθ radians. Integrate it with the midpoint
    /// heading to follow the true robot.
    pub fn step_displacement(&self) -> (f64, f64, f64) {
        let (vx, vy, w) = body_from_wheels(self.mean_ground_rad_s);
        (vx * self.last_dt, vy * self.last_dt, w * self.last_dt)
    }

    /// Sets `flags` (status bits, docs/youbot.md §1.4) on `wheel` until cleared: bit 17 by
    /// SAP 29, bit 16 by SAP 158, anything else by [`clear_fault`](Self::clear_fault).
    pub fn inject_fault(&mut self, wheel: Wheel, flags: u32) {
        let w = &mut self.wheels[wheel.index()];
        w.latched = w.latched.union(StatusFlags(flags));
    }

    /// Clears injected `flags` (status bits) on `wheel`.
    pub fn clear_fault(&mut self, wheel: Wheel, flags: u32) {
        let w = &mut self.wheels[wheel.index()];
        w.latched = w.latched.difference(StatusFlags(flags));
    }

    /// What `wheel` would report now (its certain 16 status bytes, parsed).
    pub fn wheel_status(&self, wheel: Wheel) -> WheelStatusRepr {
        self.wheels[wheel.index()].status()
    }

    /// The last command `wheel` accepted: (mode, setpoint in the mode's unit: motor rpm,
    /// ticks or mA).
    pub fn wheel_command(&self, wheel: Wheel) -> (ControllerMode, i32) {
        let w = &self.wheels[wheel.index()];
        (w.mode, w.setpoint)
    }

    fn answer(&mut self, wheel: Wheel, req: TmclRequestRepr) -> [u8; 8] {
        let mut reply = TmclReplyRepr {
            reply_address: REPLY_ADDRESS,
            module: REPLY_MODULE,
            status: TmclStatus::Ok,
            opcode: req.opcode,
            value: 0,
        };
        let timeout_ms = &mut self.timeout_ms;
        let w = &mut self.wheels[wheel.index()];
        if req.module != 0 {
            // Module 1 is the arm's gripper: nothing on a base wheel.
            reply.status = TmclStatus::InvalidCommand;
            return reply.to_bytes();
        }
        let status = match req.opcode {
            Opcode::FirmwareVersion => return self.config.firmware.to_bytes(),
            Opcode::Sap => match req.type_number {
                param::CLEAR_ETHERCAT_TIMEOUT => {
                    w.latched.set(StatusFlags::ETHERCAT_TIMEOUT, false);
                    TmclStatus::Ok
                }
                param::CLEAR_I2T => {
                    w.latched.set(StatusFlags::I2T_EXCEEDED, false);
                    TmclStatus::Ok
                }
                param::COMMUTATION_MODE => {
                    w.commutation_mode = req.value;
                    TmclStatus::Ok
                }
                param::ENCODER_STEPS => {
                    w.encoder_steps = req.value;
                    TmclStatus::Ok
                }
                param::MOTOR_POLES => {
                    w.motor_poles = req.value;
                    TmclStatus::Ok
                }
                param::STATUS_FLAGS | param::INITIALIZE_JOINT => TmclStatus::WriteProtected,
                _ => TmclStatus::WrongType,
            },
            Opcode::Gap => {
                let v = match req.type_number {
                    param::INITIALIZE_JOINT => Some(i32::from(w.initialised)),
                    param::STATUS_FLAGS => Some(w.flags().bits() as i32),
                    param::COMMUTATION_MODE => Some(w.commutation_mode),
                    param::ENCODER_STEPS => Some(w.encoder_steps),
                    param::MOTOR_POLES => Some(w.motor_poles),
                    _ => None,
                };
                match v {
                    Some(v) => {
                        reply.value = v;
                        TmclStatus::Ok
                    }
                    None => TmclStatus::WrongType,
                }
            }
            Opcode::Sgp | Opcode::Ggp => {
                if req.type_number == param::MOTOR_CONTROLLER_TIMEOUT && req.bank == 0 {
                    if req.opcode == Opcode::Sgp {
                        *timeout_ms = req.value;
                    }
                    reply.value = *timeout_ms;
                    TmclStatus::Ok
                } else {
                    TmclStatus::WrongType
                }
            }
            Opcode::Unknown(_) => TmclStatus::InvalidCommand,
            // Real TMCL instructions this model does not implement.
            _ => TmclStatus::CommandNotAvailable,
        };
        reply.status = status;
        reply.to_bytes()
    }
}

impl BaseLink for SimBase {
    type Error = Infallible;

    fn exchange(
        &mut self,
        commands: &[[u8; 5]; 4],
        statuses: &mut [[u8; STATUS_LEN]; 4],
    ) -> Result<(), LinkError<Infallible>> {
        self.last_exchange_s = self.time_s;
        for ((w, c), s) in self
            .wheels
            .iter_mut()
            .zip(commands.iter())
            .zip(statuses.iter_mut())
        {
            // A 5-byte array always parses.
            if let Ok(cmd) =
                WheelCommandRepr::parse(&rota_protocol::youbot::WheelCommand::new_unchecked(&c[..]))
            {
                w.take_command(cmd);
            }
            *s = w.status().to_bytes();
        }
        if let Some((wheel, ticks)) = self.corrupt.take() {
            statuses[wheel.index()][..4].copy_from_slice(&ticks.to_le_bytes());
        }
        Ok(())
    }

    fn mailbox(
        &mut self,
        wheel: Wheel,
        request: &[u8; 8],
    ) -> Result<[u8; 8], LinkError<Infallible>> {
        match TmclRequestRepr::from_bytes(request) {
            Ok(req) => Ok(self.answer(wheel, req)),
            Err(_) => Err(LinkError::MailboxTimeout),
        }
    }
}
