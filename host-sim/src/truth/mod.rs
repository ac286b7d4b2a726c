//! Facts of the simulated world that the firmware must not be the source of: the youBot's body,
//! where its URG sits and how it scans, and how the GP9 turns metres into latitude and longitude.
//!
//! They are declared here from the datasheets (`docs/devices.md`), not taken from
//! `rota_firmware`, so that a wrong constant in the firmware shows up in simulation, as a contact
//! or a missed goal, instead of being copied into the world it is tested against.
//!
//! - [`body`]: the footprint and the URG's mount.
//! - [`geodesy`]: WGS-84 latitude/longitude about the GP9's home.
//! - [`urg`]: the URG-04LX's steps, their bearings, and its range limits.

pub mod body;
pub mod geodesy;
pub mod urg;
