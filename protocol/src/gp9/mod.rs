//! CH Robotics binary packets as the GP9 GPS-aided AHRS speaks them (docs/gp9.md §1, §2).
//!
//! Layers:
//! - [`packet_type`]: the PT byte (has-data, batch, batch length, hidden, command-failed).
//! - [`packet`]: the zero-copy [`Packet`] view over `s n p PT ADDR data… CHK_hi CHK_lo` and its
//!   validated [`PacketRepr`], with the 16-bit big-endian sum checksum.
//! - [`registers`]: the register and command addresses ([`Address`]) and typed register values
//!   (COM_SETTINGS, COM_RATES1..7, FILTER_SETTINGS, HEALTH, Euler, quaternion, position …).
//! - [`framer`]: a streaming, fixed-buffer [`Framer`] that cuts packets out of a byte stream of
//!   any chunking and resynchronises on `snp` after junk or a bad checksum.
//!
//! Registers are 32-bit big-endian words; floats are IEEE-754 single precision, big-endian
//! (docs/gp9.md §1 "Data byte order").

pub mod framer;
pub mod packet;
pub mod packet_type;
pub mod registers;

pub use framer::{Frame, Framer, FramerEvent, FramerStats};
pub use packet::{Error, Packet, PacketRepr, RegisterWords};
pub use packet_type::PacketType;
pub use registers::{Address, GpsStatus};

/// The three sync bytes that open every packet: ASCII `snp` (docs/gp9.md §1).
pub const SYNC: [u8; 3] = *b"snp";
/// Bytes before the data section: `s n p PT ADDR`.
pub const HEADER_LEN: usize = 5;
/// Bytes of the trailing checksum.
pub const CHECKSUM_LEN: usize = 2;
/// Bytes of a packet without data (read request, command, COMMAND_COMPLETE / COMMAND_FAILED).
pub const MIN_PACKET_LEN: usize = HEADER_LEN + CHECKSUM_LEN;
/// Largest batch, in registers. The datasheet says 16 but the 4-bit field encodes at most 15
/// (docs/gp9.md §1 "Max batch", inconsistency 4).
pub const MAX_BATCH_LEN: usize = 15;
/// Bytes of one register.
pub const REGISTER_LEN: usize = 4;
/// Longest legal packet, bytes: a 15-register batch (7 + 60).
pub const MAX_PACKET_LEN: usize = MIN_PACKET_LEN + MAX_BATCH_LEN * REGISTER_LEN;

/// The packet checksum: unsigned 16-bit sum of every byte given (docs/gp9.md §1 "Checksum"; the sum
/// of a 65-byte prefix cannot wrap, but wrapping arithmetic keeps hostile lengths panic-free).
pub fn checksum(bytes: &[u8]) -> u16 {
    bytes
        .iter()
        .fold(0u16, |acc, &b| acc.wrapping_add(u16::from(b)))
}

/// Whether a packet whose checksum field says `sent` is accepted where `computed` was summed:
/// equality, or anything under `cfg(fuzzing)` (cargo-fuzz builds), so a fuzzer reaches the
/// drivers' state machines behind the check. Normal builds and tests always compare.
pub(crate) const fn checksum_accepted(sent: u16, computed: u16) -> bool {
    cfg!(fuzzing) || sent == computed
}
