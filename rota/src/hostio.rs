//! A non-blocking `embedded-hal-nb` serial port over any `std::io` port (a `serialport`
//! `TTYPort` with a zero timeout on the robot).
//!
//! The drivers read byte by byte until `WouldBlock` and write byte by byte; both go through
//! buffers here so a cycle costs one `read` and one `write` system call per port, not one per
//! byte. Output is pushed out by [`PortIo::pump`], which the main loop calls after every
//! `Controller::poll` (and by `flush`), so nothing waits for a driver to flush.

use embedded_hal_nb::nb;
use embedded_hal_nb::serial::{self, ErrorKind, ErrorType};
use std::io::{self, Read, Write};

/// Receive buffer, bytes: more than one URG scan message line arrives per read anyway.
const RX_LEN: usize = 4096;
/// Most output kept while the port does not take it, bytes; past that `write` says `WouldBlock`.
const TX_MAX: usize = 4096;

/// Why a port operation failed (the `std::io` error's kind; [`io::ErrorKind`] is `Copy`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PortError(pub io::ErrorKind);

impl std::fmt::Display for PortError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "serial port: {}", self.0)
    }
}

impl std::error::Error for PortError {}

impl serial::Error for PortError {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}

/// See the module docs.
pub struct PortIo<P> {
    port: P,
    rx: Box<[u8; RX_LEN]>,
    rx_pos: usize,
    rx_len: usize,
    tx: Vec<u8>,
}

impl<P: Read + Write> PortIo<P> {
    /// Wraps `port`, which must not block (zero timeout or non-blocking mode).
    pub fn new(port: P) -> Self {
        Self {
            port,
            rx: Box::new([0; RX_LEN]),
            rx_pos: 0,
            rx_len: 0,
            tx: Vec::with_capacity(TX_MAX),
        }
    }

    /// Writes as much queued output as the port takes now.
    pub fn pump(&mut self) -> Result<(), PortError> {
        while !self.tx.is_empty() {
            match self.port.write(&self.tx) {
                Ok(0) => return Err(PortError(io::ErrorKind::WriteZero)),
                Ok(n) => {
                    self.tx.drain(..n);
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) if is_would_block(&e) => return Ok(()),
                Err(e) => return Err(PortError(e.kind())),
            }
        }
        Ok(())
    }

    /// Bytes queued and not yet written.
    #[cfg(test)]
    pub fn pending(&self) -> usize {
        self.tx.len()
    }
}

fn is_would_block(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
    )
}

impl<P> ErrorType for PortIo<P> {
    type Error = PortError;
}

impl<P: Read + Write> serial::Read<u8> for PortIo<P> {
    fn read(&mut self) -> nb::Result<u8, PortError> {
        if self.rx_pos >= self.rx_len {
            self.rx_pos = 0;
            self.rx_len = 0;
            match self.port.read(&mut self.rx[..]) {
                // End of file on a serial port only means "nothing now".
                Ok(0) => return Err(nb::Error::WouldBlock),
                Ok(n) => self.rx_len = n.min(RX_LEN),
                Err(e) if is_would_block(&e) || e.kind() == io::ErrorKind::Interrupted => {
                    return Err(nb::Error::WouldBlock)
                }
                Err(e) => return Err(nb::Error::Other(PortError(e.kind()))),
            }
        }
        let b = self
            .rx
            .get(self.rx_pos)
            .copied()
            .ok_or(nb::Error::WouldBlock)?;
        self.rx_pos += 1;
        Ok(b)
    }
}

impl<P: Read + Write> serial::Write<u8> for PortIo<P> {
    fn write(&mut self, word: u8) -> nb::Result<(), PortError> {
        if self.tx.len() >= TX_MAX {
            self.pump().map_err(nb::Error::Other)?;
            if self.tx.len() >= TX_MAX {
                return Err(nb::Error::WouldBlock);
            }
        }
        self.tx.push(word);
        Ok(())
    }

    fn flush(&mut self) -> nb::Result<(), PortError> {
        self.pump().map_err(nb::Error::Other)?;
        if self.tx.is_empty() {
            Ok(())
        } else {
            Err(nb::Error::WouldBlock)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_hal_nb::serial::{Read as _, Write as _};

    /// A port that hands out its input in the chunks given and takes at most `take` bytes per
    /// write.
    struct Scripted {
        chunks: Vec<Vec<u8>>,
        written: Vec<u8>,
        take: usize,
    }

    impl Read for Scripted {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            if self.chunks.is_empty() {
                return Err(io::ErrorKind::TimedOut.into());
            }
            let c = self.chunks.remove(0);
            buf[..c.len()].copy_from_slice(&c);
            Ok(c.len())
        }
    }

    impl Write for Scripted {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.take == 0 {
                return Err(io::ErrorKind::WouldBlock.into());
            }
            let n = buf.len().min(self.take);
            self.written.extend_from_slice(&buf[..n]);
            Ok(n)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn reads_across_chunks_then_would_block() {
        let mut p = PortIo::new(Scripted {
            chunks: vec![b"QT".to_vec(), b"\n".to_vec()],
            written: vec![],
            take: 8,
        });
        assert_eq!(p.read(), Ok(b'Q'));
        assert_eq!(p.read(), Ok(b'T'));
        assert_eq!(p.read(), Ok(b'\n'));
        assert_eq!(p.read(), Err(nb::Error::WouldBlock));
    }

    #[test]
    fn writes_are_queued_until_pumped_and_survive_short_writes() {
        let mut p = PortIo::new(Scripted {
            chunks: vec![],
            written: vec![],
            take: 3,
        });
        for &b in b"PP\nVV\n" {
            p.write(b).unwrap();
        }
        assert!(p.port.written.is_empty(), "nothing leaves before pump");
        p.pump().unwrap();
        assert_eq!(p.port.written, b"PP\nVV\n");
        assert_eq!(p.pending(), 0);
        p.port.take = 0;
        p.write(b'X').unwrap();
        assert_eq!(p.flush(), Err(nb::Error::WouldBlock));
        assert_eq!(p.pending(), 1);
    }
}
