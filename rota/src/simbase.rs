//! `--base sim:PATH`: the base's process data and TMCL mailbox over `rota-sim serve`'s Unix
//! socket (docs/base-socket.md).
//!
//! Each message: 1 type byte, a little-endian u16 payload length, the payload. Exchange
//! (0x01): 4 × 5 command bytes → reply 0x81 with 4 × 16 status bytes. Mailbox (0x02): wheel
//! index + 8 TMCL bytes → reply 0x82 with 8 bytes. Error reply 0xFF: one code byte. The
//! constants are re-declared here on purpose: this is the client's reading of the document,
//! checked against the server by the end-to-end test.
//!
//! A request that times out leaves the stream out of step (the late reply would answer the next
//! request), so the connection is dropped and made again on the next call.

use rota_firmware::drivers::base::{BaseLink, LinkError, Wheel, STATUS_LEN, WHEELS};
use rota_protocol::youbot::WHEEL_COMMAND_LEN;
use std::io::{self, Read, Write};
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::time::Duration;

const EXCHANGE: u8 = 0x01;
const MAILBOX: u8 = 0x02;
const EXCHANGE_REPLY: u8 = 0x81;
const MAILBOX_REPLY: u8 = 0x82;
const ERROR: u8 = 0xFF;
const ERR_MAILBOX_TIMEOUT: u8 = 4;
const ERR_NOT_OPERATIONAL: u8 = 5;
const ERR_NOT_OWNER: u8 = 6;
const ERR_TOO_MANY_CLIENTS: u8 = 7;

/// How long one request may take before the link counts as failed.
const REPLY_TIMEOUT: Duration = Duration::from_millis(100);

/// Why a socket transaction failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimLinkError {
    /// The socket failed (or is not connected and could not be reconnected).
    Io(io::ErrorKind),
    /// The server replied with an error code this client does not map (among them 3, "invalid
    /// wheel": the client only sends the numbers of [`Wheel`], so that code means the server
    /// disagrees with docs/base-socket.md).
    Server(u8),
    /// Another client owns the wheels (error 6): this one may not command them.
    NotOwner,
    /// The server has all the clients it takes (error 7) and closed this connection.
    TooManyClients,
    /// The reply had the wrong type or length.
    BadReply {
        /// Type byte received.
        kind: u8,
        /// Payload length received.
        len: u16,
    },
}

impl std::fmt::Display for SimLinkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            SimLinkError::Io(kind) => write!(f, "base socket: {kind}"),
            SimLinkError::Server(code) => write!(f, "base socket server error {code}"),
            SimLinkError::NotOwner => f.write_str("another client owns the wheels"),
            SimLinkError::TooManyClients => f.write_str("the base socket server is full"),
            SimLinkError::BadReply { kind, len } => {
                write!(
                    f,
                    "base socket reply of type {kind} and {len} bytes is malformed"
                )
            }
        }
    }
}

impl std::error::Error for SimLinkError {}

/// The client (see the module docs).
pub struct SimBaseLink {
    path: PathBuf,
    stream: Option<UnixStream>,
}

impl SimBaseLink {
    /// Connects to the socket at `path`.
    pub fn connect(path: PathBuf) -> io::Result<Self> {
        let stream = Self::open(&path)?;
        Ok(Self {
            path,
            stream: Some(stream),
        })
    }

    fn open(path: &PathBuf) -> io::Result<UnixStream> {
        let s = UnixStream::connect(path)?;
        s.set_read_timeout(Some(REPLY_TIMEOUT))?;
        s.set_write_timeout(Some(REPLY_TIMEOUT))?;
        Ok(s)
    }

    /// One request and its reply; `reply` receives the payload of a reply of type `want`.
    fn transact(
        &mut self,
        kind: u8,
        payload: &[u8],
        want: u8,
        reply: &mut [u8],
    ) -> Result<(), LinkError<SimLinkError>> {
        let io_err = |e: io::Error| LinkError::Transport(SimLinkError::Io(e.kind()));
        if self.stream.is_none() {
            self.stream = Some(Self::open(&self.path).map_err(io_err)?);
        }
        let result = match self.stream.as_mut() {
            Some(s) => Self::roundtrip(s, kind, payload, want, reply),
            None => Err(LinkError::Transport(SimLinkError::Io(
                io::ErrorKind::NotConnected,
            ))),
        };
        if let Err(LinkError::Transport(_)) = result {
            // Out of step or gone: start afresh next time.
            self.stream = None;
        }
        result
    }

    fn roundtrip(
        s: &mut UnixStream,
        kind: u8,
        payload: &[u8],
        want: u8,
        reply: &mut [u8],
    ) -> Result<(), LinkError<SimLinkError>> {
        let io_err = |e: io::Error| LinkError::Transport(SimLinkError::Io(e.kind()));
        let mut frame = [0u8; 3 + 32];
        let len = payload.len().min(32);
        frame[0] = kind;
        frame[1..3].copy_from_slice(&(len as u16).to_le_bytes());
        frame[3..3 + len].copy_from_slice(&payload[..len]);
        s.write_all(&frame[..3 + len]).map_err(io_err)?;
        let mut header = [0u8; 3];
        s.read_exact(&mut header).map_err(io_err)?;
        let got_len = u16::from_le_bytes([header[1], header[2]]);
        let mut body = [0u8; 256];
        let body = body
            .get_mut(..usize::from(got_len))
            .ok_or(LinkError::Transport(SimLinkError::BadReply {
                kind: header[0],
                len: got_len,
            }))?;
        s.read_exact(body).map_err(io_err)?;
        if header[0] == ERROR {
            return Err(match body.first().copied() {
                Some(ERR_MAILBOX_TIMEOUT) => LinkError::MailboxTimeout,
                Some(ERR_NOT_OPERATIONAL) => LinkError::NotOperational,
                Some(ERR_NOT_OWNER) => LinkError::Transport(SimLinkError::NotOwner),
                Some(ERR_TOO_MANY_CLIENTS) => LinkError::Transport(SimLinkError::TooManyClients),
                Some(code) => LinkError::Transport(SimLinkError::Server(code)),
                None => LinkError::Transport(SimLinkError::BadReply {
                    kind: header[0],
                    len: got_len,
                }),
            });
        }
        if header[0] != want || body.len() != reply.len() {
            // A well-framed but unexpected reply: the stream is still in step.
            return Err(LinkError::NotOperational);
        }
        reply.copy_from_slice(body);
        Ok(())
    }
}

impl BaseLink for SimBaseLink {
    type Error = SimLinkError;

    fn exchange(
        &mut self,
        commands: &[[u8; WHEEL_COMMAND_LEN]; WHEELS],
        statuses: &mut [[u8; STATUS_LEN]; WHEELS],
    ) -> Result<(), LinkError<SimLinkError>> {
        let mut out = [0u8; WHEEL_COMMAND_LEN * WHEELS];
        for (chunk, c) in out.chunks_exact_mut(WHEEL_COMMAND_LEN).zip(commands) {
            chunk.copy_from_slice(c);
        }
        let mut back = [0u8; STATUS_LEN * WHEELS];
        self.transact(EXCHANGE, &out, EXCHANGE_REPLY, &mut back)?;
        for (s, chunk) in statuses.iter_mut().zip(back.chunks_exact(STATUS_LEN)) {
            s.copy_from_slice(chunk);
        }
        Ok(())
    }

    fn mailbox(
        &mut self,
        wheel: Wheel,
        request: &[u8; 8],
    ) -> Result<[u8; 8], LinkError<SimLinkError>> {
        let mut out = [0u8; 9];
        out[0] = u8::from(wheel);
        out[1..].copy_from_slice(request);
        let mut back = [0u8; 8];
        self.transact(MAILBOX, &out, MAILBOX_REPLY, &mut back)
            .map(|()| back)
    }
}
