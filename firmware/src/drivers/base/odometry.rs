//! Wheel odometry from wrapping encoder ticks (docs/youbot.md §2 "Odometry", §1.5).
//!
//! Differences between successive tick readings are taken with `wrapping_sub`, so the i32 wrap
//! (≈ 6.2 km of travel) is invisible. Unlike youbot_driver, which adds the heading increment
//! before rotating the step, the step is rotated by the midpoint heading: more accurate on arcs,
//! and bit-for-bit parity with youbot_driver is not a goal here.

use super::kinematics::{forward_kinematics, motor_rpm_to_wheel_rad_s, ticks_to_wheel_rad};
use crate::geometry::BodyVelocity;
use crate::geometry::{wrap_angle, Pose2};
use crate::time::Instant;

/// Fastest a youBot wheel is believed to turn, rad/s: more than twice the 21 rad/s of the motors'
/// nominal 5250 rpm through the 1:25.8 gear (docs/devices.md).
pub const MAX_WHEEL_RAD_S: f32 = 50.0;
/// Refused readings in a row after which the counts are taken as a new baseline.
pub const REBASE_AFTER: u8 = 5;

/// The base's dead-reckoned state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Odometry {
    /// Pose in the odometry frame (x, y metres, θ radians CCW), zero at the first wheel status.
    pub pose: Pose2,
    /// Velocity in the robot frame, from the sensed motor rpm.
    pub velocity: BodyVelocity,
    /// When the last wheel status that was taken arrived (refused readings leave it, so a
    /// stream of corrupt statuses shows as stale odometry).
    pub updated_at: Instant,
}

/// Integrates wheel statuses into an [`Odometry`].
#[derive(Debug, Clone, Default)]
pub struct OdometryTracker {
    last_ticks: Option<[i32; 4]>,
    last_at: Option<Instant>,
    odometry: Odometry,
    refused_in_a_row: u8,
    refused: u32,
}

impl OdometryTracker {
    /// A tracker at the origin with no reading yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The current estimate.
    pub fn odometry(&self) -> &Odometry {
        &self.odometry
    }

    /// Forgets the tick baseline: the next reading starts a new origin.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Readings refused as physically impossible so far.
    pub fn refused(&self) -> u32 {
        self.refused
    }

    /// Takes one status reading: encoder ticks and motor rpm per wheel, FL, FR, BL, BR.
    pub fn update(&mut self, now: Instant, ticks: [i32; 4], rpm: [i32; 4]) {
        if let (Some(last), Some(at)) = (self.last_ticks, self.last_at) {
            let mut dphi = [0.0f32; 4];
            for (d, (t, l)) in dphi.iter_mut().zip(ticks.iter().zip(last.iter())) {
                *d = ticks_to_wheel_rad(t.wrapping_sub(*l));
            }
            let dt = now.saturating_since(at).as_secs_f32();
            let limit = MAX_WHEEL_RAD_S * (dt + 0.02);
            if dphi.iter().any(|d| d.is_nan() || d.abs() > limit) {
                self.refused = self.refused.saturating_add(1);
                self.refused_in_a_row = self.refused_in_a_row.saturating_add(1);
                if self.refused_in_a_row >= REBASE_AFTER {
                    self.refused_in_a_row = 0;
                    self.last_ticks = Some(ticks);
                    self.last_at = Some(now);
                }
                return;
            }
            self.refused_in_a_row = 0;
            let step = forward_kinematics(dphi);
            let pose = &mut self.odometry.pose;
            let mid = pose.theta + 0.5 * step.omega_rad_s;
            let (s, c) = (libm::sinf(mid), libm::cosf(mid));
            pose.position.x += c * step.vx_m_s - s * step.vy_m_s;
            pose.position.y += s * step.vx_m_s + c * step.vy_m_s;
            pose.theta = wrap_angle(pose.theta + step.omega_rad_s);
        }
        self.last_ticks = Some(ticks);
        self.last_at = Some(now);
        self.odometry.velocity = forward_kinematics(rpm.map(motor_rpm_to_wheel_rad_s));
        self.odometry.updated_at = now;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::Duration;

    fn at(ms: u64) -> Instant {
        Instant::ZERO + Duration::from_millis(ms)
    }

    /// Ticks for `rad` of wheel rotation (the inverse of `ticks_to_wheel_rad`).
    fn ticks(rad: f32) -> i32 {
        (rad / ticks_to_wheel_rad(1_000_000) * 1_000_000.0) as i32
    }

    #[test]
    fn a_reading_with_impossible_ticks_is_refused_and_the_motion_kept() {
        let mut o = OdometryTracker::new();
        // Forward: FL and BL turn negative, FR and BR positive (youBot signs).
        let fwd = |rad: f32| [-ticks(rad), ticks(rad), -ticks(rad), ticks(rad)];
        o.update(at(0), fwd(0.0), [0; 4]);
        o.update(at(10), fwd(0.1), [0; 4]);
        let x1 = o.odometry().pose.position.x;
        assert!(x1 > 0.004 && x1 < 0.006, "{x1}");
        // One status with random counts on one wheel.
        o.update(
            at(20),
            [123_456_789, ticks(0.2), -ticks(0.2), ticks(0.2)],
            [0; 4],
        );
        assert_eq!(o.refused(), 1);
        assert_eq!(o.odometry().pose.position.x, x1);
        // The next good reading carries both steps.
        o.update(at(30), fwd(0.3), [0; 4]);
        let x3 = o.odometry().pose.position.x;
        assert!((x3 - 3.0 * x1).abs() < 1e-4, "{x3}");
        assert!(o.odometry().pose.position.y.abs() < 1e-5);
    }

    #[test]
    fn a_reset_controller_becomes_the_new_baseline() {
        let mut o = OdometryTracker::new();
        o.update(at(0), [1_000_000; 4], [0; 4]);
        for k in 1..=u64::from(REBASE_AFTER) {
            o.update(at(10 * k), [0; 4], [0; 4]);
        }
        let before = o.odometry().pose;
        o.update(at(100), [0; 4], [0; 4]);
        assert_eq!(o.odometry().pose, before);
        assert_eq!(o.refused(), u32::from(REBASE_AFTER));
    }
}
