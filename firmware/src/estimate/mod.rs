//! Pose estimation: wheel odometry for short-term motion, the GP9 for the absolute frame.
//!
//! A complementary filter. Between GP9 fixes the estimate moves by the odometry increment (the
//! youBot's encoders resolve about 3 µm of travel). Each GP9 fix pulls the estimate towards the
//! fix by a small gain, separately for position and heading. The gains are deliberately low: the
//! GP9's position error is 2.5 m CEP and wanders slowly, as GPS error does, so following it closely
//! would shift the whole map under the robot. With low gains the map stays sharp (odometry is
//! consistent over a mission) while the estimate still converges to the GPS frame in which the goal
//! is given. Heading noise (±1°) is averaged in the same way. With the default 0.0002 per fix at
//! 25 Hz the position follows the GPS with a time constant of about 200 s, longer than a mission:
//! measured, a gain of 0.002 let the map smear by metres under datasheet noise.
//!
//! Start-up: the first [`EstimatorConfig::init_fixes`] fixes are averaged into the initial pose
//! before the estimate is reported, so one noisy fix does not set the frame.

use crate::geometry::{wrap_angle, Point2, Pose2};

/// Filter parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    /// Fraction of the position difference to a fix applied per fix (dimensionless, 0..1).
    pub position_gain: f32,
    /// Fraction of the heading difference to a fix applied per fix (dimensionless, 0..1).
    pub heading_gain: f32,
    /// Fixes averaged into the initial pose.
    pub init_fixes: u16,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            position_gain: 0.0002,
            heading_gain: 0.02,
            init_fixes: 10,
        }
    }
}

/// The pose estimate (see the module docs).
#[derive(Debug, Clone)]
pub struct Estimator {
    config: EstimatorConfig,
    pose: Pose2,
    last_odometry: Option<Pose2>,
    init_count: u16,
    init_sum: Point2,
    init_heading: Point2,
}

impl Estimator {
    /// A filter with no pose yet.
    pub const fn new(config: EstimatorConfig) -> Self {
        Self {
            config,
            pose: Pose2::new(0.0, 0.0, 0.0),
            last_odometry: None,
            init_count: 0,
            init_sum: Point2::new(0.0, 0.0),
            init_heading: Point2::new(0.0, 0.0),
        }
    }

    /// The estimate, once initialised: world frame, metres and radians.
    pub fn pose(&self) -> Option<Pose2> {
        self.initialised().then_some(self.pose)
    }

    /// True once enough fixes have been averaged.
    pub fn initialised(&self) -> bool {
        self.init_count >= self.config.init_fixes.max(1)
    }

    /// Applies the motion between the previous odometry pose and `odometry` (both in the base's
    /// odometry frame) to the estimate.
    pub fn predict(&mut self, odometry: Pose2) {
        if let Some(prev) = self.last_odometry {
            let rel = Pose2 {
                position: prev.inverse_transform(odometry.position),
                theta: wrap_angle(odometry.theta - prev.theta),
            };
            self.pose = self.pose.compose(&rel);
        }
        self.last_odometry = Some(odometry);
    }

    /// Blends in a GP9 fix: `position` in the world frame (x east, y north, metres) and
    /// `heading` (radians, counter-clockwise from east).
    pub fn correct(&mut self, position: Point2, heading: f32) {
        let target = self.config.init_fixes.max(1);
        if self.init_count < target {
            self.init_count += 1;
            self.init_sum = self.init_sum + position;
            self.init_heading =
                self.init_heading + Point2::new(libm::cosf(heading), libm::sinf(heading));
            if self.init_count == target {
                let n = target as f32;
                self.pose = Pose2 {
                    position: self.init_sum * (1.0 / n),
                    theta: self.init_heading.angle(),
                };
            }
            return;
        }
        let k = self.config.position_gain;
        self.pose.position = self.pose.position + (position - self.pose.position) * k;
        let err = wrap_angle(heading - self.pose.theta);
        self.pose.theta = wrap_angle(self.pose.theta + self.config.heading_gain * err);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initial_pose_is_the_average_of_the_first_fixes() {
        let mut e = Estimator::new(EstimatorConfig {
            init_fixes: 4,
            ..Default::default()
        });
        for (i, x) in [1.0, 1.2, 0.8, 1.0].iter().enumerate() {
            assert!(e.pose().is_none(), "reported after {i} fixes");
            e.correct(Point2::new(*x, 2.0), 0.1);
        }
        let p = e.pose().unwrap();
        assert!((p.position.x - 1.0).abs() < 1e-5 && (p.position.y - 2.0).abs() < 1e-5);
        assert!((p.theta - 0.1).abs() < 1e-5);
    }

    #[test]
    fn odometry_moves_the_estimate_in_the_world_frame() {
        let mut e = Estimator::new(EstimatorConfig {
            init_fixes: 1,
            ..Default::default()
        });
        e.correct(Point2::new(0.0, 0.0), core::f32::consts::FRAC_PI_2);
        // Odometry frame starts at its own origin facing its own +x.
        e.predict(Pose2::new(0.0, 0.0, 0.0));
        e.predict(Pose2::new(1.0, 0.0, 0.0));
        let p = e.pose().unwrap();
        // Facing north, one metre forward is one metre north.
        assert!((p.position.x).abs() < 1e-5 && (p.position.y - 1.0).abs() < 1e-5);
    }

    #[test]
    fn a_biased_fix_moves_the_estimate_only_slowly() {
        let mut e = Estimator::new(EstimatorConfig {
            init_fixes: 1,
            ..Default::default()
        });
        e.correct(Point2::new(0.0, 0.0), 0.0);
        for _ in 0..20 {
            e.correct(Point2::new(2.0, 0.0), 0.0);
        }
        let x = e.pose().unwrap().position.x;
        assert!(x > 0.0 && x < 0.2, "{x}");
        // Heading converges faster than position but also without jumping.
        for _ in 0..20 {
            e.correct(Point2::new(0.0, 0.0), 0.5);
        }
        let th = e.pose().unwrap().theta;
        assert!(th > 0.05 && th < 0.5, "{th}");
    }
}
