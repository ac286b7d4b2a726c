//! The last check before a command reaches the wheels: never move into a known obstacle.
//!
//! The youBot's rectangular footprint (plus a margin) is swept along the commanded translation over
//! its stopping distance (`v²/2a` plus one scan period of travel, as the map is only as fresh as the
//! last scan), and turned through its stopping angle for the commanded rotation. If an occupied
//! cell of the map lies in either sweep, that part of the command is scaled down until it is clear,
//! down to a stop. Cells already inside the footprint (a map artefact, or an obstacle that moved)
//! do not freeze the robot: only motion that brings new cells inside is refused.

use super::NavConfig;
use crate::drivers::base::BodyVelocity;
use crate::geometry::{body_circumradius_m, Point2, Pose2, BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M};
use crate::map::ClearanceGrid;

/// Time the robot keeps moving on a command before the next scan can stop it, seconds.
const REACTION_S: f32 = 0.1;
/// Most obstacle cells considered around the robot.
const MAX_NEAR: usize = 4096;
const SCALES: [f32; 6] = [1.0, 0.7, 0.5, 0.3, 0.15, 0.0];

/// Returns `v` scaled down as far as needed for its stopping sweep to stay clear of the map's
/// obstacles (see the module docs).
pub fn make_safe<const W: usize, const H: usize>(
    grid: &ClearanceGrid<W, H>,
    pose: &Pose2,
    v: BodyVelocity,
    config: &NavConfig,
) -> BodyVelocity {
    let speed = Point2::new(v.vx_m_s, v.vy_m_s).norm();
    let reach = body_circumradius_m()
        + config.safety_margin_m
        + stopping_distance(speed, config)
        + 2.0 * grid.fine_resolution_m();
    let mut near: heapless::Vec<Point2, MAX_NEAR> = heapless::Vec::new();
    collect_near(grid, pose, reach, &mut near);
    if near.is_empty() {
        return v;
    }
    let half_l = BODY_HALF_LENGTH_M + config.safety_margin_m + grid.fine_resolution_m() * 0.5;
    let half_w = BODY_HALF_WIDTH_M + config.safety_margin_m + grid.fine_resolution_m() * 0.5;
    let mut out = v;
    for &s in SCALES.iter() {
        let sp = speed * s;
        let d = stopping_distance(sp, config);
        let dir = if speed > 0.0 {
            Point2::new(v.vx_m_s / speed, v.vy_m_s / speed)
        } else {
            Point2::default()
        };
        if sp == 0.0 || near.iter().all(|&p| !sweep_hits(p, dir, d, half_l, half_w)) {
            out.vx_m_s = v.vx_m_s * s;
            out.vy_m_s = v.vy_m_s * s;
            break;
        }
    }
    for &s in SCALES.iter() {
        let w = v.omega_rad_s * s;
        let angle = w * w / (2.0 * config.max_alpha_rad_s2) + w.abs() * REACTION_S;
        if w == 0.0
            || near
                .iter()
                .all(|&p| !turn_hits(p, angle.copysign(w), half_l, half_w))
        {
            out.omega_rad_s = w;
            break;
        }
    }
    out
}

/// Distance covered from speed `v` (m/s) until standstill, including the reaction time, metres.
pub fn stopping_distance(v: f32, config: &NavConfig) -> f32 {
    v * v / (2.0 * config.max_accel_m_s2) + v * REACTION_S
}

fn collect_near<const W: usize, const H: usize, const N: usize>(
    grid: &ClearanceGrid<W, H>,
    pose: &Pose2,
    reach: f32,
    out: &mut heapless::Vec<Point2, N>,
) {
    // Nothing within the clearance: nothing to collect (clearance is exact up to its cap).
    if grid.clearance_at(pose.position) > reach {
        return;
    }
    let mut full = false;
    grid.for_each_obstacle_near(pose.position, reach, |centre| {
        let p = pose.inverse_transform(centre);
        if !full && p.norm() <= reach && out.push(p).is_err() {
            full = true;
        }
    });
}

fn inside(p: Point2, half_l: f32, half_w: f32) -> bool {
    p.x.abs() <= half_l && p.y.abs() <= half_w
}

/// True if robot-frame point `p` enters the footprint while it translates `d` metres along `dir`.
fn sweep_hits(p: Point2, dir: Point2, d: f32, half_l: f32, half_w: f32) -> bool {
    if inside(p, half_l, half_w) {
        return false;
    }
    let (mut t0, mut t1) = (0.0f32, d);
    for (pc, uc, h) in [(p.x, dir.x, half_l), (p.y, dir.y, half_w)] {
        if uc.abs() < 1e-6 {
            if pc.abs() > h {
                return false;
            }
        } else {
            let (a, b) = ((pc - h) / uc, (pc + h) / uc);
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            t0 = t0.max(lo);
            t1 = t1.min(hi);
        }
    }
    t0 <= t1
}

/// True if robot-frame point `p` enters the footprint while it turns by `angle` radians.
fn turn_hits(p: Point2, angle: f32, half_l: f32, half_w: f32) -> bool {
    if inside(p, half_l, half_w) {
        return false;
    }
    let steps = ((angle.abs() / 0.02) as usize).clamp(1, 64);
    (1..=steps).any(|i| {
        let phi = angle * i as f32 / steps as f32;
        inside(p.rotated(-phi), half_l, half_w)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_finds_points_ahead_and_ignores_points_behind() {
        let fwd = Point2::new(1.0, 0.0);
        assert!(sweep_hits(Point2::new(0.4, 0.0), fwd, 0.2, 0.29, 0.19));
        assert!(!sweep_hits(Point2::new(0.4, 0.0), fwd, 0.05, 0.29, 0.19));
        assert!(!sweep_hits(Point2::new(-0.4, 0.0), fwd, 1.0, 0.29, 0.19));
        assert!(!sweep_hits(Point2::new(0.4, 0.25), fwd, 1.0, 0.29, 0.19));
        let left = Point2::new(0.0, 1.0);
        assert!(sweep_hits(Point2::new(0.1, 0.3), left, 0.2, 0.29, 0.19));
    }

    #[test]
    fn turning_sweeps_the_corners() {
        // A point beside the left flank, near the front, is swept by a counter-clockwise turn only.
        assert!(turn_hits(Point2::new(0.2, 0.22), 0.3, 0.29, 0.19));
        assert!(!turn_hits(Point2::new(0.2, 0.22), -0.3, 0.29, 0.19));
        assert!(!turn_hits(Point2::new(0.0, 0.5), 0.3, 0.29, 0.19));
    }
}
