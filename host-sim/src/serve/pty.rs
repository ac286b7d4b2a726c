//! The devices' pseudo-terminals: a master we read and write without ever blocking, a slave kept
//! open, and the symlink clients open (module docs of [`crate::serve`]).

use super::error::{IoStep, PtyError, ServeError};
use super::limits::{MAX_PENDING, MAX_READ_PER_TICK};
use super::nonblocking::flush_pending;
use std::io::Read;
use std::path::Path;
use std::time::Duration;

/// A device on a pseudo-terminal: the master we read and write, the slave we keep open.
pub(super) struct Pty {
    master: serialport::TTYPort,
    _slave: serialport::TTYPort,
    pending: Vec<u8>,
}

impl Pty {
    /// Opens a pair, makes the master non-blocking and points `link` at the slave; returns
    /// the slave's `/dev/pts/N` name.
    pub(super) fn open(link: &Path) -> Result<(Self, String), ServeError> {
        let (mut master, slave) =
            serialport::TTYPort::pair().map_err(|e| ServeError::Pty(PtyError::Open(e)))?;
        // Zero timeout: reads and writes return at once (TimedOut) instead of waiting.
        use serialport::SerialPort;
        master
            .set_timeout(Duration::ZERO)
            .map_err(|e| ServeError::Pty(PtyError::Timeout(e)))?;
        // And never block inside write(2) either: a blocking tty write waits until all of a
        // chunk fits, which stalls the whole loop once a client stops reading (and SA_RESTART
        // would keep it there through SIGINT).
        {
            use nix::fcntl::{fcntl, FcntlArg, OFlag};
            use std::os::fd::AsRawFd;
            fcntl(master.as_raw_fd(), FcntlArg::F_SETFL(OFlag::O_NONBLOCK))
                .map_err(|e| ServeError::Pty(PtyError::NonBlocking(e)))?;
        }
        let name = slave.name().ok_or(ServeError::Pty(PtyError::Unnamed))?;
        replace_symlink(Path::new(&name), link)?;
        Ok((
            Self {
                master,
                _slave: slave,
                pending: Vec::new(),
            },
            name,
        ))
    }

    /// Reads what the client wrote, up to [`MAX_READ_PER_TICK`] bytes.
    pub(super) fn read_into(&mut self, out: &mut Vec<u8>) {
        let mut buf = [0u8; 1024];
        while out.len() < MAX_READ_PER_TICK {
            match self.master.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => out.extend_from_slice(&buf[..n]),
                // TimedOut: nothing waiting. Anything else (EIO cannot happen while our slave
                // is open): try again next tick.
                Err(_) => break,
            }
        }
    }

    /// Queues `bytes` and writes what the pty takes now.
    pub(super) fn write(&mut self, bytes: &[u8]) {
        queue_output(&mut self.pending, bytes);
        flush_pending(&mut self.master, &mut self.pending);
    }
}

/// Appends `bytes` to a pty's queue, dropping the queue first when it would pass
/// [`MAX_PENDING`] (a serial line nobody reads).
fn queue_output(pending: &mut Vec<u8>, bytes: &[u8]) {
    if pending.len() + bytes.len() > MAX_PENDING {
        pending.clear();
    }
    pending.extend_from_slice(bytes);
}

/// Points `link` at `target`, replacing an old symlink but nothing else.
fn replace_symlink(target: &Path, link: &Path) -> Result<(), ServeError> {
    match std::fs::symlink_metadata(link) {
        Ok(m) if m.file_type().is_symlink() => {
            std::fs::remove_file(link).map_err(ServeError::io(IoStep::Remove, link.display()))?;
        }
        Ok(_) => {
            return Err(ServeError::NotReplaceable {
                path: link.to_path_buf(),
                expected: "symlink",
            })
        }
        Err(_) => {}
    }
    std::os::unix::fs::symlink(target, link)
        .map_err(ServeError::io(IoStep::CreateLink, link.display()))
}
