//! The emulated segment on a real network interface: a raw `AF_PACKET`/`SOCK_RAW` socket bound to
//! one interface for EtherCAT's ethertype 0x88A4, so a master on the other end of the wire (a
//! veth peer, a USB NIC looped to this one) brings the emulated youBot up as it would the robot.
//!
//! [`RawSocket`] is the socket (Linux only, `CAP_NET_RAW`); [`serve_segment`] is the loop that
//! answers every frame a master sent with the segment's reply. A frame is one a master sent when
//! it is not our own outgoing copy (`sll_pkttype == PACKET_OUTGOING`) and its source MAC does
//! not have the locally-administered (U/L) bit 0x02 set in its first byte: the segment sets that
//! bit in every reply, as a real first ESC does, so replies, ours or another segment's, are
//! never answered again.

use super::segment::{Delivery, YoubotSegment};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;

pub use rota::ethercat::raw::{
    is_reply_or_runt, run_before_ordinary_threads, RawSocket, RawSocketError, Received,
    ETHERTYPE_ETHERCAT, MAX_FRAME, RECV_TIMEOUT, RESPONDER_PRIORITY,
};

/// What [`serve_segment`] has done, readable while it runs.
#[derive(Debug, Default)]
pub struct RawCounters {
    /// Frames received that a master sent (not ours, not replies).
    pub received: AtomicU64,
    /// Replies sent.
    pub replied: AtomicU64,
    /// Frames received that were refused: malformed, truncated, or lost by fault injection.
    pub dropped: AtomicU64,
    /// Receive or send calls the kernel failed.
    pub io_errors: AtomicU64,
    /// The responder thread runs before ordinary threads ([`run_before_ordinary_threads`]).
    pub realtime: AtomicBool,
}

/// Answers every frame a master sends on `socket` with `segment`'s reply until `stop` is set.
/// The segment is locked only while it processes a frame. Never panics on what arrives.
pub fn serve_segment(
    socket: &RawSocket,
    segment: &Mutex<YoubotSegment>,
    stop: &AtomicBool,
    counters: &RawCounters,
) {
    let mut buf = vec![0u8; MAX_FRAME];
    let mut reply = Vec::with_capacity(MAX_FRAME);
    while !stop.load(Ordering::Relaxed) {
        let got = match socket.recv(&mut buf) {
            Ok(Some(r)) => r,
            Ok(None) => continue,
            Err(_) => {
                counters.io_errors.fetch_add(1, Ordering::Relaxed);
                // A failing socket (interface removed): do not spin.
                std::thread::sleep(RECV_TIMEOUT);
                continue;
            }
        };
        let frame = &buf[..got.len];
        if got.outgoing || is_reply_or_runt(frame) {
            continue;
        }
        counters.received.fetch_add(1, Ordering::Relaxed);
        if got.truncated {
            counters.dropped.fetch_add(1, Ordering::Relaxed);
            continue;
        }
        let delivered = {
            // A panicked holder leaves the segment between two frames: still usable.
            let mut seg = segment.lock().unwrap_or_else(|p| p.into_inner());
            seg.process_frame(frame, &mut reply)
        };
        if !matches!(delivered, Ok(Delivery::Replied)) {
            counters.dropped.fetch_add(1, Ordering::Relaxed);
            continue;
        }
        match socket.send(&reply) {
            Ok(()) => counters.replied.fetch_add(1, Ordering::Relaxed),
            Err(_) => counters.io_errors.fetch_add(1, Ordering::Relaxed),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replies_and_runts_are_not_answered() {
        let mut f = [0u8; 60];
        f[6] = 0x10; // ethercrab's 10:10:10:10:10:10
        assert!(!is_reply_or_runt(&f));
        f[6] = 0x12; // the segment's reply
        assert!(is_reply_or_runt(&f));
        assert!(is_reply_or_runt(&f[..5]));
        assert!(is_reply_or_runt(&[0x10; 13]));
        assert!(is_reply_or_runt(&[]));
    }
}
