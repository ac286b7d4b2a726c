//! Wire formats of the devices Rota talks to, both directions, as typed zero-copy views and
//! encoders over byte slices.
//!
//! - [`scip`]: Hokuyo SCIP 2.0 as the URG-04LX-UG01 speaks it.
//! - [`gp9`]: CH Robotics binary packets as the GP9 speaks them.
//! - [`youbot`]: youBot base process data (wheel command and status) and TMCL mailbox messages.
//!
//! The firmware drives the real devices with this crate and the simulator impersonates them with
//! it. Parsing only: no I/O, no clock, no heap. Nothing here panics on any input: every view has a
//! checked constructor, and every parser returns a small `Copy` error enum that carries numbers.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod gp9;
pub mod scip;
pub mod youbot;
