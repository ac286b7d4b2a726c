//! Device drivers: sans-IO state machines over byte streams, with thin adapters to
//! `embedded-hal-nb` serial ports (non-blocking `Read<u8>`/`Write<u8>`: the loop polls every
//! device each cycle and must never block on one of them).
//!
//! - [`urg`]: Hokuyo URG-04LX-UG01 over SCIP 2.0.
//! - [`gp9`]: CH Robotics GP9 over its binary packets.
//! - [`base`]: the youBot base's four wheel controllers over process data and TMCL (`BaseLink`).

pub mod base;
pub mod gp9;
pub mod urg;
