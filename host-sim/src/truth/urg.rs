//! The URG-04LX's step geometry and range limits, as the datasheet gives them (the `PP` reply,
//! docs/scip.md §2 PP and §3): the one declaration the emulator's `PP` answer and the simulator's
//! ray casting both use, so the bearing a step is measured at and the bearing the emulated
//! sensor says it has cannot drift apart. Declared here, not taken from `rota_firmware`.

use std::f64::consts::PI;

/// Steps per full revolution (`ARES`).
pub const STEPS_PER_REVOLUTION: u16 = 1024;
/// The step pointing straight ahead, along the sensor's x axis (`AFRT`).
pub const FRONT_STEP: u16 = 384;
/// First step of the measured arc (`AMIN`).
pub const FIRST_MEASURED_STEP: u16 = 44;
/// Last step of the measured arc (`AMAX`).
pub const LAST_MEASURED_STEP: u16 = 725;
/// Last step the sensor reports (steps `0..=LAST_STEP`; those outside the measured arc read 0).
pub const LAST_STEP: u16 = 768;
/// Steps the sensor reports, `LAST_STEP + 1`.
pub const STEPS: usize = LAST_STEP as usize + 1;
/// Shortest range measured (`DMIN`), millimetres; below it a step reads an error code.
pub const MIN_RANGE_MM: u16 = 20;
/// Longest range measured (`DMAX`), millimetres; beyond it a step reads 0 (no return).
pub const MAX_RANGE_MM: u16 = 5600;
/// [`MAX_RANGE_MM`] in metres.
pub const MAX_RANGE_M: f64 = 5.6;

/// Bearing of `step` in the sensor frame, radians, counter-clockwise positive:
/// (step − [`FRONT_STEP`])·2π/[`STEPS_PER_REVOLUTION`].
pub fn step_bearing_rad(step: usize) -> f64 {
    (step as f64 - f64::from(FRONT_STEP)) * 2.0 * PI / f64::from(STEPS_PER_REVOLUTION)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_front_step_looks_ahead_and_the_measured_arc_spans_239_degrees() {
        assert_eq!(step_bearing_rad(usize::from(FRONT_STEP)), 0.0);
        assert!((step_bearing_rad(usize::from(FRONT_STEP) + 256) - PI / 2.0).abs() < 1e-12);
        let arc = step_bearing_rad(usize::from(LAST_MEASURED_STEP))
            - step_bearing_rad(usize::from(FIRST_MEASURED_STEP));
        assert!((arc.to_degrees() - 239.4140625).abs() < 1e-9, "{arc}");
        assert_eq!(f64::from(MAX_RANGE_MM) / 1000.0, MAX_RANGE_M);
    }
}
