//! The true robot's motion and what its sensors see, shared by the lockstep runner
//! ([`crate::runner`]) and the real-time server ([`crate::serve`]).
//!
//! The simulated wheel controllers' wheel speeds give a body twist (mecanum forward kinematics,
//! [`crate::devices::base::SimBase::body_velocity`]); [`TrueRobot::step`] holds it for one step
//! and checks the footprint's whole motion against the world, so nothing tunnels between steps.
//! The body and the sensor mount are the world model's ([`crate::truth`]), never the firmware's.

use crate::devices::gp9::Gp9Reading;
use crate::devices::urg::DEVICE_STEPS;
use crate::noise::{Noise, UrgStep};
use crate::truth::body::{BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M};
use crate::truth::urg::{step_bearing_rad, MAX_RANGE_M, MAX_RANGE_MM, MIN_RANGE_MM};
use crate::world::{Pose, World};
use std::f64::consts::PI;

pub use crate::truth::body::sensor_pose;

/// The URG's range limit (PP DMAX), metres.
pub const URG_MAX_RANGE_M: f64 = MAX_RANGE_M;

/// The true robot: where it is, how far it has gone and how close it has come to an obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueRobot {
    /// True pose, world frame.
    pub pose: Pose,
    /// Distance the robot centre has travelled, metres.
    pub path_length_m: f64,
    /// Smallest distance seen between the footprint and an obstacle, metres (infinite until the
    /// first sample, 0 after a contact).
    pub min_clearance_m: f64,
}

/// What one [`TrueRobot::step`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// The robot moved (or stood) freely; the distance its centre moved, metres.
    Moved(f64),
    /// The footprint would touch an obstacle on the way to `next`; the robot has not moved.
    Contact {
        /// Where the step would have ended.
        next: Pose,
    },
}

impl TrueRobot {
    /// The robot standing at `pose`, nothing travelled, no clearance sampled yet.
    pub fn new(pose: Pose) -> Self {
        Self {
            pose,
            path_length_m: 0.0,
            min_clearance_m: f64::INFINITY,
        }
    }

    /// Holds the robot-frame twist `vx`, `vy` (m/s), `w` (rad/s) for `dt` seconds: moves the robot
    /// unless its footprint would touch an obstacle on the way, in which case it stays and the
    /// clearance becomes 0. After a move the clearance is sampled at the new pose.
    pub fn step(&mut self, world: &World, (vx, vy, w): (f64, f64, f64), dt: f64) -> Step {
        let next = integrate(self.pose, vx, vy, w, dt);
        if world.swept_collision(self.pose, next, BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M) {
            self.min_clearance_m = 0.0;
            return Step::Contact { next };
        }
        let moved = ((next.x - self.pose.x).powi(2) + (next.y - self.pose.y).powi(2)).sqrt();
        self.path_length_m += moved;
        self.pose = next;
        if moved > 0.0 {
            self.sample_clearance(world);
        }
        Step::Moved(moved)
    }

    /// Takes the footprint's clearance at the current pose into the minimum.
    pub fn sample_clearance(&mut self, world: &World) {
        self.min_clearance_m = self.min_clearance_m.min(self.clearance(world));
    }

    /// Distance between the footprint at the current pose and the nearest obstacle, metres.
    pub fn clearance(&self, world: &World) -> f64 {
        world.footprint_clearance(self.pose, BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M)
    }
}

/// Moves `pose` by the robot-frame twist (vx, vy in m/s, w in rad/s) held for `dt` seconds (exact
/// for a constant twist).
pub fn integrate(pose: Pose, vx: f64, vy: f64, w: f64, dt: f64) -> Pose {
    let dth = w * dt;
    let (dx, dy) = if dth.abs() < 1e-9 {
        (vx * dt, vy * dt)
    } else {
        let (s, c) = dth.sin_cos();
        ((vx * s - vy * (1.0 - c)) / w, (vx * (1.0 - c) + vy * s) / w)
    };
    let (s, c) = pose.theta.sin_cos();
    Pose {
        x: pose.x + c * dx - s * dy,
        y: pose.y + s * dx + c * dy,
        theta: wrap(pose.theta + dth),
    }
}

/// `a` radians wrapped into (−π, π].
pub fn wrap(a: f64) -> f64 {
    let mut a = a % (2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

/// Ray-casts one scan from the scanner's true pose `sensor`: raw URG readings for steps 0..=768
/// (mm, or error code 0 for no return within the URG's 5.6 m).
pub fn measure_scan(world: &World, sensor: Pose, noise: &mut Noise, out: &mut [u16; DEVICE_STEPS]) {
    for (step, v) in out.iter_mut().enumerate() {
        let bearing = step_bearing_rad(step);
        let hit = world.raycast(
            (sensor.x, sensor.y),
            sensor.theta + bearing,
            URG_MAX_RANGE_M,
        );
        *v = match noise.urg_step(hit) {
            UrgStep::Range(r) => {
                let mm = (r * 1000.0).round();
                if mm > f64::from(MAX_RANGE_MM) {
                    0
                } else if mm < f64::from(MIN_RANGE_MM) {
                    // Too close to measure: the URG's "step cannot be measured" code.
                    19
                } else {
                    mm as u16
                }
            }
            UrgStep::NoReturn => 0,
            UrgStep::Code(c) => c,
        };
    }
}

/// The GP9's heading for the true world heading `theta` (radians CCW from east) plus an error of
/// `error_rad`: NED yaw, clockwise from north, radians in (−π, π].
pub fn ned_yaw(theta: f64, error_rad: f64) -> f64 {
    wrap(PI / 2.0 - theta + error_rad)
}

/// What the GP9 measures of the true robot at `pose` moving at robot-frame `vx`, `vy` (m/s):
/// its fix `north_m`, `east_m` (metres from the home, errors included by the caller), heading
/// `yaw_ned_rad` ([`ned_yaw`]) and whether it has a 3-D fix at all.
pub fn gp9_reading(
    pose: Pose,
    (vx, vy): (f64, f64),
    (north_m, east_m): (f64, f64),
    yaw_ned_rad: f64,
    fix: bool,
) -> Gp9Reading {
    let (s, c) = pose.theta.sin_cos();
    Gp9Reading {
        north_m,
        east_m,
        up_m: 0.0,
        roll_rad: 0.0,
        pitch_rad: 0.0,
        yaw_ned_rad,
        vel_north_m_s: s * vx + c * vy,
        vel_east_m_s: c * vx - s * vy,
        gps_status: if fix { 3 } else { 0 },
        sats_used: if fix { 8 } else { 0 },
        hdop: 1.2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integration_of_a_constant_twist_is_exact() {
        // A quarter circle of radius 1 m: vx = 1 m/s, w = 1 rad/s, for π/2 s.
        let at = |theta| Pose {
            x: 0.0,
            y: 0.0,
            theta,
        };
        let p = integrate(at(0.0), 1.0, 0.0, 1.0, PI / 2.0);
        assert!((p.x - 1.0).abs() < 1e-9 && (p.y - 1.0).abs() < 1e-9);
        assert!((p.theta - PI / 2.0).abs() < 1e-9);
        let q = integrate(at(PI / 2.0), 0.0, 1.0, 0.0, 2.0);
        assert!((q.x + 2.0).abs() < 1e-9 && q.y.abs() < 1e-9);
    }

    #[test]
    fn north_is_yaw_zero_and_east_is_a_quarter_turn_clockwise() {
        assert!(ned_yaw(PI / 2.0, 0.0).abs() < 1e-12);
        assert!((ned_yaw(0.0, 0.0) - PI / 2.0).abs() < 1e-12);
        assert!((ned_yaw(-PI / 2.0, 0.0) - PI).abs() < 1e-12);
    }
}
