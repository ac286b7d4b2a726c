//! Figures of merit for the firmware's estimator and map, measured against the simulated truth.
//!
//! The firmware's world frame is the one its estimator set up from the first GP9 fixes, so it is
//! offset from the true world by the GPS error at the start (and turned by the heading error at
//! the start). Both figures leave that offset out:
//! - **Pose error**: at every control cycle with an estimate, the estimate's motion since the
//!   first estimate `est0` is carried into the true frame by the rigid transform that takes
//!   `est0` onto the true pose at that cycle, `true0` ([`FrameOffset`]), and compared with the
//!   true pose: position error (m) = |T(est.xy) − true.xy|, heading error (°) =
//!   |wrap((est.θ − est0.θ) − (true.θ − true0.θ))|.
//! - **Map quality**: the share of the firmware's occupied cells whose centre, carried into the
//!   true frame by the same transform, lies within [`MAP_SURFACE_TOLERANCE_M`] of a true obstacle
//!   surface ([`World::surface_distance`]).
//!
//! The same transform says where the firmware is really heading: the given goal, taken as
//! firmware-frame coordinates (the firmware aims at those numbers in its own frame), carried into
//! the true frame is the **GPS goal** ([`gps_goal`]). A firmware frame offset by +d from the truth
//! puts the GPS goal at goal − d.

use crate::world::{Pose, World};
use rota_firmware::geometry::Pose2;
use std::f64::consts::PI;

/// How close (m) to a true obstacle surface an occupied map cell's centre must lie to count as
/// correct in [`map_quality`].
pub const MAP_SURFACE_TOLERANCE_M: f64 = 0.03;

/// The rigid transform from the firmware's frame to the true world frame fixed at the first
/// cycle with an estimate: rotate by `true0.θ − est0.θ` about `est0`, then translate `est0`
/// onto `true0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameOffset {
    /// The first estimate, firmware frame (m, m, rad).
    pub est0: Pose,
    /// The true pose at the same cycle, world frame (m, m, rad).
    pub true0: Pose,
}

impl FrameOffset {
    /// Rotation from the firmware frame to the true frame, radians.
    pub fn rotation_rad(&self) -> f64 {
        wrap(self.true0.theta - self.est0.theta)
    }

    /// A firmware-frame point (m) in the true frame (m).
    pub fn to_true(&self, x: f64, y: f64) -> (f64, f64) {
        let (s, c) = self.rotation_rad().sin_cos();
        let (dx, dy) = (x - self.est0.x, y - self.est0.y);
        (
            self.true0.x + c * dx - s * dy,
            self.true0.y + s * dx + c * dy,
        )
    }

    /// A true-frame point (m) in the firmware frame (m): the inverse of [`Self::to_true`].
    pub fn to_firmware(&self, x: f64, y: f64) -> (f64, f64) {
        let (s, c) = self.rotation_rad().sin_cos();
        let (dx, dy) = (x - self.true0.x, y - self.true0.y);
        (self.est0.x + c * dx + s * dy, self.est0.y - s * dx + c * dy)
    }

    /// How far the firmware frame's origin of motion, `est0`, lies from `true0`, metres.
    pub fn shift_m(&self) -> f64 {
        (self.est0.x - self.true0.x).hypot(self.est0.y - self.true0.y)
    }

    /// A firmware-frame pose in the true frame (heading turned by [`Self::rotation_rad`]).
    pub fn pose_to_true(&self, p: Pose) -> Pose {
        let (x, y) = self.to_true(p.x, p.y);
        Pose {
            x,
            y,
            theta: wrap(p.theta + self.rotation_rad()),
        }
    }
}

/// Where the firmware is really heading: the given goal (m), which the firmware aims at as
/// coordinates of its own frame, carried into the true frame by `offset` (m, true world frame).
pub fn gps_goal(offset: FrameOffset, goal: (f64, f64)) -> (f64, f64) {
    offset.to_true(goal.0, goal.1)
}

/// The firmware's `Pose2` (f32) as a world [`Pose`] (f64), same units.
pub fn pose_from_firmware(p: Pose2) -> Pose {
    Pose {
        x: p.position.x as f64,
        y: p.position.y as f64,
        theta: p.theta as f64,
    }
}

/// Collects the estimator's error over a mission (module docs).
#[derive(Debug, Clone, Default)]
pub struct PoseErrorTracker {
    offset: Option<FrameOffset>,
    position_m: Vec<f32>,
    heading_deg: Vec<f32>,
}

impl PoseErrorTracker {
    /// An empty tracker.
    pub fn new() -> Self {
        Self::default()
    }

    /// One control cycle: the firmware's estimate (if any) and the true pose.
    pub fn observe(&mut self, estimate: Option<Pose2>, truth: Pose) {
        let Some(est) = estimate.map(pose_from_firmware) else {
            return;
        };
        let offset = *self.offset.get_or_insert(FrameOffset {
            est0: est,
            true0: truth,
        });
        let (px, py) = offset.to_true(est.x, est.y);
        self.position_m
            .push((px - truth.x).hypot(py - truth.y) as f32);
        let dh = wrap((est.theta - offset.est0.theta) - (truth.theta - offset.true0.theta));
        self.heading_deg.push(dh.abs().to_degrees() as f32);
    }

    /// The newest cycle's position error (m) and heading error (degrees), if there was one.
    pub fn latest(&self) -> Option<(f32, f32)> {
        Some((*self.position_m.last()?, *self.heading_deg.last()?))
    }

    /// The frame offset, once there was an estimate.
    pub fn offset(&self) -> Option<FrameOffset> {
        self.offset
    }

    /// Largest position error, metres; `None` without an estimate.
    pub fn position_max_m(&self) -> Option<f64> {
        max(&self.position_m)
    }

    /// 95th percentile of the position error over cycles, metres.
    pub fn position_p95_m(&self) -> Option<f64> {
        p95(&self.position_m)
    }

    /// Largest heading error, degrees.
    pub fn heading_max_deg(&self) -> Option<f64> {
        max(&self.heading_deg)
    }

    /// 95th percentile of the heading error over cycles, degrees.
    pub fn heading_p95_deg(&self) -> Option<f64> {
        p95(&self.heading_deg)
    }
}

fn max(v: &[f32]) -> Option<f64> {
    v.iter().copied().reduce(f32::max).map(f64::from)
}

fn p95(v: &[f32]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_unstable_by(f32::total_cmp);
    let idx = ((0.95 * (s.len() - 1) as f64).round() as usize).min(s.len() - 1);
    Some(f64::from(s[idx]))
}

/// Share (0..=1) of the firmware-frame map points (cell centres, m) that lie, once carried into
/// the true frame by `offset`, within [`MAP_SURFACE_TOLERANCE_M`] of a true obstacle surface;
/// `None` for an empty map.
pub fn map_quality(world: &World, offset: FrameOffset, points: &[(f64, f64)]) -> Option<f64> {
    if points.is_empty() {
        return None;
    }
    let good = points
        .iter()
        .filter(|&&(x, y)| {
            let (tx, ty) = offset.to_true(x, y);
            world.surface_distance(tx, ty, 1.0) <= MAP_SURFACE_TOLERANCE_M
        })
        .count();
    Some(good as f64 / points.len() as f64)
}

fn wrap(a: f64) -> f64 {
    let a = a.rem_euclid(2.0 * PI);
    if a > PI {
        a - 2.0 * PI
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{WorldFormat, WorldOptions};

    fn pose(x: f64, y: f64, theta: f64) -> Pose {
        Pose { x, y, theta }
    }

    #[test]
    fn frame_offset_maps_est0_onto_true0_and_rotates_about_it() {
        let f = FrameOffset {
            est0: pose(1.0, 2.0, 0.0),
            true0: pose(-3.0, 0.5, PI / 2.0),
        };
        let (x, y) = f.to_true(1.0, 2.0);
        assert!((x + 3.0).abs() < 1e-12 && (y - 0.5).abs() < 1e-12);
        // One metre ahead of est0 (east) is one metre north of true0.
        let (x, y) = f.to_true(2.0, 2.0);
        assert!(
            (x + 3.0).abs() < 1e-12 && (y - 1.5).abs() < 1e-12,
            "{x} {y}"
        );
        let p = f.pose_to_true(pose(2.0, 2.0, 0.25));
        assert!((p.theta - (PI / 2.0 + 0.25)).abs() < 1e-12);
        // to_firmware undoes to_true.
        for (x, y) in [(1.0, 2.0), (2.0, 2.0), (-7.5, 3.25)] {
            let (tx, ty) = f.to_true(x, y);
            let (bx, by) = f.to_firmware(tx, ty);
            assert!((bx - x).abs() < 1e-12 && (by - y).abs() < 1e-12, "{x} {y}");
        }
        assert!((f.shift_m() - 4.0f64.hypot(1.5)).abs() < 1e-12);
    }

    #[test]
    fn gps_goal_is_the_goal_minus_the_frame_offset_turned_about_the_start() {
        // The firmware's frame is +(2, -1) m off the truth, not turned: the GPS goal is the goal
        // minus (2, -1).
        let d = (2.0, -1.0);
        let truth = pose(0.5, 0.25, 0.3);
        let f = FrameOffset {
            est0: pose(truth.x + d.0, truth.y + d.1, truth.theta),
            true0: truth,
        };
        let (x, y) = gps_goal(f, (4.0, 3.0));
        assert!(
            (x - 2.0).abs() < 1e-12 && (y - 4.0).abs() < 1e-12,
            "{x} {y}"
        );
        // Also turned: the firmware's heading reads 90 degrees less than the truth, so its frame
        // is turned -90 degrees against the true one. The goal 3 m east of est0 in the firmware
        // frame is 3 m north of true0 in the true frame.
        let f = FrameOffset {
            est0: pose(truth.x + d.0, truth.y + d.1, truth.theta - PI / 2.0),
            true0: truth,
        };
        let (x, y) = gps_goal(f, (truth.x + d.0 + 3.0, truth.y + d.1));
        assert!(
            (x - truth.x).abs() < 1e-12 && (y - (truth.y + 3.0)).abs() < 1e-12,
            "{x} {y}"
        );
        // Small turn: goal − d, then turned by the rotation about the true start.
        let a = 5f64.to_radians();
        let f = FrameOffset {
            est0: pose(truth.x + d.0, truth.y + d.1, truth.theta - a),
            true0: truth,
        };
        let goal = (6.0, -2.0);
        let (x, y) = gps_goal(f, goal);
        let (rx, ry) = (goal.0 - d.0 - truth.x, goal.1 - d.1 - truth.y);
        let (s, c) = a.sin_cos();
        let want = (truth.x + c * rx - s * ry, truth.y + s * rx + c * ry);
        assert!(
            (x - want.0).abs() < 1e-12 && (y - want.1).abs() < 1e-12,
            "{x} {y} {want:?}"
        );
    }

    #[test]
    fn tracker_leaves_the_start_offset_out() {
        let mut t = PoseErrorTracker::new();
        assert_eq!(t.position_max_m(), None);
        t.observe(None, pose(0.0, 0.0, 0.0));
        // Estimate 2 m and 3 degrees off at the start, then tracks the truth's motion exactly.
        let bias = 3f64.to_radians();
        for k in 0..=10 {
            let d = k as f64 * 0.1;
            let truth = pose(d, 0.0, 0.1 * d);
            let (s, c) = (-bias).sin_cos();
            let est = Pose2::new(
                (2.0 + c * d) as f32,
                (s * d) as f32,
                (0.1 * d - bias) as f32,
            );
            t.observe(Some(est), truth);
        }
        assert!(
            t.position_max_m().unwrap() < 1e-5,
            "{:?}",
            t.position_max_m()
        );
        assert!(t.heading_max_deg().unwrap() < 1e-3);
        // Now the estimate slips 0.5 m east and 10 degrees.
        t.observe(
            Some(Pose2::new(
                3.5,
                0.0,
                (1.0f64 - bias + 10f64.to_radians()) as f32,
            )),
            pose(1.0, 0.0, 1.0),
        );
        let e = t.position_max_m().unwrap();
        // (3.5 - 2) rotated by +3 degrees against (1, 0).
        let (s, c) = bias.sin_cos();
        let want = (1.5 * c - 1.0).hypot(1.5 * s);
        assert!((e - want).abs() < 1e-5, "{e} {want}");
        assert!((t.heading_max_deg().unwrap() - 10.0).abs() < 1e-3);
        assert!(t.position_p95_m().unwrap() <= e);
    }

    #[test]
    fn map_quality_counts_points_near_surfaces_in_the_true_frame() {
        let w = World::parse(
            "bounds = [-5.0, -5.0, 5.0, 5.0]\n[[box]]\ncentre = [0.0, 0.0]\nsize = [1.0, 1.0]\n\
             [[cylinder]]\ncentre = [3.0, 3.0]\nradius = 0.5\n",
            WorldFormat::Scene,
            &WorldOptions::default(),
        )
        .unwrap();
        // The firmware's frame is 1 m west of the truth.
        let f = FrameOffset {
            est0: pose(-1.0, 0.0, 0.0),
            true0: pose(0.0, 0.0, 0.0),
        };
        let pts = [
            (-0.5, 0.0), // true (0.5, 0): the box's east face
            (1.0, 3.0),  // true (2.0, 3.0): 0.5 m from the cylinder
            (-6.0, 2.0), // true (-5.0, 2.0): the west bounds wall
            (1.52, 3.0), // true (2.52, 3.0): 2 cm outside the cylinder
        ];
        let q = map_quality(&w, f, &pts).unwrap();
        assert!((q - 0.75).abs() < 1e-12, "{q}");
        assert_eq!(map_quality(&w, f, &[]), None);
    }
}
