//! The in-process transport between ethercrab and a [`YoubotSegment`]: no NIC, no root, no
//! threads required.
//!
//! ethercrab's `PduStorage::try_split` gives a `PduTx` (frames to send) and a `PduRx` (where
//! replies go). [`InProcessLink`] takes both; each pump takes every sendable frame
//! (`PduTx::next_sendable_frame` → `SendableFrame::send_blocking`), runs it through the
//! segment and hands the reply to `PduRx::receive_frame`, the same hooks ethercrab's own replay
//! tests use. A lost frame (fault injection) or a malformed one gets no reply; ethercrab then
//! times out on it after `Timeouts::pdu` of wall-clock time.
//!
//! Two ways to drive it:
//! - [`InProcessLink::run`]: a future to `zip`/`or` with ethercrab's futures on one
//!   single-threaded executor (`futures_lite::future::block_on`). Frames are answered inside the
//!   poll that finds them, so the simulation is lockstep and deterministic: the only wall-clock
//!   dependence is ethercrab's own timeouts, which fire only when a frame is really lost.
//! - [`InProcessLink::run_blocking`] on a thread of its own, with the segment in a `Mutex`
//!   (`Arc<Mutex<YoubotSegment>>`), for a master that runs on another thread.
//!
//! The segment is reached through [`SegmentCell`] so the test or simulator can keep using it
//! between awaits (advance time, inject faults): the pump borrows it only inside its own poll
//! and never blocks on it (if it is busy the pump yields and tries again).

use core::future::{poll_fn, Future};
use core::task::Poll;
use std::cell::RefCell;
use std::rc::Rc;
use std::sync::{Arc, Mutex};

use ethercrab::error::Error;
use ethercrab::{PduRx, PduTx};

use super::segment::{Delivery, YoubotSegment};

/// Shared access to a segment without blocking: `None` when someone else holds it now.
pub trait SegmentCell {
    /// Runs `f` on the segment unless it is borrowed or locked elsewhere.
    fn try_with<R>(&self, f: impl FnOnce(&mut YoubotSegment) -> R) -> Option<R>;
}

impl SegmentCell for RefCell<YoubotSegment> {
    fn try_with<R>(&self, f: impl FnOnce(&mut YoubotSegment) -> R) -> Option<R> {
        self.try_borrow_mut().ok().map(|mut s| f(&mut s))
    }
}

impl SegmentCell for Mutex<YoubotSegment> {
    fn try_with<R>(&self, f: impl FnOnce(&mut YoubotSegment) -> R) -> Option<R> {
        match self.try_lock() {
            Ok(mut s) => Some(f(&mut s)),
            Err(std::sync::TryLockError::Poisoned(p)) => Some(f(&mut p.into_inner())),
            Err(std::sync::TryLockError::WouldBlock) => None,
        }
    }
}

impl<T: SegmentCell + ?Sized> SegmentCell for &T {
    fn try_with<R>(&self, f: impl FnOnce(&mut YoubotSegment) -> R) -> Option<R> {
        (**self).try_with(f)
    }
}

impl<T: SegmentCell + ?Sized> SegmentCell for Rc<T> {
    fn try_with<R>(&self, f: impl FnOnce(&mut YoubotSegment) -> R) -> Option<R> {
        (**self).try_with(f)
    }
}

impl<T: SegmentCell + ?Sized> SegmentCell for Arc<T> {
    fn try_with<R>(&self, f: impl FnOnce(&mut YoubotSegment) -> R) -> Option<R> {
        (**self).try_with(f)
    }
}

/// ethercrab's TX/RX handles wired to an emulated segment.
pub struct InProcessLink<'sto> {
    tx: PduTx<'sto>,
    rx: PduRx<'sto>,
    sent: Vec<u8>,
    reply: Vec<u8>,
}

impl<'sto> InProcessLink<'sto> {
    /// Takes the handles from `PduStorage::try_split`.
    pub fn new(tx: PduTx<'sto>, rx: PduRx<'sto>) -> Self {
        Self {
            tx,
            rx,
            sent: Vec::with_capacity(1536),
            reply: Vec::with_capacity(1536),
        }
    }

    /// Sends every frame ethercrab has ready through `segment` and hands back the replies;
    /// returns how many frames were sent. Errors are ethercrab's (a frame it could not hand
    /// out or take back).
    pub fn pump(&mut self, segment: &mut YoubotSegment) -> Result<usize, Error> {
        let mut sent = 0;
        while let Some(frame) = self.tx.next_sendable_frame() {
            let buf = &mut self.sent;
            buf.clear();
            frame.send_blocking(|bytes| {
                buf.extend_from_slice(bytes);
                Ok(bytes.len())
            })?;
            sent += 1;
            if let Ok(Delivery::Replied) = segment.process_frame(&self.sent, &mut self.reply) {
                self.rx.receive_frame(&self.reply)?;
            }
        }
        Ok(sent)
    }

    /// Pumps whenever ethercrab has frames, until the master releases the PDU loop
    /// (`MainDevice::release_all`); then gives the handles back.
    pub fn run<S: SegmentCell>(
        mut self,
        segment: S,
    ) -> impl Future<Output = Result<(PduTx<'sto>, PduRx<'sto>), Error>> {
        let mut failed = None;
        async move {
            poll_fn(|cx| {
                self.tx.replace_waker(cx.waker());
                if self.tx.should_exit() {
                    return Poll::Ready(());
                }
                match segment.try_with(|s| self.pump(s)) {
                    Some(Ok(_)) => Poll::Pending,
                    Some(Err(e)) => {
                        failed = Some(e);
                        Poll::Ready(())
                    }
                    None => {
                        // The segment is in use right now: come back.
                        cx.waker().wake_by_ref();
                        Poll::Pending
                    }
                }
            })
            .await;
            match failed {
                Some(e) => Err(e),
                None => Ok((self.tx.release(), self.rx.release())),
            }
        }
    }

    /// [`run`](Self::run) on the calling thread until the master releases the PDU loop.
    pub fn run_blocking<S: SegmentCell>(
        self,
        segment: S,
    ) -> Result<(PduTx<'sto>, PduRx<'sto>), Error> {
        futures_lite::future::block_on(self.run(segment))
    }
}
