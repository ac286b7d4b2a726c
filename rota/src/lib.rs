//! `rota`: Rota's navigation controller as a Linux program for the youBot's onboard PC.
//!
//! The firmware (`rota-firmware`, no_std) does all the navigation; this crate gives it real
//! devices and a clock:
//! - [`hostio`]: non-blocking `embedded-hal-nb` serial ports over `serialport` (URG, GP9);
//! - [`simbase`]: the base over `rota-sim serve`'s Unix socket (`--base sim:PATH`);
//! - [`ethercat`]: the real base over EtherCAT with ethercrab (`--base ethercat:IFACE`);
//! - [`config`]: the TOML configuration file, range-checked;
//! - [`mission`]: the control loop and its exit codes;
//! - [`logger`]: levelled log lines on stderr.
//!
//! The binary (`src/main.rs`) parses the command line and ties these together.

pub mod config;
pub mod ethercat;
pub mod hostio;
pub mod logger;
pub mod mission;
pub mod simbase;
