//! Planar geometry: points, poses, body velocities and laser rays, and the youBot's footprint and
//! sensor mount.
//!
//! World frame (`docs/interfaces.md`): x east, y north, metres; heading θ in radians,
//! counter-clockwise from +x. Robot frame: x forward, y left (REP-103).

use core::f32::consts::PI;
use core::ops::{Add, Mul, Sub};

/// A point or vector in the plane, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point2 {
    /// East (world) or forward (robot), metres.
    pub x: f32,
    /// North (world) or left (robot), metres.
    pub y: f32,
}

impl Point2 {
    /// A point at (`x`, `y`) metres.
    pub const fn new(x: f32, y: f32) -> Self {
        Self { x, y }
    }

    /// Euclidean length, metres.
    pub fn norm(self) -> f32 {
        libm::sqrtf(self.x * self.x + self.y * self.y)
    }

    /// Distance to `other`, metres.
    pub fn distance(self, other: Point2) -> f32 {
        (self - other).norm()
    }

    /// Dot product, m².
    pub fn dot(self, other: Point2) -> f32 {
        self.x * other.x + self.y * other.y
    }

    /// 2-D cross product (z component), m².
    pub fn cross(self, other: Point2) -> f32 {
        self.x * other.y - self.y * other.x
    }

    /// Direction of the vector, radians counter-clockwise from +x.
    pub fn angle(self) -> f32 {
        libm::atan2f(self.y, self.x)
    }

    /// The vector rotated by `theta` radians counter-clockwise.
    pub fn rotated(self, theta: f32) -> Point2 {
        self.rotated_by(libm::sinf(theta), libm::cosf(theta))
    }

    /// The vector rotated counter-clockwise by the angle whose sine and cosine are `sin` and
    /// `cos` (for rotating many points by one angle without its trigonometry each time).
    pub fn rotated_by(self, sin: f32, cos: f32) -> Point2 {
        Point2::new(cos * self.x - sin * self.y, sin * self.x + cos * self.y)
    }
}

impl Add for Point2 {
    type Output = Point2;
    fn add(self, o: Point2) -> Point2 {
        Point2::new(self.x + o.x, self.y + o.y)
    }
}

impl Sub for Point2 {
    type Output = Point2;
    fn sub(self, o: Point2) -> Point2 {
        Point2::new(self.x - o.x, self.y - o.y)
    }
}

impl Mul<f32> for Point2 {
    type Output = Point2;
    fn mul(self, k: f32) -> Point2 {
        Point2::new(self.x * k, self.y * k)
    }
}

/// A robot pose in the world frame: position in metres, heading in radians (CCW from east).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// Position of the robot centre, metres.
    pub position: Point2,
    /// Heading of the robot's forward axis, radians counter-clockwise from east.
    pub theta: f32,
}

impl Pose2 {
    /// A pose at (`x`, `y`) metres with heading `theta` radians.
    pub const fn new(x: f32, y: f32, theta: f32) -> Self {
        Self {
            position: Point2::new(x, y),
            theta,
        }
    }

    /// Maps a point from the robot frame to the world frame.
    pub fn transform(&self, p: Point2) -> Point2 {
        self.transformer()(p)
    }

    /// Maps a point from the world frame into the robot frame.
    pub fn inverse_transform(&self, p: Point2) -> Point2 {
        self.inverse_transformer()(p)
    }

    /// [`Self::inverse_transform`] with its trigonometry done once, for mapping many points.
    pub fn inverse_transformer(&self) -> impl Fn(Point2) -> Point2 + Copy {
        let (sin, cos) = (libm::sinf(-self.theta), libm::cosf(-self.theta));
        let origin = self.position;
        move |p| (p - origin).rotated_by(sin, cos)
    }

    /// [`Self::transform`] with its trigonometry done once, for mapping many points.
    pub fn transformer(&self) -> impl Fn(Point2) -> Point2 + Copy {
        let (sin, cos) = (libm::sinf(self.theta), libm::cosf(self.theta));
        let origin = self.position;
        move |p| origin + p.rotated_by(sin, cos)
    }

    /// Composition `self · other` (other expressed in self's frame).
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        Pose2 {
            position: self.transform(other.position),
            theta: wrap_angle(self.theta + other.theta),
        }
    }
}

/// A velocity of the robot in its own frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyVelocity {
    /// Forward speed, metres per second.
    pub vx_m_s: f32,
    /// Leftward speed, metres per second.
    pub vy_m_s: f32,
    /// Turn rate, radians per second, counter-clockwise positive.
    pub omega_rad_s: f32,
}

impl BodyVelocity {
    /// A velocity of `vx` m/s forward, `vy` m/s left and `omega` rad/s CCW.
    pub const fn new(vx_m_s: f32, vy_m_s: f32, omega_rad_s: f32) -> Self {
        Self {
            vx_m_s,
            vy_m_s,
            omega_rad_s,
        }
    }

    /// The velocity scaled by `k`.
    pub fn scaled(self, k: f32) -> Self {
        Self::new(self.vx_m_s * k, self.vy_m_s * k, self.omega_rad_s * k)
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.vx_m_s.is_finite() && self.vy_m_s.is_finite() && self.omega_rad_s.is_finite()
    }
}

/// One laser return, already decoded: which beam, its bearing in the scanner frame, and range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanRay {
    /// The beam's index in its scan (0 = the scan's first step). Rules that thin beams out (the
    /// grid's alternate-beam free marking) go by it, so dropping error codes from a scan does not
    /// shift which beams they pick.
    pub beam: u16,
    /// Bearing, radians counter-clockwise from the scanner's forward axis.
    pub bearing_rad: f32,
    /// Measured range, metres; `None` for "no return within range" (the beam's cells up to
    /// `free_range_m` are then seen free, but nothing is hit).
    pub range_m: Option<f32>,
}

/// The rays numbered as consecutive beams 0, 1, 2, … in the order given, whatever beam they
/// carried: for synthetic scans (tests, benches) whose rays stand for neighbouring beams.
pub fn consecutive_beams(rays: impl Iterator<Item = ScanRay>) -> impl Iterator<Item = ScanRay> {
    rays.enumerate().map(|(i, ray)| ScanRay {
        beam: u16::try_from(i).unwrap_or(u16::MAX),
        ..ray
    })
}

/// Wraps an angle into (−π, π], radians.
pub fn wrap_angle(a: f32) -> f32 {
    let mut a = libm::fmodf(a, 2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

/// The URG's mount on the youBot (thesis 3.3): 0.3005 m ahead of the robot centre on its forward
/// axis, 0.0154 m lower, facing forward. In the robot frame (x forward, y left), metres.
pub const URG_MOUNT: Pose2 = Pose2::new(0.3005, 0.0, 0.0);

/// Half the youBot's length, metres (580 mm body, thesis 3.1).
pub const BODY_HALF_LENGTH_M: f32 = 0.29;
/// Half the youBot's width, metres (380 mm body, thesis 3.1).
pub const BODY_HALF_WIDTH_M: f32 = 0.19;

/// Radius of the circle through the body's corners, metres (≈ 0.347).
pub fn body_circumradius_m() -> f32 {
    Footprint::YOUBOT.circumradius_m()
}

/// The robot's footprint as the firmware plans and checks with it: a rectangle centred on the
/// robot centre, its length along the forward axis. A setting rather than only a constant so that
/// the simulator can show what a wrong footprint costs (it keeps the true body to itself).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Half the length, along the forward axis, metres.
    pub half_length_m: f32,
    /// Half the width, across the forward axis, metres.
    pub half_width_m: f32,
}

impl Footprint {
    /// The youBot's 580 x 380 mm body ([`BODY_HALF_LENGTH_M`], [`BODY_HALF_WIDTH_M`]).
    pub const YOUBOT: Footprint = Footprint {
        half_length_m: BODY_HALF_LENGTH_M,
        half_width_m: BODY_HALF_WIDTH_M,
    };

    /// Radius of the circle through the corners, metres.
    pub fn circumradius_m(&self) -> f32 {
        Point2::new(self.half_length_m, self.half_width_m).norm()
    }

    /// Signed distance from robot-frame point `q` to the rectangle, metres: positive outside,
    /// negative (the depth) inside.
    pub fn distance_m(&self, q: Point2) -> f32 {
        let dx = q.x.abs() - self.half_length_m;
        let dy = q.y.abs() - self.half_width_m;
        if dx > 0.0 || dy > 0.0 {
            libm::sqrtf(dx.max(0.0) * dx.max(0.0) + dy.max(0.0) * dy.max(0.0))
        } else {
            dx.max(dy)
        }
    }
}

impl Default for Footprint {
    /// [`Footprint::YOUBOT`].
    fn default() -> Self {
        Self::YOUBOT
    }
}

/// True for a scanner-frame point (x forward, y left, metres) that is a return from the robot's
/// own body: thesis 3.3 drops −0.0677 < x < 0 and −0.2 < y < 0.2, the strip just behind the
/// scanner's lens that its ±120° field of view can still see.
pub fn is_self_hit(sensor_point: Point2) -> bool {
    sensor_point.x > -0.0677
        && sensor_point.x < 0.0
        && sensor_point.y > -0.2
        && sensor_point.y < 0.2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transform_round_trips() {
        let pose = Pose2::new(1.0, -2.0, 0.7);
        let p = Point2::new(0.3, 0.4);
        let q = pose.inverse_transform(pose.transform(p));
        assert!((p - q).norm() < 1e-5);
        let fwd = Pose2::new(0.0, 0.0, PI / 2.0).transform(Point2::new(1.0, 0.0));
        assert!((fwd - Point2::new(0.0, 1.0)).norm() < 1e-5);
    }

    #[test]
    fn wrap_angle_stays_in_range() {
        for k in -20..20 {
            let a = wrap_angle(k as f32 * 0.9);
            assert!(a > -PI - 1e-6 && a <= PI + 1e-6, "{a}");
        }
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-5);
    }

    #[test]
    fn circumradius_matches_footprint() {
        assert!((body_circumradius_m() - 0.3467).abs() < 1e-3);
    }

    #[test]
    fn footprint_distance_is_signed() {
        let f = Footprint::YOUBOT;
        assert!((f.distance_m(Point2::new(0.39, 0.0)) - 0.1).abs() < 1e-6);
        assert!((f.distance_m(Point2::new(0.0, -0.29)) - 0.1).abs() < 1e-6);
        assert!((f.distance_m(Point2::new(0.32, 0.23)) - 0.05).abs() < 1e-6);
        assert!((f.distance_m(Point2::new(0.0, 0.17)) + 0.02).abs() < 1e-6);
        let small = Footprint {
            half_length_m: 0.24,
            half_width_m: 0.14,
        };
        assert!(small.distance_m(Point2::new(0.0, 0.17)) > 0.0);
    }
}
