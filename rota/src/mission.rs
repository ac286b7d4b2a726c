//! The control loop on the robot: the firmware's `Controller::poll` every cycle against real
//! ports and a base link, until the mission ends, a fault lasts too long, or a signal arrives.
//!
//! Exit status (docs/interfaces.md contract, see the README): 0 reached; 3 impossible and back at the
//! start; 5 near the goal; 6 stuck; 4 stopped by a lasting fault; 130 interrupted; 1 a device
//! missing or silent at start-up.

use crate::config::Config;
use crate::hostio::PortIo;
use log::{debug, info, warn};
use rota_firmware::controller::{Controller, ControllerConfig, FaultReason, Goal, Maps, Phase};
use rota_firmware::drivers::base::{BaseLink, BaseState, STATUS_LEN, WHEELS};
use rota_firmware::estimate::EstimatorConfig;
use rota_firmware::map::{ClearanceGrid, OccupancyGrid};
use rota_firmware::nav::NavMode;
use rota_firmware::plan::clearway::{ClearwayConfig, ClearwayPlanner};
use rota_firmware::plan::thesis::{ThesisConfig, ThesisPlanner};
use rota_firmware::plan::{Planner, PlannerKind};
use rota_firmware::time::Instant;
use rota_protocol::youbot::{ControllerMode, WheelCommandRepr};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// A start-up or run failure: exit status and a one-line message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Fail(pub u8, pub String);

/// What the mission needs to know besides the configuration.
#[derive(Debug, Clone)]
pub struct Mission {
    /// URG device path (for messages).
    pub urg_name: String,
    /// GP9 device path (for messages).
    pub gp9_name: String,
    /// Where to go.
    pub goal: Goal,
    /// Which planner.
    pub planner: PlannerKind,
}

/// The three links.
pub struct Io<S, B> {
    /// The URG's serial port.
    pub urg: PortIo<S>,
    /// The GP9's serial port.
    pub gp9: PortIo<S>,
    /// The base.
    pub base: B,
}

/// Runs the mission; returns the exit status.
pub fn run<S, B>(
    m: &Mission,
    config: &Config,
    io: &mut Io<S, B>,
    stop: &AtomicBool,
) -> Result<u8, Fail>
where
    S: std::io::Read + std::io::Write,
    B: BaseLink,
{
    let grid = config.grid();
    let mut maps = Box::new(Maps {
        grid: OccupancyGrid::new(grid),
        clearance: ClearanceGrid::new(),
    });
    maps.reset(grid);
    match m.planner {
        PlannerKind::Clearway => {
            let mut p = Box::new(ClearwayPlanner::new(clearway_config(config)));
            drive(m, config, io, stop, &mut maps, &mut *p, NavMode::Omni)
        }
        PlannerKind::Thesis => {
            let mut p = Box::new(ThesisPlanner::new(ThesisConfig::default()));
            drive(m, config, io, stop, &mut maps, &mut *p, NavMode::Thesis)
        }
    }
}

/// Clearway's parameters on this robot: the firmware's defaults, with the goal only as exact as
/// the GP9 that sets the map's frame ([`Config::goal_uncertainty_m`],
/// [`Config::goal_search_radius_m`]).
pub fn clearway_config(config: &Config) -> ClearwayConfig {
    ClearwayConfig {
        goal_uncertainty_m: config.goal_uncertainty_m as f32,
        goal_search_radius_m: config.goal_search_radius_m as f32,
        ..ClearwayConfig::default()
    }
}

/// The pose filter's parameters on this robot: the firmware's defaults, with the wheel odometry
/// calibrated for this floor ([`Config::odometry_scale`]).
pub fn estimator_config(config: &Config) -> EstimatorConfig {
    EstimatorConfig {
        odometry_scale: config.odometry_scale as f32,
        ..EstimatorConfig::default()
    }
}

fn drive<S, B, P>(
    m: &Mission,
    config: &Config,
    io: &mut Io<S, B>,
    stop: &AtomicBool,
    maps: &mut Maps,
    planner: &mut P,
    nav_mode: NavMode,
) -> Result<u8, Fail>
where
    S: std::io::Read + std::io::Write,
    B: BaseLink,
    P: Planner,
{
    let mut cc = ControllerConfig {
        nav_mode,
        ..Default::default()
    };
    if let Some(v) = config.max_speed_m_s {
        cc.nav.max_speed_m_s = v as f32;
    }
    cc.estimator = estimator_config(config);
    let mut controller = Controller::new(cc, maps, planner, m.goal);
    let clock = std::time::Instant::now();
    let cycle = config.cycle();
    let mut fault_since: Option<std::time::Instant> = None;
    let mut last_phase = None;
    let mut next = clock;
    let mut next_status = config.status_interval().map(|d| clock + d);
    let code = loop {
        if stop.load(Ordering::Relaxed) {
            info!("interrupted");
            break 130;
        }
        let now = Instant::from_micros(clock.elapsed().as_micros() as u64);
        let t0 = std::time::Instant::now();
        let report = controller.poll(now, &mut io.urg, &mut io.gp9, &mut io.base);
        if t0.elapsed() > Duration::from_millis(30) {
            debug!(
                "slow cycle: {} ms (scan processed: {})",
                t0.elapsed().as_millis(),
                report.scan_processed
            );
        }
        // Output leaves now, not when a driver happens to flush; a failing port shows up in
        // the drivers' own fault handling on the next read.
        let _ = io.urg.pump();
        let _ = io.gp9.pump();
        if last_phase != Some(report.phase) {
            last_phase = Some(report.phase);
            let at = report
                .pose
                .map(|p| format!(" at ({:.2}, {:.2})", p.position.x, p.position.y))
                .unwrap_or_default();
            info!(
                "{:.2} s: {:?}{at}",
                clock.elapsed().as_secs_f64(),
                report.phase
            );
            debug!(
                "urg {:?} {:?}; gp9 {:?} {:?}; base {:?}",
                controller.urg().state(),
                controller.urg().faults(),
                controller.gp9().state(),
                controller.gp9().faults(),
                controller.base().state()
            );
        }
        if let Some(at) = next_status.filter(|t| std::time::Instant::now() >= *t) {
            next_status = config.status_interval().map(|d| at + d);
            info!("{}", status_line(&controller, &report, clock.elapsed()));
        }
        // A permanent base fault (wrong firmware, commutation failed) does not clear by
        // itself: say so at once rather than after fault_exit_s.
        if let BaseState::Fault(f) = controller.base().state() {
            if !f.is_transient() {
                stop_wheels(&mut io.base);
                let started = controller.mission().is_some();
                return Err(Fail(if started { 4 } else { 1 }, format!("base: {f:?}")));
            }
        }
        match report.phase {
            Phase::Arrived => break 0,
            Phase::BackAtStart => break 3,
            Phase::NearGoal => break 5,
            Phase::Stuck => break 6,
            Phase::Starting if clock.elapsed() > config.start_timeout() => {
                stop_wheels(&mut io.base);
                return Err(Fail(1, silent_device(m, &controller, now)));
            }
            Phase::Fault(reason) => {
                let since = *fault_since.get_or_insert_with(std::time::Instant::now);
                if since.elapsed() > config.fault_exit() {
                    let what = match reason {
                        FaultReason::NoScan => format!("no laser scan from {}", m.urg_name),
                        FaultReason::StalePose => {
                            format!("no usable GP9 fix from {}", m.gp9_name)
                        }
                        FaultReason::Odometry => {
                            "no usable wheel odometry from the base".to_string()
                        }
                        FaultReason::Base => {
                            format!("base fault {:?}", controller.base().state())
                        }
                    };
                    warn!(
                        "stopped: {what} for more than {:.0} s",
                        config.fault_exit().as_secs_f64()
                    );
                    break 4;
                }
            }
            _ => {}
        }
        if !matches!(report.phase, Phase::Fault(_)) {
            fault_since = None;
        }
        next += cycle;
        match next.checked_duration_since(std::time::Instant::now()) {
            Some(wait) => std::thread::sleep(wait),
            // Behind (a long planning step): do not try to catch up with a burst of cycles.
            None => next = std::time::Instant::now(),
        }
    };
    stop_wheels(&mut io.base);
    Ok(code)
}

/// The once-a-second line: time, phase, pose, commanded speed, scans, rejects.
fn status_line<P: Planner>(
    c: &Controller<'_, P>,
    r: &rota_firmware::controller::Report,
    elapsed: Duration,
) -> String {
    let pose = r
        .pose
        .map(|p| {
            format!(
                "({:.2}, {:.2}, {:.0}°)",
                p.position.x,
                p.position.y,
                p.theta.to_degrees()
            )
        })
        .unwrap_or_else(|| "(no pose)".into());
    let v = r.command;
    format!(
        "{:.1} s {:?} pose {pose} cmd ({:.2}, {:.2}) m/s {:.2} rad/s, {} scans, base {:?}",
        elapsed.as_secs_f64(),
        r.phase,
        v.vx_m_s,
        v.vy_m_s,
        v.omega_rad_s,
        c.scans(),
        c.base().state()
    )
}

/// Says which device kept the controller from starting.
fn silent_device<P: Planner>(m: &Mission, c: &Controller<'_, P>, now: Instant) -> String {
    if c.scans() == 0 {
        format!(
            "no scan from the URG on {} (is it connected and on?)",
            m.urg_name
        )
    } else if c.gp9().fix(now).is_none() {
        format!(
            "no position from the GP9 on {} (silent, or no GPS lock)",
            m.gp9_name
        )
    } else if c.gp9().home().is_none() && matches!(m.goal, Goal::LatLon(_)) {
        format!("the GP9 on {} did not report its home position", m.gp9_name)
    } else {
        format!("the base did not become ready: {:?}", c.base().state())
    }
}

/// Velocity 0 on every wheel for a few cycles, so the controllers hold still (docs/youbot.md §1.3)
/// before the link goes quiet and their own timeout takes over.
pub fn stop_wheels<B: BaseLink>(base: &mut B) {
    let zero = WheelCommandRepr {
        setpoint: 0,
        mode: ControllerMode::Velocity,
    }
    .to_bytes();
    let commands = [zero; WHEELS];
    let mut statuses = [[0u8; STATUS_LEN]; WHEELS];
    for _ in 0..5 {
        let _ = base.exchange(&commands, &mut statuses);
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_robot_plans_with_the_goal_as_uncertain_as_its_gps() {
        // By default the GP9's 2.5 m CEP, twice: a goal the GPS frame puts in a wall or out of
        // reach is stood in for, not declared impossible at once.
        assert_eq!(clearway_config(&Config::default()).goal_uncertainty_m, 5.0);
        let exact = Config::parse("goal_uncertainty_m = 0\n").expect("valid");
        assert_eq!(clearway_config(&exact).goal_uncertainty_m, 0.0);
        let wide = Config::parse("goal_uncertainty_m = 7.5\n").expect("valid");
        assert_eq!(clearway_config(&wide).goal_uncertainty_m, 7.5);
        assert_eq!(
            clearway_config(&Config::default()).goal_search_radius_m,
            7.9
        );
        let far = Config::parse("goal_search_radius_m = 12\n").expect("valid");
        assert_eq!(clearway_config(&far).goal_search_radius_m, 12.0);
    }

    #[test]
    fn the_pose_filter_takes_the_odometry_calibration() {
        assert_eq!(estimator_config(&Config::default()).odometry_scale, 1.0);
        let slipping = Config::parse("odometry_scale = 0.985\n").expect("valid");
        assert_eq!(estimator_config(&slipping).odometry_scale, 0.985);
    }
}
