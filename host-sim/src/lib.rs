//! Rota's simulator: the youBot, its URG, its GP9 and its wheel controllers, emulated byte for byte.
//!
//! - [`world`]: worlds (`.toml` scenes, Moving AI `.map` grids, BARN `.csv` cylinders), ray casting
//!   and footprint collision checks.
//! - [`devices`]: the emulated URG-04LX (SCIP 2.0), GP9 (binary packets) and TMCM-1632 wheel
//!   controllers (process data and TMCL), each speaking only bytes through `rota-protocol`.
//! - [`ethercat`]: the base as an emulated EtherCAT segment (KR-845 + four TMCM-1632 software
//!   ESCs over [`devices::base::SimBase`]) that ethercrab drives in process.
//! - [`link`]: in-memory byte links between the firmware and the emulated devices, and the taps
//!   that observe them and the base link.
//! - [`physics`]: the true robot's motion and what its sensors measure (runner and serve).
//! - [`picture`]: PNG/SVG pictures of a mission (world, map, trajectory, waypoints).
//! - [`noise`]: seeded sensor noise models (`--noise none|datasheet`).
//! - [`rng`]: the one seeded random number generator (splitmix64).
//! - [`stack`]: runs the firmware on a thread with a stack its maps fit in.
//! - [`metrics`]: the estimator's pose error and the map's quality against the simulated truth.
//! - [`rig`]: the firmware's assembly for a mission (spec, planner, controller config, goal, map).
//! - [`runner`]: the lockstep mission runner behind `rota-sim run`.
//! - [`serve`]: the emulated devices in real time on ptys, TCP and a Unix socket (`rota-sim serve`).
//! - [`capture`]: capture files (every byte on every link, `rota-sim run --capture`).
//! - [`replay`]: replays a capture into the firmware and compares its bytes (`rota-sim replay`).
//! - [`urglog`]: maps real URG-04LX logs through the firmware's driver and grid (`rota-sim map`).
//! - [`progress`]: progress on stderr, a bar on a terminal, plain lines on a pipe.
//! - [`files`]: reads files named by inputs (worlds, captures) only if regular and bounded.
//! - [`truth`]: the youBot's body, its URG mount and WGS-84 geodesy, declared here from the
//!   datasheets rather than taken from the firmware under test.
#![deny(missing_docs)]

pub mod capture;
pub mod devices;
pub mod ethercat;
pub mod faults;
pub mod files;
pub mod link;
pub mod metrics;
pub mod noise;
pub mod physics;
pub mod picture;
pub mod progress;
pub mod replay;
pub mod rig;
pub mod rng;
pub mod runner;
pub mod serve;
pub mod stack;
pub mod truth;
pub mod urglog;
pub mod world;
