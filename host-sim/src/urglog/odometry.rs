//! Differential-drive odometry from two wheel encoder totals.
//!
//! Each step turns the change of the two totals into the distances the wheels rolled, then moves
//! the pose along the arc they describe (exact for a constant curvature between two readings):
//! forward distance d = (dl + dr)/2, turn Δθ = (dr − dl)/(2·half axle), counter-clockwise
//! positive. Totals are signed 32-bit counts; the change is taken modulo 2^32, so a counter that
//! wraps at the 32-bit limit is still read right (the published logs never come near it).

use rota_firmware::geometry::Pose2;

/// The wheel geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiffDriveConfig {
    /// Encoder counts per wheel turn.
    pub counts_per_turn: f64,
    /// Wheel radius, metres.
    pub wheel_radius_m: f64,
    /// Distance from the robot's centre line to each wheel's contact point, metres.
    pub half_axle_m: f64,
}

impl DiffDriveConfig {
    /// The robot of `data/urg-logs`: 2000 counts per turn, 77 mm wheels, 165 mm half axle.
    pub const CORESLAM_ROBOT: DiffDriveConfig = DiffDriveConfig {
        counts_per_turn: 2000.0,
        wheel_radius_m: 0.077,
        half_axle_m: 0.165,
    };

    /// Distance a wheel rolls per encoder count, metres.
    pub fn metres_per_count(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.wheel_radius_m / self.counts_per_turn
    }
}

/// The odometry pose of the axle centre, in the frame of the first reading (which is the origin,
/// heading 0).
#[derive(Debug, Clone)]
pub struct DiffDriveOdometry {
    config: DiffDriveConfig,
    last: Option<(i32, i32)>,
    x_m: f64,
    y_m: f64,
    theta_rad: f64,
    path_m: f64,
}

impl DiffDriveOdometry {
    /// Odometry that starts at its first [`DiffDriveOdometry::update`].
    pub fn new(config: DiffDriveConfig) -> Self {
        Self {
            config,
            last: None,
            x_m: 0.0,
            y_m: 0.0,
            theta_rad: 0.0,
            path_m: 0.0,
        }
    }

    /// Takes the encoder totals `left` and `right` (counts) and returns the new pose (metres,
    /// radians in (−π, π]). The first call only sets the reference and returns the origin.
    pub fn update(&mut self, left: i32, right: i32) -> Pose2 {
        if let Some((l0, r0)) = self.last {
            let k = self.config.metres_per_count();
            let dl = f64::from(left.wrapping_sub(l0)) * k;
            let dr = f64::from(right.wrapping_sub(r0)) * k;
            let d = 0.5 * (dl + dr);
            let dth = (dr - dl) / (2.0 * self.config.half_axle_m);
            // Chord of the arc: length 2·(d/Δθ)·sin(Δθ/2), along the mean heading.
            let chord = if dth.abs() < 1e-9 {
                d
            } else {
                2.0 * d / dth * (0.5 * dth).sin()
            };
            let mid = self.theta_rad + 0.5 * dth;
            self.x_m += chord * mid.cos();
            self.y_m += chord * mid.sin();
            self.theta_rad = crate::physics::wrap(self.theta_rad + dth);
            self.path_m += d.abs();
        }
        self.last = Some((left, right));
        self.pose()
    }

    /// The current pose, metres and radians.
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.x_m as f32, self.y_m as f32, self.theta_rad as f32)
    }

    /// Distance the axle centre travelled (forward or back), metres.
    pub fn path_length_m(&self) -> f64 {
        self.path_m
    }
}
