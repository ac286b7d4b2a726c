//! The emulated segment behind the `rota` program's EtherCAT master: frames in, replies out, on
//! the calling thread (lockstep, deterministic), or shared with a bus thread through a mutex.

use super::segment::{Delivery, YoubotSegment};
use rota::ethercat::FrameWire;
use std::sync::{Arc, Mutex};

impl FrameWire for YoubotSegment {
    fn transfer(&mut self, frame: &[u8], reply: &mut Vec<u8>) -> bool {
        // A malformed frame is dropped and counted by the segment, as a real ESC ignores it.
        matches!(self.process_frame(frame, reply), Ok(Delivery::Replied))
    }
}

/// A segment shared between a bus thread (`rota::ethercat::EthercatBase`) and a test or
/// simulation that advances its wheels and injects faults.
#[derive(Clone)]
pub struct SharedSegment(pub Arc<Mutex<YoubotSegment>>);

impl FrameWire for SharedSegment {
    fn transfer(&mut self, frame: &[u8], reply: &mut Vec<u8>) -> bool {
        match self.0.lock() {
            Ok(mut s) => s.transfer(frame, reply),
            // A panicked holder: the bus goes silent, as a dead segment would.
            Err(_) => false,
        }
    }
}
