//! Emulated devices, each speaking only bytes.
//!
//! - [`urg`]: URG-04LX-UG01, a SCIP 2.0 state machine with ray-cast scans.
//! - [`gp9`]: GP9, register reads/writes/commands and broadcasts.
//! - [`base`]: four TMCM-1632 wheel controllers behind the firmware's `BaseLink`.

pub mod base;
pub mod gp9;
pub mod urg;
