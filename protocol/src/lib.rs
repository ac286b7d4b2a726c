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
//!
//! ```
//! use rota_protocol::gp9::{Address, PacketRepr};
//! use rota_protocol::scip::{Reply, ReplyFramer, Request, Status};
//!
//! // SCIP: parse a host request line, then frame and check the sensor's reply (docs/scip.md §2).
//! let request = Request::parse(b"BM").unwrap();
//! let mut line = [0u8; 8];
//! let n = request.emit(&mut line).unwrap();
//! assert_eq!(&line[..n], b"BM\n");
//! let mut framer: ReplyFramer = ReplyFramer::new();
//! let mut whole = None;
//! for &b in b"BM\n02R\n\n" {
//!     if let Some(reply) = framer.push(b).unwrap() {
//!         whole = Some(reply.to_vec());
//!     }
//! }
//! let bytes = whole.unwrap();
//! let reply = Reply::parse(&bytes).unwrap();
//! assert_eq!(reply.echo(), b"BM");
//! assert_eq!(reply.status(), rota_protocol::scip::StatusLine::Scip2(Status::Command(2)));
//!
//! // GP9: a health read request, byte for byte as docs/gp9.md §1 lists it.
//! let mut buf = [0u8; 16];
//! let n = PacketRepr::read(Address::Health).emit_into(&mut buf).unwrap();
//! assert_eq!(&buf[..n], &[0x73, 0x6E, 0x70, 0x00, 0x55, 0x01, 0xA6]);
//! ```
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]

#[macro_use]
mod macros;

pub mod gp9;
pub mod scip;
pub mod youbot;
