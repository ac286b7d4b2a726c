//! Wheel odometry from wrapping encoder ticks (youbot.md §2 "Odometry", §1.5).
//!
//! Differences between successive tick readings are taken with `wrapping_sub`, so the i32 wrap
//! (≈ 6.2 km of travel) is invisible. Unlike youbot_driver, which adds the heading increment
//! before rotating the step, the step is rotated by the midpoint heading: more accurate on arcs,
//! and bit-for-bit parity with youbot_driver is not a goal here.

use super::kinematics::{forward_kinematics, motor_rpm_to_wheel_rad_s, ticks_to_wheel_rad};
use super::BodyVelocity;
use crate::geometry::{wrap_angle, Pose2};
use crate::time::Instant;

/// The base's dead-reckoned state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Odometry {
    /// Pose in the odometry frame (x, y metres, θ radians CCW), zero at the first wheel status.
    pub pose: Pose2,
    /// Velocity in the robot frame, from the sensed motor rpm.
    pub velocity: BodyVelocity,
    /// When the last wheel status arrived.
    pub updated_at: Instant,
}

/// Integrates wheel statuses into an [`Odometry`].
#[derive(Debug, Clone, Default)]
pub struct OdometryTracker {
    last_ticks: Option<[i32; 4]>,
    odometry: Odometry,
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

    /// Takes one status reading: encoder ticks and motor rpm per wheel, FL, FR, BL, BR.
    pub fn update(&mut self, now: Instant, ticks: [i32; 4], rpm: [i32; 4]) {
        if let Some(last) = self.last_ticks {
            let mut dphi = [0.0f32; 4];
            for (d, (t, l)) in dphi.iter_mut().zip(ticks.iter().zip(last.iter())) {
                *d = ticks_to_wheel_rad(t.wrapping_sub(*l));
            }
            let step = forward_kinematics(dphi);
            let pose = &mut self.odometry.pose;
            let mid = pose.theta + 0.5 * step.omega_rad_s;
            let (s, c) = (libm::sinf(mid), libm::cosf(mid));
            pose.position.x += c * step.vx_m_s - s * step.vy_m_s;
            pose.position.y += s * step.vx_m_s + c * step.vy_m_s;
            pose.theta = wrap_angle(pose.theta + step.omega_rad_s);
        }
        self.last_ticks = Some(ticks);
        self.odometry.velocity = forward_kinematics(rpm.map(motor_rpm_to_wheel_rad_s));
        self.odometry.updated_at = now;
    }
}
