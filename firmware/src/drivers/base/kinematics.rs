//! Mecanum kinematics and unit conversions with youbot_driver's constants and signs
//! (docs/youbot.md §1.5, §1.6 and §2; `FourSwedishWheelOmniBaseKinematic.cpp`, `YouBotJoint.cpp`).
//!
//! Robot frame: x forward, y left, ω counter-clockwise (REP-103). Wheel order FL, FR, BL, BR.
//! Left wheels turn negative for forward motion: the mirroring lives in these signs, not in
//! `InverseMovementDirection` (false on all four joints).

use crate::geometry::BodyVelocity;
use core::f32::consts::PI;

/// Wheel radius, metres (`youbot-base.cfg` `[YouBotKinematic]`).
pub const WHEEL_RADIUS_M: f32 = 0.0475;
/// Distance between front and rear axles, metres.
pub const FRONT_REAR_DISTANCE_M: f32 = 0.47;
/// Distance between left and right wheels, metres.
pub const LEFT_RIGHT_DISTANCE_M: f32 = 0.30;
/// Rotation lever k = (front–rear + left–right) / 2, metres.
pub const ROTATION_LEVER_M: f32 = (FRONT_REAR_DISTANCE_M + LEFT_RIGHT_DISTANCE_M) / 2.0;
/// SlideRatio: divides the y term of the inverse kinematics (1 on real bases).
pub const SLIDE_RATIO: f32 = 1.0;
/// Gear ratio as youbot_driver stores it: output over input, 364/9405 (≈ 1/25.84).
pub const GEAR_RATIO: f32 = 364.0 / 9405.0;
/// Encoder ticks per motor revolution.
pub const ENCODER_TICKS_PER_MOTOR_REV: f32 = 4000.0;
/// Nominal motor speed (thesis: 5250 rpm), motor rpm.
pub const MOTOR_NOMINAL_RPM: f32 = 5250.0;

/// Wheel angular velocities, rad/s, FL, FR, BL, BR, for a body velocity (docs/youbot.md §2).
pub fn inverse_kinematics(v: BodyVelocity) -> [f32; 4] {
    let r = WHEEL_RADIUS_M;
    let vy = v.vy_m_s / SLIDE_RATIO;
    let rot = ROTATION_LEVER_M * v.omega_rad_s;
    [
        (-v.vx_m_s + vy + rot) / r,
        (v.vx_m_s + vy + rot) / r,
        (-v.vx_m_s - vy + rot) / r,
        (v.vx_m_s - vy + rot) / r,
    ]
}

/// Body velocity from wheel angular velocities, rad/s, FL, FR, BL, BR (docs/youbot.md §2; works
/// on wheel angle increments too, giving a body-frame displacement).
pub fn forward_kinematics(w: [f32; 4]) -> BodyVelocity {
    let [fl, fr, bl, br] = w;
    let r4 = WHEEL_RADIUS_M / 4.0;
    BodyVelocity {
        vx_m_s: r4 * (-fl + fr - bl + br),
        vy_m_s: r4 * (fl + fr - bl - br),
        omega_rad_s: r4 / ROTATION_LEVER_M * (fl + fr + bl + br),
    }
}

/// Motor rpm per wheel rad/s: 60 / (2π · gear ratio) ≈ 246.73.
const RPM_PER_WHEEL_RAD_S: f32 = 60.0 / (2.0 * PI * GEAR_RATIO);

/// Velocity setpoint, motor rpm, for a wheel speed in rad/s: round(ω / gear · 60 / 2π)
/// (docs/youbot.md §1.5). Saturates at the i32 range; NaN gives 0.
pub fn wheel_rad_s_to_motor_rpm(w: f32) -> i32 {
    // `as` saturates and maps NaN to 0, which is what a setpoint wants.
    libm::roundf(w * RPM_PER_WHEEL_RAD_S) as i32
}

/// Wheel speed, rad/s, for a sensed motor speed in rpm (inverse of
/// [`wheel_rad_s_to_motor_rpm`]).
pub fn motor_rpm_to_wheel_rad_s(rpm: i32) -> f32 {
    rpm as f32 / RPM_PER_WHEEL_RAD_S
}

/// Wheel angle, radians, for an encoder tick count (or tick difference): ticks / 4000 · gear ·
/// 2π (docs/youbot.md §1.5).
pub fn ticks_to_wheel_rad(ticks: i32) -> f32 {
    ticks as f32 / ENCODER_TICKS_PER_MOTOR_REV * GEAR_RATIO * 2.0 * PI
}
