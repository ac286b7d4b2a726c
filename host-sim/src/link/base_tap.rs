//! Observing the firmware's base link: a [`BaseLink`] middleware that reports every process-data
//! exchange and mailbox transaction, with its result, to a [`BaseTap`] (how capture files record
//! the base).

use rota_firmware::drivers::base::{BaseLink, LinkError, LinkErrorKind, Wheel, STATUS_LEN, WHEELS};
use rota_protocol::youbot::WHEEL_COMMAND_LEN;

/// Observer of base transactions (implemented by the capture writer; see [`TappedBase`]).
pub trait BaseTap {
    /// One process-data exchange and its result.
    fn exchange(
        &mut self,
        commands: &[[u8; WHEEL_COMMAND_LEN]; WHEELS],
        result: Result<&[[u8; STATUS_LEN]; WHEELS], LinkErrorKind>,
    );

    /// One mailbox transaction with `wheel` and its result.
    fn mailbox(&mut self, wheel: Wheel, request: &[u8; 8], result: Result<&[u8; 8], LinkErrorKind>);
}

/// A [`BaseLink`] that reports every transaction to a [`BaseTap`] (when it has one) and
/// otherwise behaves exactly as the link it wraps; it dereferences to that link, so the runner
/// keeps driving the simulated base's physics through it.
pub struct TappedBase<L> {
    inner: L,
    tap: Option<Box<dyn BaseTap + Send>>,
}

impl<L: BaseLink> TappedBase<L> {
    /// Wraps `inner`; with `tap` `None` nothing is recorded.
    pub fn new(inner: L, tap: Option<Box<dyn BaseTap + Send>>) -> Self {
        Self { inner, tap }
    }

    /// The wrapped link.
    pub fn into_inner(self) -> L {
        self.inner
    }
}

impl<L> core::ops::Deref for TappedBase<L> {
    type Target = L;
    fn deref(&self) -> &L {
        &self.inner
    }
}

impl<L> core::ops::DerefMut for TappedBase<L> {
    fn deref_mut(&mut self) -> &mut L {
        &mut self.inner
    }
}

impl<L: BaseLink> BaseLink for TappedBase<L> {
    type Error = L::Error;

    fn exchange(
        &mut self,
        commands: &[[u8; WHEEL_COMMAND_LEN]; WHEELS],
        statuses: &mut [[u8; STATUS_LEN]; WHEELS],
    ) -> Result<(), LinkError<Self::Error>> {
        let r = self.inner.exchange(commands, statuses);
        if let Some(tap) = self.tap.as_mut() {
            match &r {
                Ok(()) => tap.exchange(commands, Ok(statuses)),
                Err(e) => tap.exchange(commands, Err(e.kind())),
            }
        }
        r
    }

    fn mailbox(
        &mut self,
        wheel: Wheel,
        request: &[u8; 8],
    ) -> Result<[u8; 8], LinkError<Self::Error>> {
        let r = self.inner.mailbox(wheel, request);
        if let Some(tap) = self.tap.as_mut() {
            match &r {
                Ok(reply) => tap.mailbox(wheel, request, Ok(reply)),
                Err(e) => tap.mailbox(wheel, request, Err(e.kind())),
            }
        }
        r
    }
}
