//! The links between the firmware and the simulated devices, and the taps that observe them.
//!
//! - [`byte`]: in-memory serial byte links (URG, GP9) with a byte [`Tap`].
//! - [`base_tap`]: a [`rota_firmware::drivers::base::BaseLink`] middleware reporting every base
//!   transaction to a [`BaseTap`].
//!
//! Every byte and transaction can be observed on its way through, which is how capture files are
//! written ([`LinkTaps`]).

pub mod base_tap;
pub mod byte;

pub use base_tap::{BaseTap, TappedBase};
pub use byte::{ByteLink, DevicePort, Direction, HostPort, Never, Tap};

use std::sync::atomic::AtomicU64;
use std::sync::Arc;

/// Observers for the three links' bytes (for capture files).
pub struct LinkTaps {
    /// URG link.
    pub urg: Box<dyn Tap + Send>,
    /// GP9 link.
    pub gp9: Box<dyn Tap + Send>,
    /// Base link (process-data exchanges and mailbox transactions).
    pub base: Box<dyn BaseTap + Send>,
    /// Simulated time, µs: set at the start of every cycle, so taps can stamp what they see.
    pub clock: Arc<AtomicU64>,
}
