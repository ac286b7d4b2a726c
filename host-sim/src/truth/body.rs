//! The youBot's body and the URG's mount on it, as the simulated world has them
//! (`docs/devices.md`, "youBot body" and "Mount on the youBot").
//!
//! The values are the datasheets' millimetres rounded to single precision, as the simulation has
//! always held them, so that declaring them here changed no simulated result; the firmware's own
//! copies are not read.

use crate::world::Pose;

/// Half the youBot's body length, metres: the body is 580 mm long (docs/interfaces.md: "the true
/// 580 x 380 mm footprint").
pub const BODY_HALF_LENGTH_M: f64 = 0.29_f32 as f64;

/// Half the youBot's body width, metres: the body is 380 mm wide.
pub const BODY_HALF_WIDTH_M: f64 = 0.19_f32 as f64;

/// How far ahead of the robot centre the URG's optical centre sits, on the forward axis, metres
/// (thesis 3.3: 0.3005 m ahead, 0.0154 m lower, facing forward; the height does not matter in a
/// planar world).
pub const URG_AHEAD_M: f64 = 0.3005_f32 as f64;

/// The scanner's true pose in the world for the robot's true `pose`.
pub fn sensor_pose(pose: Pose) -> Pose {
    let (s, c) = pose.theta.sin_cos();
    // The mount has no sideways offset; the term stays so that the transform reads as one.
    let (mx, my) = (URG_AHEAD_M, 0.0);
    Pose {
        x: pose.x + c * mx - s * my,
        y: pose.y + s * mx + c * my,
        theta: pose.theta,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_body_is_580_by_380_mm() {
        assert!((2.0 * BODY_HALF_LENGTH_M - 0.580).abs() < 1e-6);
        assert!((2.0 * BODY_HALF_WIDTH_M - 0.380).abs() < 1e-6);
    }

    #[test]
    fn the_scanner_looks_out_from_the_front_of_the_body() {
        let p = sensor_pose(Pose {
            x: 1.0,
            y: 2.0,
            theta: std::f64::consts::FRAC_PI_2,
        });
        assert!(
            (p.x - 1.0).abs() < 1e-9 && (p.y - 2.3005).abs() < 1e-6,
            "{p:?}"
        );
        // The lens stands 10.5 mm proud of the body's front edge.
        const { assert!(URG_AHEAD_M < BODY_HALF_LENGTH_M + 0.011 && URG_AHEAD_M > BODY_HALF_LENGTH_M) };
    }
}
