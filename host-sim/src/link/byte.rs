//! In-memory byte links between the firmware and an emulated serial device.
//!
//! A [`ByteLink`] is a pair of queues. The firmware end ([`HostPort`]) implements
//! `embedded-hal-nb`'s non-blocking `serial::Read<u8>` and `serial::Write<u8>`, exactly what the
//! firmware's drivers take on the robot; the device end ([`DevicePort`]) is read and written in
//! slices by the emulators. Every byte can be observed on its way through ([`Tap`]), which is
//! how capture files are written.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

/// Direction of a byte on a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// From the firmware (host) to the device.
    ToDevice,
    /// From the device to the firmware.
    ToHost,
}

/// An observer of the bytes crossing a link.
pub trait Tap {
    /// Called with each chunk of bytes as it enters the link.
    fn bytes(&mut self, direction: Direction, bytes: &[u8]);
}

#[derive(Default)]
struct Queues {
    to_device: VecDeque<u8>,
    to_host: VecDeque<u8>,
    tap: Option<Box<dyn Tap>>,
}

/// A bidirectional in-memory byte link; split it into its two ends with [`ByteLink::split`].
#[derive(Default)]
pub struct ByteLink {
    inner: Rc<RefCell<Queues>>,
}

impl ByteLink {
    /// A new, empty link.
    pub fn new() -> Self {
        Self::default()
    }

    /// A new link whose bytes are reported to `tap`.
    pub fn with_tap(tap: Box<dyn Tap>) -> Self {
        let link = Self::default();
        link.inner.borrow_mut().tap = Some(tap);
        link
    }

    /// The firmware's end and the device's end.
    pub fn split(self) -> (HostPort, DevicePort) {
        (
            HostPort {
                inner: self.inner.clone(),
            },
            DevicePort { inner: self.inner },
        )
    }
}

/// The firmware's end of a [`ByteLink`]: a non-blocking serial port.
pub struct HostPort {
    inner: Rc<RefCell<Queues>>,
}

/// The device's end of a [`ByteLink`].
pub struct DevicePort {
    inner: Rc<RefCell<Queues>>,
}

impl HostPort {
    /// Bytes waiting for the firmware to read.
    pub fn pending(&self) -> usize {
        self.inner.borrow().to_host.len()
    }
}

impl DevicePort {
    /// Takes every byte the firmware has written so far.
    pub fn read_all(&mut self, out: &mut Vec<u8>) {
        let mut q = self.inner.borrow_mut();
        out.extend(q.to_device.drain(..));
    }

    /// Queues `bytes` for the firmware to read.
    pub fn write(&mut self, bytes: &[u8]) {
        if bytes.is_empty() {
            return;
        }
        let mut q = self.inner.borrow_mut();
        if let Some(tap) = q.tap.as_mut() {
            tap.bytes(Direction::ToHost, bytes);
        }
        q.to_host.extend(bytes.iter().copied());
    }

    /// Bytes the firmware has written that the device has not read yet.
    pub fn pending(&self) -> usize {
        self.inner.borrow().to_device.len()
    }
}

/// The error of an in-memory port: it never fails, so this type has no values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Never {}

impl embedded_hal_nb::serial::Error for Never {
    fn kind(&self) -> embedded_hal_nb::serial::ErrorKind {
        match *self {}
    }
}

impl embedded_hal_nb::serial::ErrorType for HostPort {
    type Error = Never;
}

impl embedded_hal_nb::serial::Read<u8> for HostPort {
    fn read(&mut self) -> embedded_hal_nb::nb::Result<u8, Never> {
        self.inner
            .borrow_mut()
            .to_host
            .pop_front()
            .ok_or(embedded_hal_nb::nb::Error::WouldBlock)
    }
}

impl embedded_hal_nb::serial::Write<u8> for HostPort {
    fn write(&mut self, word: u8) -> embedded_hal_nb::nb::Result<(), Never> {
        let mut q = self.inner.borrow_mut();
        if let Some(tap) = q.tap.as_mut() {
            tap.bytes(Direction::ToDevice, &[word]);
        }
        q.to_device.push_back(word);
        Ok(())
    }

    fn flush(&mut self) -> embedded_hal_nb::nb::Result<(), Never> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_hal_nb::serial::{Read, Write};

    struct Log(Rc<RefCell<Vec<(Direction, u8)>>>);
    impl Tap for Log {
        fn bytes(&mut self, d: Direction, b: &[u8]) {
            self.0.borrow_mut().extend(b.iter().map(|&x| (d, x)));
        }
    }

    #[test]
    fn bytes_cross_in_order_and_are_tapped() {
        let log = Rc::new(RefCell::new(Vec::new()));
        let (mut host, mut dev) = ByteLink::with_tap(Box::new(Log(log.clone()))).split();
        host.write(b'Q').unwrap();
        host.write(b'T').unwrap();
        let mut got = Vec::new();
        dev.read_all(&mut got);
        assert_eq!(got, b"QT");
        dev.write(b"ok");
        assert_eq!(host.read().unwrap(), b'o');
        assert_eq!(host.read().unwrap(), b'k');
        assert!(host.read().is_err());
        assert_eq!(log.borrow().len(), 4);
        assert_eq!(log.borrow()[2], (Direction::ToHost, b'o'));
    }
}
