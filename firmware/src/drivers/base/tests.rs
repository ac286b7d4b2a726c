//! The base driver against a scripted link. Wire bytes and constants are re-declared here from
//! docs/youbot.md rather than imported, so a wrong constant in the driver cannot confirm itself.

use super::*;
use std::collections::VecDeque;

// docs/youbot.md §1.3, §1.4, §1.7.
const MODE_STOP: u8 = 0;
const MODE_VELOCITY: u8 = 2;
const BIT_OVER_CURRENT: u32 = 1 << 0;
const BIT_VELOCITY: u32 = 1 << 9;
const BIT_INIT: u32 = 1 << 15;
const BIT_TIMEOUT: u32 = 1 << 16;
const BIT_I2T: u32 = 1 << 17;
const OP_SAP: u8 = 5;
const OP_FW: u8 = 136;
const P_CLEAR_I2T: u8 = 29;
const P_CLEAR_TIMEOUT: u8 = 158;

fn cmd(rpm: i32, mode: u8) -> [u8; 5] {
    let b = rpm.to_le_bytes();
    [b[0], b[1], b[2], b[3], mode]
}

fn status(ticks: i32, rpm: i32, flags: u32) -> [u8; 16] {
    let mut s = [0u8; 16];
    s[0..4].copy_from_slice(&ticks.to_le_bytes());
    s[8..12].copy_from_slice(&rpm.to_le_bytes());
    s[12..16].copy_from_slice(&flags.to_le_bytes());
    s
}

fn req(op: u8, ty: u8, value: i32) -> [u8; 8] {
    let v = value.to_be_bytes();
    [0, op, ty, 0, v[0], v[1], v[2], v[3]]
}

fn ok_reply(op: u8) -> [u8; 8] {
    [2, 1, 100, op, 0, 0, 0, 0]
}

enum Step {
    Exchange {
        expect: [[u8; 5]; 4],
        reply: [[u8; 16]; 4],
    },
    ExchangeFails,
    Mailbox {
        wheel: Wheel,
        expect: [u8; 8],
        reply: [u8; 8],
    },
}

/// A link that checks every call against a script; `done()` fails on leftovers.
struct ScriptLink {
    steps: VecDeque<Step>,
    calls: usize,
}

impl ScriptLink {
    fn new() -> Self {
        Self {
            steps: VecDeque::new(),
            calls: 0,
        }
    }
    fn exchange(&mut self, expect: [[u8; 5]; 4], reply: [[u8; 16]; 4]) -> &mut Self {
        self.steps.push_back(Step::Exchange { expect, reply });
        self
    }
    fn same(&mut self, c: [u8; 5], s: [u8; 16]) -> &mut Self {
        self.exchange([c; 4], [s; 4])
    }
    fn mailbox(&mut self, wheel: Wheel, expect: [u8; 8], reply: [u8; 8]) -> &mut Self {
        self.steps.push_back(Step::Mailbox {
            wheel,
            expect,
            reply,
        });
        self
    }
    fn fails(&mut self) -> &mut Self {
        self.steps.push_back(Step::ExchangeFails);
        self
    }
    fn done(&self) {
        assert!(
            self.steps.is_empty(),
            "{} scripted transactions never happened (after {} calls)",
            self.steps.len(),
            self.calls
        );
    }
}

impl BaseLink for ScriptLink {
    type Error = ();
    fn exchange(
        &mut self,
        commands: &[[u8; 5]; 4],
        statuses: &mut [[u8; STATUS_LEN]; 4],
    ) -> Result<(), LinkError<()>> {
        self.calls += 1;
        match self.steps.pop_front() {
            Some(Step::Exchange { expect, reply }) => {
                assert_eq!(commands, &expect, "commands of call {}", self.calls);
                *statuses = reply;
                Ok(())
            }
            Some(Step::ExchangeFails) => Err(LinkError::Transport(())),
            Some(Step::Mailbox { wheel, expect, .. }) => {
                panic!(
                    "call {}: exchange, expected mailbox {wheel} {expect:?}",
                    self.calls
                )
            }
            None => panic!("call {}: unscripted exchange {commands:?}", self.calls),
        }
    }
    fn mailbox(&mut self, wheel: Wheel, request: &[u8; 8]) -> Result<[u8; 8], LinkError<()>> {
        self.calls += 1;
        match self.steps.pop_front() {
            Some(Step::Mailbox {
                wheel: w,
                expect,
                reply,
            }) => {
                assert_eq!(
                    (wheel, request),
                    (w, &expect),
                    "mailbox call {}",
                    self.calls
                );
                Ok(reply)
            }
            _ => panic!(
                "call {}: unexpected mailbox {wheel} {request:?}",
                self.calls
            ),
        }
    }
}

fn ms(t: u64) -> Instant {
    Instant::from_millis(t)
}

/// Scripts and runs the start-up: firmware, timeout clear, one commutation cycle. Ends Ready at
/// t = 20 ms with ticks 0.
fn bring_up(base: &mut YoubotBase) {
    let mut link = ScriptLink::new();
    for w in Wheel::ALL {
        link.mailbox(w, req(OP_FW, 0, 0), *b"1632V200");
    }
    link.same(cmd(0, MODE_STOP), status(0, 0, BIT_TIMEOUT));
    for w in Wheel::ALL {
        link.mailbox(w, req(OP_SAP, P_CLEAR_TIMEOUT, 1), ok_reply(OP_SAP));
    }
    // Not initialised yet: the wheels turn at 100 rpm until bit 15 shows.
    link.same(cmd(100, MODE_VELOCITY), status(0, 100, BIT_VELOCITY));
    link.same(
        cmd(100, MODE_VELOCITY),
        status(0, 0, BIT_INIT | BIT_VELOCITY),
    );

    base.poll(ms(0), &mut link).unwrap();
    assert_eq!(base.state(), BaseState::Initialising);
    assert_eq!(base.init_step(), InitStep::ClearTimeout);
    base.poll(ms(10), &mut link).unwrap();
    assert_eq!(base.init_step(), InitStep::Commutation);
    base.poll(ms(20), &mut link).unwrap();
    assert_eq!(base.state(), BaseState::Ready);
    link.done();
    let fw = base.firmware().unwrap();
    assert_eq!((fw.controller_type, fw.version), (1632, 200));
}

fn ready_flags() -> u32 {
    BIT_INIT | BIT_VELOCITY
}

#[test]
fn kinematics_golden_numbers() {
    // docs/youbot.md §2 derived numbers: 0.8 m/s straight = 16.84 rad/s = 4156 motor rpm.
    let w = inverse_kinematics(BodyVelocity::new(0.8, 0.0, 0.0));
    assert!((w[1] - 16.842).abs() < 1e-3, "{w:?}");
    assert_eq!(w.map(wheel_rad_s_to_motor_rpm), [-4156, 4156, -4156, 4156]);
    // Left: FL +, FR +, BL −, BR −.
    let l = inverse_kinematics(BodyVelocity::new(0.0, 0.5, 0.0)).map(|x| x.signum());
    assert_eq!(l, [1.0, 1.0, -1.0, -1.0]);
    // CCW: all positive, k/r = 8.105.
    let r = inverse_kinematics(BodyVelocity::new(0.0, 0.0, 1.0));
    for x in r {
        assert!((x - 8.105).abs() < 1e-3, "{r:?}");
    }
    // 1 motor rpm ≈ 0.19 mm/s at the tyre; 246.73 rpm per wheel rad/s.
    assert!((motor_rpm_to_wheel_rad_s(1) * 0.0475 - 0.000_19).abs() < 0.000_005);
    assert_eq!(wheel_rad_s_to_motor_rpm(1.0), 247);
    assert!((motor_rpm_to_wheel_rad_s(24673) - 100.0).abs() < 0.01);
    assert_eq!(wheel_rad_s_to_motor_rpm(f32::NAN), 0);
    assert_eq!(wheel_rad_s_to_motor_rpm(f32::INFINITY), i32::MAX);
    // 103 351.6 ticks per wheel revolution.
    let rev = kinematics::ticks_to_wheel_rad(103_352);
    assert!((rev - 2.0 * core::f32::consts::PI).abs() < 1e-4, "{rev}");
}

#[test]
fn ik_then_fk_is_identity() {
    for &(vx, vy, w) in &[
        (0.3, -0.2, 0.7),
        (-0.8, 0.0, 0.0),
        (0.0, 0.4, -1.5),
        (0.1, 0.1, 0.1),
    ] {
        let v = forward_kinematics(inverse_kinematics(BodyVelocity::new(vx, vy, w)));
        assert!((v.vx_m_s - vx).abs() < 1e-5);
        assert!((v.vy_m_s - vy).abs() < 1e-5);
        assert!((v.omega_rad_s - w).abs() < 1e-5);
    }
}

#[test]
fn bring_up_then_drive_then_watchdog() {
    let mut base = YoubotBase::new(YoubotBaseConfig::default());
    bring_up(&mut base);
    let mut link = ScriptLink::new();
    let s = status(0, 0, ready_flags());
    link.same(cmd(0, MODE_VELOCITY), s);
    link.exchange(
        [
            cmd(-4156, MODE_VELOCITY),
            cmd(4156, MODE_VELOCITY),
            cmd(-4156, MODE_VELOCITY),
            cmd(4156, MODE_VELOCITY),
        ],
        [s; 4],
    );
    // Still fresh at 200 ms after the command...
    link.exchange(
        [
            cmd(-4156, MODE_VELOCITY),
            cmd(4156, MODE_VELOCITY),
            cmd(-4156, MODE_VELOCITY),
            cmd(4156, MODE_VELOCITY),
        ],
        [s; 4],
    );
    // ...stale after: wheels to 0 in velocity mode.
    link.same(cmd(0, MODE_VELOCITY), s);
    // A new command revives it; stop() zeroes it again.
    link.exchange(
        [
            cmd(4156, MODE_VELOCITY),
            cmd(-4156, MODE_VELOCITY),
            cmd(4156, MODE_VELOCITY),
            cmd(-4156, MODE_VELOCITY),
        ],
        [s; 4],
    );
    link.same(cmd(0, MODE_VELOCITY), s);

    base.poll(ms(30), &mut link).unwrap();
    base.command(ms(35), BodyVelocity::new(0.8, 0.0, 0.0));
    base.poll(ms(40), &mut link).unwrap();
    base.poll(ms(235), &mut link).unwrap();
    assert_eq!(base.faults().watchdog_stops, 0);
    base.poll(ms(236), &mut link).unwrap();
    assert_eq!(base.faults().watchdog_stops, 1);
    // Over the limit: 2 m/s backwards is clamped to 0.8.
    base.command(ms(300), BodyVelocity::new(-2.0, 0.0, 0.0));
    base.poll(ms(310), &mut link).unwrap();
    base.stop();
    base.poll(ms(320), &mut link).unwrap();
    link.done();
    assert_eq!(base.state(), BaseState::Ready);
}

#[test]
fn clamps_linear_norm_angular_and_wheels() {
    let mut base = YoubotBase::new(YoubotBaseConfig::default());
    base.command(ms(0), BodyVelocity::new(1.2, 0.2, 0.0));
    let v = base.setpoint();
    assert!((libm::sqrtf(v.vx_m_s * v.vx_m_s + v.vy_m_s * v.vy_m_s) - 0.8).abs() < 1e-5);
    assert!((v.vx_m_s / v.vy_m_s - 6.0).abs() < 1e-4);
    base.command(ms(0), BodyVelocity::new(0.0, 0.0, -9.0));
    assert_eq!(base.setpoint().omega_rad_s, -2.0);
    // 0.8 m/s with 2 rad/s: FR would need (0.8 + 0.77)/0.0475 = 33 rad/s > 21.3, scaled down.
    base.command(ms(0), BodyVelocity::new(0.8, 0.0, 2.0));
    let w = inverse_kinematics(base.setpoint());
    let fastest = w.iter().fold(0.0f32, |m, x| m.max(x.abs()));
    assert!(
        (fastest - base.config().max_wheel_rad_s).abs() < 1e-3,
        "{w:?}"
    );
    base.command(ms(0), BodyVelocity::new(f32::NAN, 0.1, 0.0));
    assert_eq!(base.setpoint(), BodyVelocity::default());
}

#[test]
fn firmware_mismatch_faults_and_stops() {
    let mut base = YoubotBase::new(YoubotBaseConfig::default());
    let mut link = ScriptLink::new();
    link.mailbox(Wheel::FrontLeft, req(OP_FW, 0, 0), *b"1632V200");
    link.mailbox(Wheel::FrontRight, req(OP_FW, 0, 0), *b"1632V200");
    link.mailbox(Wheel::BackLeft, req(OP_FW, 0, 0), *b"1632V148");
    link.same(cmd(0, MODE_STOP), status(0, 0, 0));
    // Later cycles: no mailbox, motor stop, even with a command.
    link.same(cmd(0, MODE_STOP), status(0, 0, 0));
    base.poll(ms(0), &mut link).unwrap();
    assert_eq!(
        base.state(),
        BaseState::Fault(BaseFault::FirmwareMismatch {
            wheel: Wheel::BackLeft,
            controller_type: 1632,
            version: 148
        })
    );
    base.command(ms(5), BodyVelocity::new(0.5, 0.0, 0.0));
    base.poll(ms(10), &mut link).unwrap();
    link.done();

    let mut other = YoubotBase::new(YoubotBaseConfig::default());
    let mut link = ScriptLink::new();
    link.mailbox(Wheel::FrontLeft, req(OP_FW, 0, 0), *b"610V200\0");
    link.same(cmd(0, MODE_STOP), status(0, 0, 0));
    other.poll(ms(0), &mut link).unwrap();
    assert!(matches!(
        other.state(),
        BaseState::Fault(BaseFault::FirmwareMismatch {
            wheel: Wheel::FrontLeft,
            controller_type: 610,
            ..
        })
    ));
    let mut garbage = YoubotBase::new(YoubotBaseConfig::default());
    let mut link = ScriptLink::new();
    link.mailbox(
        Wheel::FrontLeft,
        req(OP_FW, 0, 0),
        [2, 1, 100, 136, 0, 0, 0, 0],
    );
    link.same(cmd(0, MODE_STOP), status(0, 0, 0));
    assert_eq!(
        garbage.poll(ms(0), &mut link),
        Err(BaseError::BadFirmwareReply {
            wheel: Wheel::FrontLeft
        })
    );
    assert!(matches!(garbage.state(), BaseState::Fault(_)));
    link.done();
}

#[test]
fn commutation_times_out() {
    let mut base = YoubotBase::new(YoubotBaseConfig::default());
    let mut link = ScriptLink::new();
    for w in Wheel::ALL {
        link.mailbox(w, req(OP_FW, 0, 0), *b"1632V200");
    }
    link.same(cmd(0, MODE_STOP), status(0, 0, 0));
    for w in Wheel::ALL {
        link.mailbox(w, req(OP_SAP, P_CLEAR_TIMEOUT, 1), ok_reply(OP_SAP));
    }
    // Wheel 1 (FR) never initialises.
    let stuck = [
        status(0, 100, BIT_INIT),
        status(0, 100, 0),
        status(0, 100, BIT_INIT),
        status(0, 100, BIT_INIT),
    ];
    link.exchange([cmd(100, MODE_VELOCITY); 4], stuck);
    link.exchange([cmd(100, MODE_VELOCITY); 4], stuck);
    link.exchange([cmd(100, MODE_VELOCITY); 4], stuck);
    link.exchange([cmd(0, MODE_STOP); 4], stuck);
    base.poll(ms(0), &mut link).unwrap();
    base.poll(ms(10), &mut link).unwrap();
    base.poll(ms(20), &mut link).unwrap();
    assert_eq!(base.state(), BaseState::Initialising);
    base.poll(ms(5011), &mut link).unwrap();
    assert_eq!(
        base.state(),
        BaseState::Fault(BaseFault::CommutationTimeout {
            uninitialised: 0b0010
        })
    );
    base.poll(ms(5030), &mut link).unwrap();
    link.done();
}

#[test]
fn ethercat_timeout_flag_is_cleared_with_sap_158() {
    let mut base = YoubotBase::new(YoubotBaseConfig::default());
    bring_up(&mut base);
    let before = base.faults().ethercat_timeouts;
    let mut link = ScriptLink::new();
    let ok = status(0, 0, ready_flags());
    link.exchange(
        [cmd(0, MODE_VELOCITY); 4],
        [ok, status(0, 0, ready_flags() | BIT_TIMEOUT), ok, ok],
    );
    link.mailbox(
        Wheel::FrontRight,
        req(OP_SAP, P_CLEAR_TIMEOUT, 1),
        ok_reply(OP_SAP),
    );
    link.same(cmd(0, MODE_VELOCITY), ok);
    base.poll(ms(30), &mut link).unwrap();
    base.poll(ms(40), &mut link).unwrap();
    link.done();
    assert_eq!(base.faults().ethercat_timeouts, before + 1);
    assert_eq!(base.state(), BaseState::Ready);
}

#[test]
fn i2t_stops_then_clears_with_sap_29_after_cooldown() {
    let mut base = YoubotBase::new(YoubotBaseConfig::default());
    bring_up(&mut base);
    let fwd = [
        cmd(-1039, MODE_VELOCITY),
        cmd(1039, MODE_VELOCITY),
        cmd(-1039, MODE_VELOCITY),
        cmd(1039, MODE_VELOCITY),
    ];
    let ok = status(0, 0, ready_flags());
    let hot = [ok, ok, ok, status(0, 0, ready_flags() | BIT_I2T)];
    let mut link = ScriptLink::new();
    link.exchange(fwd, hot);
    link.exchange([cmd(0, MODE_VELOCITY); 4], hot);
    // After the 1 s cool-down: SAP 29 to wheel 3.
    link.exchange([cmd(0, MODE_VELOCITY); 4], hot);
    link.mailbox(
        Wheel::BackRight,
        req(OP_SAP, P_CLEAR_I2T, 1),
        ok_reply(OP_SAP),
    );
    link.exchange([cmd(0, MODE_VELOCITY); 4], [ok; 4]);
    link.exchange(fwd, [ok; 4]);

    let v = BodyVelocity::new(0.2, 0.0, 0.0);
    base.command(ms(30), v);
    base.poll(ms(30), &mut link).unwrap();
    assert_eq!(
        base.state(),
        BaseState::Fault(BaseFault::I2tExceeded {
            wheel: Wheel::BackRight
        })
    );
    base.command(ms(500), v);
    base.poll(ms(500), &mut link).unwrap();
    base.command(ms(1030), v);
    base.poll(ms(1030), &mut link).unwrap();
    assert_eq!(base.faults().i2t_clears, 1);
    base.command(ms(1040), v);
    base.poll(ms(1040), &mut link).unwrap();
    assert_eq!(base.state(), BaseState::Ready);
    base.command(ms(1050), v);
    base.poll(ms(1050), &mut link).unwrap();
    link.done();
    assert_eq!(base.faults().i2t_events, 1);
}

#[test]
fn over_current_holds_the_wheels_while_set() {
    let mut base = YoubotBase::new(YoubotBaseConfig::default());
    bring_up(&mut base);
    let ok = status(0, 0, ready_flags());
    let oc = [status(0, 0, ready_flags() | BIT_OVER_CURRENT), ok, ok, ok];
    let left = [
        cmd(1039, MODE_VELOCITY),
        cmd(1039, MODE_VELOCITY),
        cmd(-1039, MODE_VELOCITY),
        cmd(-1039, MODE_VELOCITY),
    ];
    let mut link = ScriptLink::new();
    link.exchange(left, oc);
    link.exchange([cmd(0, MODE_VELOCITY); 4], oc);
    link.exchange([cmd(0, MODE_VELOCITY); 4], [ok; 4]);
    link.exchange(left, [ok; 4]);
    let v = BodyVelocity::new(0.0, 0.2, 0.0);
    for t in [30, 40, 50, 60] {
        base.command(ms(t), v);
        base.poll(ms(t), &mut link).unwrap();
        if t == 30 {
            assert_eq!(
                base.state(),
                BaseState::Fault(BaseFault::OverCurrent {
                    wheel: Wheel::FrontLeft
                })
            );
        }
    }
    link.done();
    assert_eq!(base.state(), BaseState::Ready);
    assert_eq!(base.faults().over_current_events, 1);
}

#[test]
fn link_loss_becomes_a_fault() {
    let cfg = YoubotBaseConfig {
        max_consecutive_link_errors: 3,
        ..Default::default()
    };
    let mut base = YoubotBase::new(cfg);
    bring_up(&mut base);
    let mut link = ScriptLink::new();
    link.fails().fails();
    link.same(cmd(0, MODE_VELOCITY), status(0, 0, ready_flags()));
    link.fails().fails().fails();
    // While lost: zero setpoints, even with a fresh command; a good exchange ends it.
    link.same(cmd(0, MODE_VELOCITY), status(0, 0, ready_flags()));
    for t in 0..2 {
        assert_eq!(
            base.poll(ms(30 + t), &mut link),
            Err(BaseError::Link(LinkErrorKind::Transport(())))
        );
    }
    base.poll(ms(40), &mut link).unwrap();
    assert_eq!(base.state(), BaseState::Ready);
    for t in 0..3 {
        assert!(base.poll(ms(50 + t), &mut link).is_err());
    }
    assert_eq!(
        base.state(),
        BaseState::Fault(BaseFault::LinkLost {
            consecutive_errors: 3
        })
    );
    base.command(ms(60), BodyVelocity::new(0.5, 0.0, 0.0));
    base.poll(ms(60), &mut link).unwrap();
    assert_eq!(base.state(), BaseState::Ready);
    link.done();
    assert_eq!(base.faults().link_errors, 5);
}

#[test]
fn odometry_follows_wrapping_ticks() {
    // Straight forward over the i32 wrap: right wheels count up through i32::MAX, left wheels
    // down through i32::MIN. 103 352 ticks = one wheel revolution = 2π · 0.0475 m.
    let mut odo = OdometryTracker::new();
    let start = [
        i32::MIN + 1000,
        i32::MAX - 1000,
        i32::MIN + 1000,
        i32::MAX - 1000,
    ];
    odo.update(ms(0), start, [0; 4]);
    let d = 103_352i32;
    let end = [
        start[0].wrapping_sub(d),
        start[1].wrapping_add(d),
        start[2].wrapping_sub(d),
        start[3].wrapping_add(d),
    ];
    assert!(end[1] < 0 && end[0] > 0, "the ticks wrapped");
    odo.update(ms(1000), end, [-4156, 4156, -4156, 4156]);
    let o = odo.odometry();
    let circ = 2.0 * core::f32::consts::PI * 0.0475;
    assert!((o.pose.position.x - circ).abs() < 1e-4, "{:?}", o.pose);
    assert!(o.pose.position.y.abs() < 1e-6);
    assert!(o.pose.theta.abs() < 1e-6);
    assert!((o.velocity.vx_m_s - 0.8).abs() < 1e-3);
    assert_eq!(o.updated_at, ms(1000));
    // A quarter turn in place, then forward: the step follows the new heading (+y).
    let quarter = (core::f32::consts::FRAC_PI_2 * 0.385 / 0.0475 / (2.0 * core::f32::consts::PI)
        * 103_351.6) as i32;
    let turned = end.map(|t| t.wrapping_add(quarter));
    odo.update(ms(2000), turned, [0; 4]);
    assert!((odo.odometry().pose.theta - core::f32::consts::FRAC_PI_2).abs() < 1e-3);
    let fwd = [
        turned[0].wrapping_sub(d),
        turned[1].wrapping_add(d),
        turned[2].wrapping_sub(d),
        turned[3].wrapping_add(d),
    ];
    odo.update(ms(3000), fwd, [0; 4]);
    let p = odo.odometry().pose;
    assert!((p.position.x - circ).abs() < 1e-3, "{p:?}");
    assert!((p.position.y - circ).abs() < 1e-3, "{p:?}");
}

#[test]
fn startup_mailbox_errors_are_retried_then_fault() {
    let cfg = YoubotBaseConfig {
        startup_mailbox_attempts: 2,
        ..Default::default()
    };
    let mut base = YoubotBase::new(cfg);
    let mut link = ScriptLink::new();
    for w in Wheel::ALL {
        link.mailbox(w, req(OP_FW, 0, 0), *b"1632V200");
    }
    link.same(cmd(0, MODE_STOP), status(0, 0, 0));
    // Status 4 (invalid value) twice on wheel 0's SAP 158.
    let refused = [2, 1, 4, OP_SAP, 0, 0, 0, 0];
    link.mailbox(Wheel::FrontLeft, req(OP_SAP, P_CLEAR_TIMEOUT, 1), refused);
    link.same(cmd(0, MODE_STOP), status(0, 0, 0));
    link.mailbox(Wheel::FrontLeft, req(OP_SAP, P_CLEAR_TIMEOUT, 1), refused);
    link.same(cmd(0, MODE_STOP), status(0, 0, 0));
    base.poll(ms(0), &mut link).unwrap();
    let err = Err(BaseError::MailboxStatus {
        wheel: Wheel::FrontLeft,
        opcode: OP_SAP,
        status: 4,
    });
    assert_eq!(base.poll(ms(10), &mut link), err);
    assert_eq!(base.state(), BaseState::Initialising);
    assert_eq!(base.poll(ms(20), &mut link), err);
    assert_eq!(
        base.state(),
        BaseState::Fault(BaseFault::StartupMailbox {
            wheel: Wheel::FrontLeft,
            opcode: OP_SAP
        })
    );
    assert_eq!(base.faults().mailbox_errors, 2);
    link.done();
}

mod props {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn fk_inverts_ik(vx in -2.0f32..2.0, vy in -2.0f32..2.0, w in -4.0f32..4.0) {
            let v = forward_kinematics(inverse_kinematics(BodyVelocity::new(vx, vy, w)));
            prop_assert!((v.vx_m_s - vx).abs() < 1e-4);
            prop_assert!((v.vy_m_s - vy).abs() < 1e-4);
            prop_assert!((v.omega_rad_s - w).abs() < 1e-4);
        }

        #[test]
        fn commands_respect_every_limit(vx in -10.0f32..10.0, vy in -10.0f32..10.0, w in -10.0f32..10.0) {
            let mut base = YoubotBase::new(YoubotBaseConfig::default());
            base.command(ms(0), BodyVelocity::new(vx, vy, w));
            let s = base.setpoint();
            let c = base.config();
            prop_assert!(libm::sqrtf(s.vx_m_s * s.vx_m_s + s.vy_m_s * s.vy_m_s) <= c.max_linear_m_s + 1e-5);
            prop_assert!(s.omega_rad_s.abs() <= c.max_angular_rad_s + 1e-6);
            for x in inverse_kinematics(s) {
                prop_assert!(x.abs() <= c.max_wheel_rad_s + 1e-3);
            }
            // Same direction as asked (a positive multiple of the linear part).
            prop_assert!(s.vx_m_s * vx >= 0.0 && s.vy_m_s * vy >= 0.0);
        }

        #[test]
        fn odometry_ignores_where_the_ticks_start(offset in any::<i32>(), d in proptest::array::uniform4(-200_000i32..200_000)) {
            let run = |start: i32| {
                let mut o = OdometryTracker::new();
                o.update(ms(0), [start; 4], [0; 4]);
                o.update(ms(10), d.map(|x| start.wrapping_add(x)), [0; 4]);
                o.odometry().pose
            };
            let a = run(0);
            let b = run(offset);
            prop_assert!((a.position.x - b.position.x).abs() < 1e-6);
            prop_assert!((a.position.y - b.position.y).abs() < 1e-6);
            prop_assert!((a.theta - b.theta).abs() < 1e-6);
        }
    }
}
