//! EtherCAT frames through something in this process rather than a network card: ethercrab's
//! `PduTx`/`PduRx` pair pumped by hand (the hooks ethercrab's own replay tests use).

use core::future::poll_fn;
use core::task::Poll;
use ethercrab::{PduRx, PduTx};

/// Carries one whole Ethernet frame to an EtherCAT segment and back.
pub trait FrameWire {
    /// Sends `frame` (Ethernet II, ethertype 0x88A4) through the segment; on return `reply`
    /// holds the frame as it came back. False if the frame was lost (nothing came back).
    fn transfer(&mut self, frame: &[u8], reply: &mut Vec<u8>) -> bool;
}

impl<W: FrameWire + ?Sized> FrameWire for Box<W> {
    fn transfer(&mut self, frame: &[u8], reply: &mut Vec<u8>) -> bool {
        (**self).transfer(frame, reply)
    }
}

/// Moves every frame ethercrab queues through `wire` and hands the replies back; never
/// completes (run it beside the bus future with `futures_lite::future::or`). Everything happens
/// on the polling thread, so with an emulated segment the exchange is deterministic.
pub async fn pump<T>(
    tx: &mut PduTx<'static>,
    rx: &mut PduRx<'static>,
    wire: &mut dyn FrameWire,
) -> T {
    let mut reply = Vec::with_capacity(1600);
    poll_fn(|cx| {
        tx.replace_waker(cx.waker());
        while let Some(frame) = tx.next_sendable_frame() {
            let mut answered = false;
            let sent = frame.send_blocking(|bytes| {
                answered = wire.transfer(bytes, &mut reply);
                Ok(bytes.len())
            });
            if sent.is_ok() && answered {
                // A reply ethercrab cannot match (damaged, unknown index) is dropped by it; the
                // waiting PDU then times out as on a real bus.
                let _ = rx.receive_frame(&reply);
            }
        }
        Poll::Pending
    })
    .await
}
