//! Rota's navigation controller for the KUKA youBot: from laser scans and poses to wheel
//! velocities, in fixed memory.
//!
//! Layers, bottom up (parsing apart from state machines apart from I/O):
//! - [`time`], [`geometry`]: time passed in by the caller; points, poses, the sensor mount.
//! - [`drivers`]: sans-IO state machines for the URG, the GP9 and the youBot base; bytes come and go
//!   through `embedded-hal-nb` serial traits and the [`drivers::base::BaseLink`] trait.
//! - [`estimate`]: pose estimation, fusing GP9 position and heading with wheel odometry.
//! - [`map`]: the occupancy grid and the derived clearance grid, kept incrementally.
//! - [`plan`]: the planners behind one trait (`thesis` and the default `clearway`).
//! - [`nav`]: the navigation state machine and velocity control.
//! - [`controller`]: `Controller::poll(now, ...)`, one call per cycle tying it all together.
//!
//! With default features off the crate is `#![no_std]` and uses no heap: every size is a constant
//! or a const generic.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod controller;
pub mod drivers;
pub mod estimate;
pub mod geometry;
pub mod map;
pub mod nav;
pub mod plan;
pub mod time;
