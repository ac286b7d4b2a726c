//! youBot base wire formats: the per-wheel EtherCAT process data of a Trinamic TMCM-1632 (or
//! TMCM-174) wheel controller and the raw 8-byte TMCL messages it takes in its mailbox
//! (docs/youbot.md §1.2–§1.7).
//!
//! - [`process`]: the 5-byte wheel command (master → wheel) and the wheel status (wheel →
//!   master), controller modes and status flag bits.
//! - [`tmcl`]: TMCL mailbox request and reply, opcodes, reply status codes, the parameter numbers
//!   the base path uses, and the firmware-version string.
//!
//! No-panic contract (as smoltcp's `wire`): views made with `new_checked` never panic in any
//! accessor; `new_unchecked` views are for buffers the caller sized itself (emit targets). Wire
//! codes never fail to convert: unknown values are kept as `Unknown(u8)`.

pub mod process;
pub mod tmcl;

pub use process::{
    ControllerMode, StatusFlags, WheelCommand, WheelCommandRepr, WheelStatus, WheelStatusRepr,
    YoubotDriverTail, WHEEL_COMMAND_LEN, WHEEL_STATUS_CERTAIN_LEN, WHEEL_STATUS_YOUBOT_DRIVER_LEN,
};
pub use tmcl::{
    FirmwareVersion, Opcode, TmclReply, TmclReplyRepr, TmclRequest, TmclRequestRepr, TmclStatus,
    TMCL_LEN,
};

/// Why bytes could not be read as a youBot message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Error {
    /// The buffer is shorter than the message: `expected` bytes needed, `got` present.
    Truncated {
        /// Bytes the message needs.
        expected: usize,
        /// Bytes present.
        got: usize,
    },
    /// A firmware-version reply that is not ASCII `<type>V<version>` (e.g. `1632V200`).
    BadFirmwareString,
}

impl core::fmt::Display for Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Error::Truncated { expected, got } => {
                write!(
                    f,
                    "youBot message truncated: need {expected} bytes, got {got}"
                )
            }
            Error::BadFirmwareString => write!(f, "firmware-version reply is not <type>V<version>"),
        }
    }
}

impl core::error::Error for Error {}

/// Checks that `buffer` holds at least `expected` bytes.
fn check_len(buffer: &[u8], expected: usize) -> Result<(), Error> {
    if buffer.len() < expected {
        Err(Error::Truncated {
            expected,
            got: buffer.len(),
        })
    } else {
        Ok(())
    }
}

/// Reads 4 bytes at `at` from a buffer the caller has length-checked; zero if short, so an
/// unchecked view misused on a short buffer gives garbage, not a panic.
fn read4(buffer: &[u8], at: usize) -> [u8; 4] {
    let mut out = [0u8; 4];
    if let Some(src) = buffer.get(at..at + 4) {
        out.copy_from_slice(src);
    }
    out
}

/// Writes 4 bytes at `at`; silently does nothing on a too-short buffer (see [`read4`]).
fn write4(buffer: &mut [u8], at: usize, bytes: [u8; 4]) {
    if let Some(dst) = buffer.get_mut(at..at + 4) {
        dst.copy_from_slice(&bytes);
    }
}
