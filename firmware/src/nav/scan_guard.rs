//! The newest laser scan as a safety input that depends on neither the map nor the pose estimate
//! (the model is nav2's collision monitor).
//!
//! The map-based check in [`super::safety`] is only as right as the pose the map was built from:
//! under drift every obstacle moves in the map, and a check against the map then lets the robot
//! drive into the real thing. The scan's returns, in the robot frame, are where the obstacles are
//! *now*, whatever the estimate believes. They are kept from one scan to the next and moved by the
//! wheel odometry since the scan (short-term odometry is good to millimetres), so every control
//! cycle checks the commanded stopping sweep against them.
//!
//! Each return carries the clearance it needs: the URG-04LX's range error bound (±30 mm below 1 m,
//! ±3 % of the range beyond: `docs/devices.md`) plus [`EXTRA_MARGIN_M`], so a return measured
//! farther than it is cannot let the body reach the obstacle.
//!
//! A lone return that neither a neighbouring beam of the same scan nor any return of the previous
//! scan confirms (within [`CONFIRM_RADIUS_M`]) is a spurious short return (dust, a mixed pixel)
//! and is not held against the robot. A real obstacle is confirmed at once by its neighbouring
//! beams, or one scan (100 ms) later when it is so thin that one beam alone sees it.

use crate::geometry::{Point2, Pose2};
use crate::map::ScanRay;

/// Most returns kept (the URG-04LX's 682 measured steps).
pub const MAX_RETURNS: usize = 682;
/// Clearance kept from a return beyond its range error bound, metres.
pub const EXTRA_MARGIN_M: f32 = 0.005;
/// Distance within which another return confirms one, metres.
pub const CONFIRM_RADIUS_M: f32 = 0.05;
/// Beams either side whose returns may confirm one.
const CONFIRM_BEAMS: usize = 2;
/// Returns farther than this from the sensor are not kept (no stopping sweep reaches them),
/// metres.
const KEEP_RANGE_M: f32 = 2.5;

/// The URG-04LX's range error bound at `range_m`, metres: ±30 mm below 1 m, ±3 % beyond.
pub fn range_error_bound_m(range_m: f32) -> f32 {
    if range_m < 1.0 {
        0.03
    } else {
        0.03 * range_m
    }
}

/// One kept return: robot-frame position at the time of its scan, and the clearance it wants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardPoint {
    /// Robot-frame position when the scan was taken, metres.
    pub position: Point2,
    /// Clearance the body must keep from it, metres.
    pub want_m: f32,
}

/// The confirmed returns of the newest scan (see the module docs).
#[derive(Debug, Clone)]
pub struct ScanGuard {
    points: heapless::Vec<GuardPoint, MAX_RETURNS>,
    /// All returns of the newest scan, confirmed or not, robot frame at that scan (to confirm the
    /// next scan's).
    previous: heapless::Vec<Point2, MAX_RETURNS>,
    /// Odometry pose when the newest scan was taken.
    odometry_at_scan: Option<Pose2>,
}

impl Default for ScanGuard {
    fn default() -> Self {
        Self::new()
    }
}

impl ScanGuard {
    /// A guard with no scan yet (it then holds nothing against the robot: the controller does not
    /// move without a fresh scan).
    pub const fn new() -> Self {
        Self {
            points: heapless::Vec::new(),
            previous: heapless::Vec::new(),
            odometry_at_scan: None,
        }
    }

    /// Forgets the scans (after a fault: stale returns may not be trusted or held).
    pub fn clear(&mut self) {
        self.points.clear();
        self.previous.clear();
        self.odometry_at_scan = None;
    }

    /// Takes a new scan: `rays` in the scanner frame (the scanner sits at `mount` in the robot
    /// frame), taken at odometry pose `odometry`.
    pub fn update(&mut self, rays: impl Iterator<Item = ScanRay>, mount: &Pose2, odometry: Pose2) {
        // Returns of this scan in beam order, robot frame, with their range (None: no return).
        let mut now: heapless::Vec<Option<(Point2, f32)>, MAX_RETURNS> = heapless::Vec::new();
        for ray in rays {
            let entry = ray
                .range_m
                .filter(|r| r.is_finite() && *r > 0.0 && *r <= KEEP_RANGE_M)
                .map(|r| {
                    let local = Point2::new(
                        r * libm::cosf(ray.bearing_rad),
                        r * libm::sinf(ray.bearing_rad),
                    );
                    (mount.transform(local), r)
                });
            if now.push(entry).is_err() {
                break;
            }
        }
        // The previous scan's returns, moved into this scan's robot frame.
        let shift = match self.odometry_at_scan {
            Some(prev) => relative(&odometry, &prev),
            None => None,
        };
        self.points.clear();
        let r2 = CONFIRM_RADIUS_M * CONFIRM_RADIUS_M;
        for (i, entry) in now.iter().enumerate() {
            let Some((p, range)) = *entry else { continue };
            let lo = i.saturating_sub(CONFIRM_BEAMS);
            let hi = (i + CONFIRM_BEAMS).min(now.len().saturating_sub(1));
            let by_neighbour = (lo..=hi).any(|j| {
                j != i
                    && now[j].is_some_and(|(q, _)| {
                        let d = q - p;
                        d.dot(d) <= r2
                    })
            });
            let by_previous = !by_neighbour
                && shift.is_some_and(|s| {
                    self.previous.iter().any(|&q| {
                        let d = s.transform(q) - p;
                        d.dot(d) <= r2
                    })
                });
            if by_neighbour || by_previous {
                let _ = self.points.push(GuardPoint {
                    position: p,
                    want_m: range_error_bound_m(range) + EXTRA_MARGIN_M,
                });
            }
        }
        self.previous.clear();
        for (p, _) in now.iter().flatten() {
            let _ = self.previous.push(*p);
        }
        self.odometry_at_scan = Some(odometry);
    }

    /// The kept returns in the robot frame at odometry pose `odometry_now` (moved by the motion
    /// since the scan), written to `out`; none if there is no scan.
    pub fn current_into(
        &self,
        odometry_now: &Pose2,
        out: &mut heapless::Vec<GuardPoint, MAX_RETURNS>,
    ) {
        out.clear();
        let Some(at) = self.odometry_at_scan else {
            return;
        };
        let Some(shift) = relative(odometry_now, &at) else {
            return;
        };
        for g in &self.points {
            let _ = out.push(GuardPoint {
                position: shift.transform(g.position),
                want_m: g.want_m,
            });
        }
    }

    /// Returns kept from the newest scan.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True if no return is kept.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// The transform taking robot-frame points at odometry pose `then` into the robot frame at
/// odometry pose `now`, or `None` if either is not finite.
fn relative(now: &Pose2, then: &Pose2) -> Option<Pose2> {
    let ok =
        |p: &Pose2| p.position.x.is_finite() && p.position.y.is_finite() && p.theta.is_finite();
    if !(ok(now) && ok(then)) {
        return None;
    }
    // q_now = now⁻¹ · then · q_then
    let position = now.inverse_transform(then.position);
    let theta = crate::geometry::wrap_angle(then.theta - now.theta);
    Some(Pose2 { position, theta })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray(bearing: f32, range: f32) -> ScanRay {
        ScanRay {
            bearing_rad: bearing,
            range_m: Some(range),
        }
    }

    #[test]
    fn a_wall_is_kept_a_lone_spurious_return_is_not_until_confirmed() {
        let mut g = ScanGuard::new();
        let step = 0.006_135_923;
        // A wall 1 m ahead seen by 11 beams, plus one lone return at 0.4 m, far off to the left.
        let rays = (-5..=5)
            .map(|i| ray(i as f32 * step, 1.0))
            .chain([ray(1.0, 0.4)]);
        g.update(rays.clone(), &Pose2::default(), Pose2::default());
        assert_eq!(g.len(), 11);
        // The same lone return again on the next scan: now it is real.
        g.update(rays, &Pose2::default(), Pose2::default());
        assert_eq!(g.len(), 12);
    }

    #[test]
    fn points_move_with_the_odometry_since_the_scan() {
        let mut g = ScanGuard::new();
        let rays = (-2..=2).map(|i| ray(i as f32 * 0.006, 1.0));
        g.update(rays, &Pose2::default(), Pose2::new(0.0, 0.0, 0.0));
        let mut out = heapless::Vec::new();
        // The robot drove 0.3 m forward since: the wall is 0.7 m ahead now.
        g.current_into(&Pose2::new(0.3, 0.0, 0.0), &mut out);
        assert_eq!(out.len(), 5);
        let mid = out[2].position;
        assert!((mid.x - 0.7).abs() < 1e-4 && mid.y.abs() < 1e-4, "{mid:?}");
        // Turned 90° left in place: the wall is now on the right.
        g.current_into(
            &Pose2::new(0.0, 0.0, core::f32::consts::FRAC_PI_2),
            &mut out,
        );
        let mid = out[2].position;
        assert!(mid.x.abs() < 1e-4 && (mid.y + 1.0).abs() < 1e-4, "{mid:?}");
        assert!((out[2].want_m - 0.035).abs() < 1e-6);
    }
}
