//! The `--base-ethercat` endpoint: one real-time thread answering a master's EtherCAT frames
//! with the emulated segment's replies ([`crate::ethercat::raw`]).

use super::error::ServeError;
use crate::ethercat::raw::{run_before_ordinary_threads, serve_segment, RawCounters, RawSocket};
use crate::ethercat::YoubotSegment;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// The responder thread and what it counts.
pub(super) struct EthercatResponder {
    thread: JoinHandle<()>,
    /// Frames received, replied, dropped; whether the thread got real-time priority.
    pub(super) counters: Arc<RawCounters>,
}

impl EthercatResponder {
    /// Starts answering on `socket` with `segment` until `stop` is set.
    pub(super) fn start(
        socket: RawSocket,
        segment: &Arc<Mutex<YoubotSegment>>,
        stop: &Arc<AtomicBool>,
    ) -> Result<Self, ServeError> {
        let counters = Arc::new(RawCounters::default());
        let (segment, stop, c) = (segment.clone(), stop.clone(), counters.clone());
        let thread = std::thread::Builder::new()
            .name("base-ethercat".into())
            .spawn(move || {
                let realtime = run_before_ordinary_threads().is_ok();
                c.realtime.store(realtime, Ordering::Relaxed);
                serve_segment(&socket, &segment, &stop, &c)
            })
            .map_err(ServeError::EthercatThread)?;
        Ok(Self { thread, counters })
    }

    /// Waits for the thread (the caller has set the stop flag; it sees it within
    /// `RECV_TIMEOUT`) and returns its counters.
    pub(super) fn join(self) -> Arc<RawCounters> {
        let _ = self.thread.join();
        self.counters
    }
}
