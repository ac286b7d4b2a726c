//! An emulated youBot base EtherCAT segment that a real master (ethercrab 0.7.1) brings to OP
//! in process: the KR-845 power board and four TMCM-1632 wheel controllers as software ESCs,
//! the wheels' process data and raw-TMCL mailboxes wired to [`SimBase`](crate::devices::base::SimBase).
//!
//! - [`frame`]: EtherCAT frame and datagram views (checked, panic-free) and [`FrameError`].
//! - [`esc`]: one software ESC: registers, process RAM, SII interface, SyncManagers, FMMUs,
//!   AL state machine, command semantics and working counters.
//! - [`sii`]: the devices' SII images (identity, mailbox, categories, checksum).
//! - [`segment`]: the bus (KR-845 then four TMCMs), frame in → reply out, fault hooks.
//! - [`wire`]: the segment as the `rota` program's [`FrameWire`](rota::ethercat::FrameWire), so
//!   its EtherCAT master (`rota::ethercat`) drives it exactly as it drives a real base.
//! - [`inproc`]: ethercrab's `PduTx`/`PduRx` pumped through a segment, as a future or a
//!   blocking loop.
//!
//! What is taken from public driver sources and what is our assumption is listed in
//! `docs/ethercat-emulation.md`. In short: the bus order, names, process-data layouts, raw TMCL
//! over SM0/SM1 and the bring-up sequence follow youbot_driver/SOEM (docs/youbot.md §1); the SII
//! contents (vendor/product codes, mailbox addresses and sizes, the 32-byte TxPDO, no CoE) are
//! ours until a real wheel's SII is dumped.

pub mod esc;
pub mod frame;
pub mod inproc;
pub mod raw;
pub mod segment;
pub mod sii;
pub mod wire;

pub use esc::{AlStatus, Esc, EscConfig};
pub use frame::FrameError;
pub use inproc::{InProcessLink, SegmentCell};
pub use segment::{
    wheel_device, Delivery, SegmentCounters, YoubotSegment, DEVICES, POWER_BOARD, WHEELS,
};
