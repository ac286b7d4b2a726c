//! `--base ethercat:IFACE`: the youBot base over EtherCAT, with ethercrab as the MainDevice.
//!
//! - [`bus`]: the segment (bring-up to OP, one process-data cycle, one raw TMCL transaction),
//!   async and independent of how frames travel;
//! - [`wire`]: frames through something in this process instead of a network card (an emulated
//!   segment; no root, deterministic);
//! - [`raw`]: the network card: a raw socket, each frame matched to its own reply;
//! - [`link`]: the firmware's [`BaseLink`](rota_firmware::drivers::base::BaseLink) over the bus,
//!   either cycled by its own thread every 1–4 ms (the robot) or one cycle per `exchange` call
//!   (lockstep simulation).
//!
//! What is taken from the public youBot driver and what is still an assumption is listed in
//! docs/ethercat.md.

pub mod bus;
pub mod link;
pub mod raw;
pub mod wire;

pub use bus::{SegmentInfo, YoubotBus};
pub use link::{EthercatBase, LockstepBase};
pub use wire::FrameWire;

use rota_firmware::drivers::base::Wheel;
use std::fmt;

/// Why the EtherCAT base failed or was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EthercatError {
    /// The network interface could not be opened for raw EtherCAT frames.
    Interface {
        /// Interface name.
        iface: String,
        /// What the OS said.
        kind: std::io::ErrorKind,
    },
    /// ethercrab reported an error (a lost frame, an EEPROM or state-transition failure, ...).
    Bus(ethercrab::error::Error),
    /// The segment is not a youBot base: not exactly four wheel controllers.
    NotAYoubot {
        /// Wheel controllers found.
        wheels: usize,
        /// Every SubDevice's name, bus order.
        names: String,
    },
    /// A wheel's process data is not 5 output bytes and at least 16 input bytes.
    ProcessData {
        /// The wheel.
        wheel: Wheel,
        /// Input bytes found.
        inputs: usize,
        /// Output bytes found.
        outputs: usize,
    },
    /// A wheel's mailbox is not usable for raw TMCL.
    Mailbox {
        /// The wheel.
        wheel: Wheel,
        /// What is wrong.
        what: &'static str,
    },
    /// No TMCL reply in time.
    MailboxTimeout {
        /// The wheel.
        wheel: Wheel,
    },
    /// A SubDevice is not in OP (it dropped to SAFE-OP, or never got there).
    NotOperational {
        /// Group index of the first SubDevice not in OP.
        subdevice: usize,
        /// Its state.
        state: String,
    },
    /// The process-data frame came back with the wrong working counter (a SubDevice missing or
    /// not exchanging).
    WorkingCounter {
        /// What a good cycle returns.
        expected: u16,
        /// What came back.
        received: u16,
    },
    /// No good process-data cycle for this many cycles in a row.
    Lost {
        /// Cycles missed.
        missed: u32,
    },
    /// The bus thread has ended.
    Stopped,
}

impl fmt::Display for EthercatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Interface { iface, kind } => match kind {
                std::io::ErrorKind::PermissionDenied => write!(
                    f,
                    "cannot open {iface} for raw EtherCAT frames: permission denied (run as root, \
                     or give the binary the capability: setcap cap_net_raw=pe rota)"
                ),
                std::io::ErrorKind::NotFound => write!(f, "no network interface `{iface}`"),
                std::io::ErrorKind::NetworkDown => {
                    write!(f, "network interface `{iface}` is down (ip link set {iface} up)")
                }
                k => write!(f, "cannot open network interface `{iface}`: {k}"),
            },
            Self::Bus(e) => write!(f, "EtherCAT: {e}"),
            Self::NotAYoubot { wheels, names } => write!(
                f,
                "the EtherCAT segment is not a youBot base: {wheels} wheel controllers \
                 (TMCM-1632/TMCM-174) instead of 4; SubDevices: [{names}]"
            ),
            Self::ProcessData {
                wheel,
                inputs,
                outputs,
            } => write!(
                f,
                "{wheel} wheel: {outputs} output and {inputs} input bytes (expected 5 and at least 16)"
            ),
            Self::Mailbox { wheel, what } => write!(f, "{wheel} wheel: {what}"),
            Self::MailboxTimeout { wheel } => write!(f, "{wheel} wheel: no TMCL reply in time"),
            Self::NotOperational { subdevice, state } => {
                write!(f, "SubDevice {subdevice} is in {state}, not OP")
            }
            Self::WorkingCounter { expected, received } => {
                write!(f, "working counter {received}, expected {expected}")
            }
            Self::Lost { missed } => write!(f, "{missed} process-data cycles lost in a row"),
            Self::Stopped => f.write_str("the EtherCAT thread has stopped"),
        }
    }
}

impl std::error::Error for EthercatError {}
