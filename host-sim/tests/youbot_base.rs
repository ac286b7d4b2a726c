//! The firmware's `YoubotBase` driver against the simulated TMCM-1632 controllers, in lockstep:
//! tests of the firmware, kept apart from the simulator's own (`src/devices/base.rs`). Wire
//! constants are re-declared from docs/youbot.md.

use rota_firmware::drivers::base::{
    BaseFault, BaseLink, BaseState, Wheel, YoubotBase, YoubotBaseConfig, STATUS_LEN,
};
use rota_firmware::geometry::BodyVelocity;
use rota_firmware::time::Instant;
use rota_host_sim::devices::base::*;
use rota_protocol::youbot::{ControllerMode, FirmwareVersion};

const BIT_INIT: u32 = 1 << 15;
const BIT_TIMEOUT: u32 = 1 << 16;
const BIT_I2T: u32 = 1 << 17;
const DT_MS: u64 = 10;

/// Firmware and simulator in lockstep, 10 ms cycles.
struct Rig {
    base: YoubotBase,
    sim: SimBase,
    t_ms: u64,
    /// The true pose, integrated from the sim's step displacements (midpoint heading).
    truth: (f64, f64, f64),
}

impl Rig {
    fn new(config: SimBaseConfig) -> Self {
        Self {
            base: YoubotBase::new(YoubotBaseConfig::default()),
            sim: SimBase::new(config),
            t_ms: 0,
            truth: (0.0, 0.0, 0.0),
        }
    }

    fn cycle(&mut self, command: Option<BodyVelocity>) {
        let now = Instant::from_millis(self.t_ms);
        if let Some(v) = command {
            self.base.command(now, v);
        }
        let _ = self.base.poll(now, &mut self.sim);
        self.sim.advance(DT_MS as f64 / 1000.0);
        let (dx, dy, dth) = self.sim.step_displacement();
        let mid = self.truth.2 + 0.5 * dth;
        self.truth.0 += mid.cos() * dx - mid.sin() * dy;
        self.truth.1 += mid.sin() * dx + mid.cos() * dy;
        self.truth.2 += dth;
        self.t_ms += DT_MS;
    }

    fn bring_up(&mut self) {
        for _ in 0..300 {
            self.cycle(None);
            if self.base.state() == BaseState::Ready {
                return;
            }
        }
        panic!("not ready after 3 s: {:?}", self.base.state());
    }
}

#[test]
fn bring_up_commutates_then_drives_the_commanded_velocity() {
    let mut rig = Rig::new(SimBaseConfig::default());
    // The sim starts uncommutated; the timeout latches before the firmware's first exchange
    // only if time passes, so let it.
    rig.sim.advance(0.5);
    assert!(rig.sim.wheel_status(Wheel::FrontLeft).flags.bits() & BIT_TIMEOUT != 0);
    rig.bring_up();
    for i in Wheel::ALL {
        let f = rig.sim.wheel_status(i).flags.bits();
        assert!(f & BIT_INIT != 0, "wheel {i} initialised");
        assert_eq!(f & BIT_TIMEOUT, 0, "wheel {i} timeout cleared");
    }
    // Commutation turned the wheels: every encoder moved forward.
    for i in Wheel::ALL {
        assert!(rig.sim.wheel_status(i).position_ticks > 1000);
    }
    assert!(rig.base.faults().ethercat_timeouts == 0);
    let v = BodyVelocity::new(0.3, -0.1, 0.4);
    for _ in 0..100 {
        rig.cycle(Some(v));
    }
    assert_eq!(rig.base.state(), BaseState::Ready);
    let (vx, vy, w) = rig.sim.body_velocity();
    // Quantisation: ±0.5 motor rpm per wheel ≈ 0.1 mm/s at the tyre.
    assert!((vx - 0.3).abs() < 5e-4, "vx {vx}");
    assert!((vy + 0.1).abs() < 5e-4, "vy {vy}");
    assert!((w - 0.4).abs() < 2e-3, "w {w}");
    // The wheels got mode 2 (velocity) and the sim reports bit 9.
    for i in Wheel::ALL {
        assert_eq!(rig.sim.wheel_command(i).0, ControllerMode::Velocity);
        assert!(rig.sim.wheel_status(i).flags.bits() & (1 << 9) != 0);
    }
    // The firmware's sensed velocity agrees.
    let o = rig.base.odometry().velocity;
    assert!((f64::from(o.vx_m_s) - vx).abs() < 1e-3);
    // Watchdog: no more commands, the base stops within 200 ms + ramp.
    for _ in 0..60 {
        rig.cycle(None);
    }
    let (vx, vy, w) = rig.sim.body_velocity();
    assert!(vx.abs() < 1e-9 && vy.abs() < 1e-9 && w.abs() < 1e-9);
}

#[test]
fn the_timeout_latch_trips_without_exchanges_and_the_firmware_clears_it() {
    let mut rig = Rig::new(SimBaseConfig::default());
    rig.bring_up();
    let v = BodyVelocity::new(0.5, 0.0, 0.0);
    for _ in 0..50 {
        rig.cycle(Some(v));
    }
    assert!(rig.sim.body_velocity().0 > 0.49);
    // 150 ms without exchange > 100 ms timeout.
    rig.sim.advance(0.15);
    for i in Wheel::ALL {
        assert!(rig.sim.wheel_status(i).flags.bits() & BIT_TIMEOUT != 0);
    }
    let before = rig.base.faults().ethercat_timeouts;
    rig.t_ms += 150;
    // The latched wheels ignore the setpoint and slow down...
    rig.cycle(Some(v));
    assert_eq!(rig.base.faults().ethercat_timeouts, before + 4);
    for i in Wheel::ALL {
        assert_eq!(rig.sim.wheel_status(i).flags.bits() & BIT_TIMEOUT, 0);
    }
    // ...and follow it again once cleared.
    for _ in 0..50 {
        rig.cycle(Some(v));
    }
    assert!((rig.sim.body_velocity().0 - 0.5).abs() < 5e-4);
}

#[test]
fn odometry_matches_the_integral_of_the_true_velocity() {
    let mut rig = Rig::new(SimBaseConfig::default());
    rig.bring_up();
    for k in 0..400 {
        let v = if k < 200 {
            BodyVelocity::new(0.4, 0.0, 0.5)
        } else {
            BodyVelocity::new(0.1, 0.3, -0.3)
        };
        rig.cycle(Some(v));
    }
    // One more poll so the firmware has read the last step's ticks.
    let now = Instant::from_millis(rig.t_ms);
    rig.base.poll(now, &mut rig.sim).unwrap();
    let p = rig.base.odometry().pose;
    let (x, y, th) = rig.truth;
    assert!(x.hypot(y) > 1.0, "it went somewhere: {x} {y}");
    assert!((f64::from(p.position.x) - x).abs() < 5e-3, "{p:?} vs {x}");
    assert!((f64::from(p.position.y) - y).abs() < 5e-3, "{p:?} vs {y}");
    let dth = (f64::from(p.theta) - th + std::f64::consts::PI)
        .rem_euclid(2.0 * std::f64::consts::PI)
        - std::f64::consts::PI;
    assert!(dth.abs() < 5e-3, "{} vs {th}", p.theta);
}

#[test]
fn slip_makes_odometry_overestimate_and_is_deterministic() {
    let cfg = SimBaseConfig {
        slip: 0.2,
        seed: 42,
        ..Default::default()
    };
    let run = || {
        let mut rig = Rig::new(cfg);
        rig.bring_up();
        for _ in 0..200 {
            rig.cycle(Some(BodyVelocity::new(0.5, 0.0, 0.0)));
        }
        rig
    };
    let a = run();
    let b = run();
    assert_eq!(a.truth, b.truth);
    assert_eq!(a.base.odometry().pose, b.base.odometry().pose);
    let true_x = a.truth.0;
    let odo_x = f64::from(a.base.odometry().pose.position.x);
    // Mean grip 0.9: the truth is about 10 % short of the odometry.
    assert!(
        true_x < 0.95 * odo_x && true_x > 0.85 * odo_x,
        "{true_x} vs {odo_x}"
    );
}

#[test]
fn i2t_injection_is_handled_end_to_end() {
    let mut rig = Rig::new(SimBaseConfig::default());
    rig.bring_up();
    let v = BodyVelocity::new(0.2, 0.0, 0.0);
    for _ in 0..30 {
        rig.cycle(Some(v));
    }
    rig.sim.inject_fault(Wheel::BackLeft, BIT_I2T);
    rig.cycle(Some(v));
    assert_eq!(
        rig.base.state(),
        BaseState::Fault(BaseFault::I2tExceeded {
            wheel: Wheel::BackLeft
        })
    );
    // Cool-down 1 s, then SAP 29 clears it and the base drives again.
    for _ in 0..120 {
        rig.cycle(Some(v));
    }
    assert_eq!(rig.base.state(), BaseState::Ready);
    assert_eq!(rig.base.faults().i2t_clears, 1);
    assert_eq!(
        rig.sim.wheel_status(Wheel::BackLeft).flags.bits() & BIT_I2T,
        0
    );
    assert!((rig.sim.body_velocity().0 - 0.2).abs() < 5e-4);
}

#[test]
fn firmware_148_commutates_with_mode_7_and_a_mismatch_faults() {
    let mut rig = Rig::new(SimBaseConfig {
        firmware: FirmwareVersion {
            controller_type: 174,
            version: 148,
        },
        ..Default::default()
    });
    rig.cycle(None);
    rig.cycle(None);
    // Mode 7 (initialise) on every wheel, not the 100 rpm drive.
    for i in Wheel::ALL {
        assert_eq!(rig.sim.wheel_command(i).0, ControllerMode::Initialize);
    }
    rig.bring_up();
    assert_eq!(rig.sim.wheel_status(Wheel::FrontLeft).position_ticks, 0);

    let mut odd = Rig::new(SimBaseConfig {
        firmware: FirmwareVersion {
            controller_type: 1610,
            version: 200,
        },
        ..Default::default()
    });
    odd.cycle(Some(BodyVelocity::new(0.3, 0.0, 0.0)));
    odd.cycle(Some(BodyVelocity::new(0.3, 0.0, 0.0)));
    assert!(matches!(
        odd.base.state(),
        BaseState::Fault(BaseFault::FirmwareMismatch {
            controller_type: 1610,
            ..
        })
    ));
    assert_eq!(
        odd.sim.wheel_command(Wheel::FrontLeft),
        (ControllerMode::MotorStop, 0)
    );
}

#[test]
fn tmcl_answers() {
    let mut sim = SimBase::new(SimBaseConfig::default());
    let fw = sim
        .mailbox(Wheel::FrontLeft, &[0, 136, 0, 0, 0, 0, 0, 0])
        .unwrap();
    assert_eq!(&fw, b"1632V200");
    // GGP 90 → 100 ms; SGP 90 = 300; GGP 90 → 300 (big-endian values).
    let r = sim
        .mailbox(Wheel::FrontRight, &[0, 10, 90, 0, 0, 0, 0, 0])
        .unwrap();
    assert_eq!(r, [2, 1, 100, 10, 0, 0, 0, 100]);
    let r = sim
        .mailbox(Wheel::FrontRight, &[0, 9, 90, 0, 0, 0, 0x01, 0x2C])
        .unwrap();
    assert_eq!(r[2], 100);
    let r = sim
        .mailbox(Wheel::BackRight, &[0, 10, 90, 0, 0, 0, 0, 0])
        .unwrap();
    assert_eq!(&r[4..], &[0, 0, 0x01, 0x2C]);
    // 0.25 s without exchange no longer trips with a 300 ms timeout.
    sim.advance(0.25);
    assert_eq!(
        sim.wheel_status(Wheel::FrontLeft).flags.bits() & BIT_TIMEOUT,
        0
    );
    sim.advance(0.1);
    assert!(sim.wheel_status(Wheel::FrontLeft).flags.bits() & BIT_TIMEOUT != 0);
    // GAP 156 = the flags; SAP 158 clears bit 16.
    let r = sim
        .mailbox(Wheel::FrontLeft, &[0, 6, 156, 0, 0, 0, 0, 0])
        .unwrap();
    assert_eq!(
        u32::from_be_bytes([r[4], r[5], r[6], r[7]]) & BIT_TIMEOUT,
        BIT_TIMEOUT
    );
    let r = sim
        .mailbox(Wheel::FrontLeft, &[0, 5, 158, 0, 0, 0, 0, 1])
        .unwrap();
    assert_eq!(r[2..4], [100, 5]);
    assert_eq!(
        sim.wheel_status(Wheel::FrontLeft).flags.bits() & BIT_TIMEOUT,
        0
    );
    // Unknown opcode → 2, unknown parameter → 3, read-only → 8, unmodelled MVP → 6.
    assert_eq!(
        sim.mailbox(Wheel::FrontLeft, &[0, 99, 0, 0, 0, 0, 0, 0])
            .unwrap()[2],
        2
    );
    assert_eq!(
        sim.mailbox(Wheel::FrontLeft, &[0, 6, 200, 0, 0, 0, 0, 0])
            .unwrap()[2],
        3
    );
    assert_eq!(
        sim.mailbox(Wheel::FrontLeft, &[0, 5, 156, 0, 0, 0, 0, 0])
            .unwrap()[2],
        8
    );
    assert_eq!(
        sim.mailbox(Wheel::FrontLeft, &[0, 4, 0, 0, 0, 0, 0, 0])
            .unwrap()[2],
        6
    );
}

#[test]
fn velocity_mode_ramps_and_counts_ticks() {
    let mut sim = SimBase::new(SimBaseConfig {
        start_initialised: true,
        ..Default::default()
    });
    // 1000 rpm on FR only: ramp 10 000 rpm/s reaches it in 0.1 s.
    let mut cmds = [[0, 0, 0, 0, 2]; 4];
    cmds[1] = [0xE8, 0x03, 0, 0, 2];
    let mut st = [[0u8; STATUS_LEN]; 4];
    sim.exchange(&cmds, &mut st).unwrap();
    sim.advance(0.05);
    sim.exchange(&cmds, &mut st).unwrap();
    assert_eq!(
        i32::from_le_bytes([st[1][8], st[1][9], st[1][10], st[1][11]]),
        500
    );
    for _ in 0..95 {
        sim.advance(0.01);
        sim.exchange(&cmds, &mut st).unwrap();
    }
    // 1 s total: 0.1 s ramp (avg 500 rpm) + 0.9 s at 1000 rpm = 15.833 rev = 63 333 ticks.
    let ticks = i32::from_le_bytes([st[1][0], st[1][1], st[1][2], st[1][3]]);
    assert!((ticks - 63_333).abs() <= 1, "{ticks}");
    assert_eq!(
        i32::from_le_bytes([st[1][8], st[1][9], st[1][10], st[1][11]]),
        1000
    );
    assert_eq!(
        i32::from_le_bytes([st[0][0], st[0][1], st[0][2], st[0][3]]),
        0
    );
    let w = sim.wheel_speeds_rad_s();
    assert!((w[1] - 1000.0 / (9405.0 / 364.0) * 2.0 * std::f64::consts::PI / 60.0).abs() < 1e-9);
}
