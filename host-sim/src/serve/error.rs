//! [`ServeError`]: why `serve` could not start, with what it was doing when it failed.

use crate::ethercat::raw::RawSocketError;
use std::fmt;
use std::io;
use std::path::PathBuf;

/// What went wrong while setting up a pseudo-terminal.
#[derive(Debug)]
pub enum PtyError {
    /// `openpty` failed.
    Open(serialport::Error),
    /// Its master could not be given a zero timeout.
    Timeout(serialport::Error),
    /// Its master could not be made non-blocking.
    NonBlocking(nix::errno::Errno),
    /// The slave has no `/dev/pts/N` name to link to.
    Unnamed,
}

impl fmt::Display for PtyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Open(e) => write!(f, "cannot open a pseudo-terminal: {e}"),
            Self::Timeout(e) => write!(f, "pseudo-terminal: {e}"),
            Self::NonBlocking(e) => write!(f, "pseudo-terminal: {e}"),
            Self::Unnamed => f.write_str("pseudo-terminal without a name"),
        }
    }
}

/// The file-system or socket call that failed, for [`ServeError::Io`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IoStep {
    /// Binding a listener (TCP address or Unix socket path).
    Listen,
    /// Configuring a listener just bound (non-blocking, local address).
    Configure,
    /// Removing a stale symlink or socket file.
    Remove,
    /// Creating the pty's symlink.
    CreateLink,
}

/// Errors that stop `serve` from starting (nothing is served then, and what was created on the
/// file system is removed).
#[derive(Debug)]
pub enum ServeError {
    /// `duration_s` is not a number of seconds a `Duration` holds (NaN, negative, 1e300).
    BadDuration {
        /// The value given, seconds.
        seconds: f64,
    },
    /// A pseudo-terminal could not be set up.
    Pty(PtyError),
    /// An I/O call failed.
    Io {
        /// What `serve` was doing.
        step: IoStep,
        /// The path or address it was doing it on.
        target: String,
        /// The error.
        error: io::Error,
    },
    /// `path` exists and is not a `expected` (a symlink or a socket), so it is not replaced.
    NotReplaceable {
        /// The path.
        path: PathBuf,
        /// What would have been replaced: `symlink` or `socket`.
        expected: &'static str,
    },
    /// Another live server answers on the base socket at `path`.
    SocketInUse {
        /// The socket's path.
        path: PathBuf,
    },
    /// Whether another server answers on the socket at `path` could not be told.
    SocketUnknown {
        /// The socket's path.
        path: PathBuf,
        /// Why the test connection failed.
        error: io::Error,
    },
    /// The EtherCAT raw socket could not be opened.
    Ethercat(RawSocketError),
    /// The EtherCAT responder thread could not be started.
    EthercatThread(io::Error),
}

impl ServeError {
    /// An [`ServeError::Io`] of `step` on `target`.
    pub(super) fn io(step: IoStep, target: impl fmt::Display) -> impl FnOnce(io::Error) -> Self {
        let target = target.to_string();
        move |error| Self::Io {
            step,
            target,
            error,
        }
    }
}

impl fmt::Display for ServeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadDuration { seconds } => {
                write!(f, "the duration must be a number of seconds, got {seconds}")
            }
            Self::Pty(e) => e.fmt(f),
            Self::Io {
                step,
                target,
                error,
            } => match step {
                IoStep::Listen => write!(f, "cannot listen on {target}: {error}"),
                IoStep::CreateLink => write!(f, "cannot create {target}: {error}"),
                IoStep::Configure | IoStep::Remove => write!(f, "{target}: {error}"),
            },
            Self::NotReplaceable { path, expected } => write!(
                f,
                "{} exists and is not a {expected}; not replacing it",
                path.display()
            ),
            Self::SocketInUse { path } => write!(
                f,
                "{} is in use: another server answers on it; not replacing it",
                path.display()
            ),
            Self::SocketUnknown { path, error } => write!(
                f,
                "{}: cannot tell whether another server uses it ({error}); not replacing it",
                path.display()
            ),
            Self::Ethercat(e) => write!(f, "--base-ethercat: {e}"),
            Self::EthercatThread(e) => write!(f, "--base-ethercat: cannot start its thread: {e}"),
        }
    }
}

impl std::error::Error for ServeError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Pty(PtyError::Open(e) | PtyError::Timeout(e)) => Some(e),
            Self::Pty(PtyError::NonBlocking(e)) => Some(e),
            Self::Io { error, .. } | Self::SocketUnknown { error, .. } => Some(error),
            Self::Ethercat(e) => Some(e),
            Self::EthercatThread(e) => Some(e),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_read_as_before_the_enum() {
        let e = ServeError::io(IoStep::Listen, "127.0.0.1:1")(io::Error::other("busy"));
        assert_eq!(e.to_string(), "cannot listen on 127.0.0.1:1: busy");
        let e = ServeError::NotReplaceable {
            path: "/tmp/x".into(),
            expected: "socket",
        };
        assert_eq!(
            e.to_string(),
            "/tmp/x exists and is not a socket; not replacing it"
        );
        assert!(ServeError::SocketInUse {
            path: "/tmp/x".into()
        }
        .to_string()
        .contains("in use"));
        assert_eq!(
            ServeError::BadDuration { seconds: -1.0 }.to_string(),
            "the duration must be a number of seconds, got -1"
        );
    }
}
