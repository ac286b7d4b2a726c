//! youBot base driver (placeholder until the base driver lands).

/// Robot-frame velocity setpoint: x forward, y left, counter-clockwise rotation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyVelocity {
    /// Forward speed, m/s.
    pub vx_m_s: f32,
    /// Leftward speed, m/s.
    pub vy_m_s: f32,
    /// Rotation rate, rad/s, counter-clockwise.
    pub omega_rad_s: f32,
}
