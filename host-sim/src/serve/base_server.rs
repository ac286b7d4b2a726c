//! The base-socket server: a thread per client answering its frames ([`super::base_socket`])
//! at once on the shared wheels, one owner of the wheels at a time.

use super::base_socket;
use super::limits::{BASE_IO_SLICE, BASE_WRITE_LIMIT, MAX_ACCEPTS_PER_TICK, MAX_BASE_CLIENTS};
use super::sim::lock;
use crate::devices::base::SimBase;
use crate::ethercat::YoubotSegment;
use rota_firmware::drivers::base::BaseLink;
use std::io::{self, ErrorKind, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

/// The base-socket listener and its client threads.
pub(super) struct BaseServer {
    listener: Option<UnixListener>,
    shared: Arc<BaseShared>,
    threads: Vec<JoinHandle<()>>,
    next_client_id: u64,
}

impl BaseServer {
    /// Serves `listener` (if any) on the wheels of `segment`; threads end once `stop` is set.
    pub(super) fn new(
        listener: Option<UnixListener>,
        segment: &Arc<Mutex<YoubotSegment>>,
        stop: &Arc<AtomicBool>,
    ) -> Self {
        Self {
            listener,
            shared: Arc::new(BaseShared {
                segment: segment.clone(),
                owner: Mutex::new(None),
                stop: stop.clone(),
            }),
            threads: Vec::new(),
            next_client_id: 0,
        }
    }

    /// Takes the connections waiting (at most [`MAX_ACCEPTS_PER_TICK`]), each on its own
    /// thread; past [`MAX_BASE_CLIENTS`] live clients a new one is refused.
    pub(super) fn accept(&mut self) {
        let Some(l) = &self.listener else {
            return;
        };
        for _ in 0..MAX_ACCEPTS_PER_TICK {
            let Ok((stream, _)) = l.accept() else {
                break;
            };
            self.threads.retain(|h| !h.is_finished());
            if self.threads.len() >= MAX_BASE_CLIENTS {
                refuse_base_client(stream);
                continue;
            }
            self.next_client_id += 1;
            let (id, shared) = (self.next_client_id, self.shared.clone());
            if let Ok(h) = std::thread::Builder::new()
                .name("base-socket".into())
                .spawn(move || serve_base_client(stream, id, &shared))
            {
                self.threads.push(h);
            }
        }
    }

    /// Waits for every client thread (the caller has set the stop flag) and closes the
    /// listener.
    pub(super) fn join(self) {
        // Every socket thread waits at most BASE_IO_SLICE before it sees the stop.
        for h in self.threads {
            let _ = h.join();
        }
    }
}

/// What the base-socket threads share.
struct BaseShared {
    segment: Arc<Mutex<YoubotSegment>>,
    /// The connection that owns the wheels: its id and a handle to see whether it hung up.
    owner: Mutex<Option<(u64, UnixStream)>>,
    stop: Arc<AtomicBool>,
}

impl BaseShared {
    /// Whether connection `id` may command the wheels; takes them when nobody owns them or
    /// the owner's client has hung up (its thread may not have noticed yet).
    fn claim(&self, id: u64, stream: &UnixStream) -> bool {
        let mut owner = self.owner.lock().unwrap_or_else(|p| p.into_inner());
        match &*owner {
            Some((o, _)) if *o == id => return true,
            Some((_, s)) if !peer_hung_up(s) => return false,
            _ => {}
        }
        *owner = stream.try_clone().ok().map(|s| (id, s));
        owner.is_some()
    }

    fn release(&self, id: u64) {
        let mut owner = self.owner.lock().unwrap_or_else(|p| p.into_inner());
        if owner.as_ref().is_some_and(|(o, _)| *o == id) {
            *owner = None;
        }
    }
}

/// Whether the client at the other end of `s` closed its side.
fn peer_hung_up(s: &UnixStream) -> bool {
    use std::os::fd::AsRawFd;
    let mut p = libc::pollfd {
        fd: s.as_raw_fd(),
        events: libc::POLLRDHUP,
        revents: 0,
    };
    // SAFETY: one valid pollfd, zero timeout.
    let n = unsafe { libc::poll(&mut p, 1, 0) };
    n > 0 && p.revents & (libc::POLLRDHUP | libc::POLLHUP | libc::POLLERR) != 0
}

/// Tells a connection past [`MAX_BASE_CLIENTS`] why it is closed, without waiting for it.
fn refuse_base_client(stream: UnixStream) {
    let mut msg = Vec::with_capacity(4);
    base_socket::frame(
        base_socket::ERROR,
        &[base_socket::ErrorCode::TooManyClients.to_byte()],
        &mut msg,
    );
    if stream.set_nonblocking(true).is_ok() {
        let _ = (&stream).write(&msg);
    }
}

/// Answers one base-socket client until it leaves, a frame is unusable, a reply is not taken
/// within [`BASE_WRITE_LIMIT`], or `shared.stop` is set.
fn serve_base_client(stream: UnixStream, id: u64, shared: &BaseShared) {
    answer_base_client(&stream, id, shared);
    shared.release(id);
}

fn answer_base_client(mut stream: &UnixStream, id: u64, shared: &BaseShared) {
    let stop = &*shared.stop;
    // Blocking with short timeouts both ways, so `stop` is seen and a client that does not
    // read cannot hold the thread.
    if stream.set_nonblocking(false).is_err()
        || stream.set_read_timeout(Some(BASE_IO_SLICE)).is_err()
        || stream.set_write_timeout(Some(BASE_IO_SLICE)).is_err()
    {
        return;
    }
    let mut header = [0u8; base_socket::HEADER_LEN];
    let mut payload = [0u8; base_socket::MAX_PAYLOAD];
    let mut reply = Vec::with_capacity(128);
    while !stop.load(Ordering::Relaxed) {
        match read_exact_or_stop(&mut stream, &mut header, stop) {
            Ok(true) => {}
            _ => return,
        }
        let len = usize::from(u16::from_le_bytes([header[1], header[2]]));
        let Some(body) = payload.get_mut(..len) else {
            return;
        };
        match read_exact_or_stop(&mut stream, body, stop) {
            Ok(true) => {}
            _ => return,
        }
        reply.clear();
        let reaches_wheels = matches!(header[0], base_socket::EXCHANGE | base_socket::MAILBOX);
        if reaches_wheels && !shared.claim(id, stream) {
            base_socket::frame(
                base_socket::ERROR,
                &[base_socket::ErrorCode::NotOwner.to_byte()],
                &mut reply,
            );
        } else {
            answer_request(
                header[0],
                body,
                lock(&shared.segment).base_mut(),
                &mut reply,
            );
        }
        if !write_or_give_up(&mut stream, &reply, stop) {
            return;
        }
    }
}

/// Writes all of `bytes` unless [`BASE_WRITE_LIMIT`] passes first or `stop` is set; false then
/// (the stream is out of step and must be closed) and on a write error.
fn write_or_give_up<W: Write>(w: &mut W, bytes: &[u8], stop: &AtomicBool) -> bool {
    let give_up = Instant::now() + BASE_WRITE_LIMIT;
    let mut sent = 0;
    while sent < bytes.len() {
        if stop.load(Ordering::Relaxed) || Instant::now() >= give_up {
            return false;
        }
        match w.write(&bytes[sent..]) {
            Ok(0) => return false,
            Ok(n) => sent += n,
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) => {}
            Err(_) => return false,
        }
    }
    true
}

/// Computes the reply to one base-socket request.
fn answer_request(kind: u8, body: &[u8], base: &mut SimBase, reply: &mut Vec<u8>) {
    use base_socket::*;
    use rota_firmware::drivers::base::{LinkError, Wheel};
    let error = |code: ErrorCode, reply: &mut Vec<u8>| frame(ERROR, &[code.to_byte()], reply);
    let link_error = |e: LinkError<_>, reply: &mut Vec<u8>| {
        let code = match e {
            LinkError::MailboxTimeout => ErrorCode::MailboxTimeout,
            _ => ErrorCode::NotOperational,
        };
        error(code, reply)
    };
    match kind {
        EXCHANGE => {
            let Ok(flat) = <&[u8; EXCHANGE_LEN]>::try_from(body) else {
                return error(ErrorCode::BadLength, reply);
            };
            let mut commands = [[0u8; 5]; 4];
            for (c, chunk) in commands.iter_mut().zip(flat.chunks_exact(5)) {
                c.copy_from_slice(chunk);
            }
            let mut statuses = [[0u8; 16]; 4];
            match base.exchange(&commands, &mut statuses) {
                Ok(()) => frame(EXCHANGE_REPLY, statuses.as_flattened(), reply),
                Err(e) => link_error(e, reply),
            }
        }
        MAILBOX => {
            let Some((&number, rest)) = body.split_first() else {
                return error(ErrorCode::BadLength, reply);
            };
            let Ok(request) = <&[u8; 8]>::try_from(rest) else {
                return error(ErrorCode::BadLength, reply);
            };
            let Some(wheel) = Wheel::from_index(usize::from(number)) else {
                return error(ErrorCode::InvalidWheel, reply);
            };
            match base.mailbox(wheel, request) {
                Ok(answer) => frame(MAILBOX_REPLY, &answer, reply),
                Err(e) => link_error(e, reply),
            }
        }
        _ => error(ErrorCode::UnknownType, reply),
    }
}

/// `read_exact` that gives up when `stop` is set; Ok(false) on a clean end of stream.
fn read_exact_or_stop<R: Read>(r: &mut R, buf: &mut [u8], stop: &AtomicBool) -> io::Result<bool> {
    let mut got = 0;
    while got < buf.len() {
        if stop.load(Ordering::Relaxed) {
            return Ok(false);
        }
        match r.read(&mut buf[got..]) {
            Ok(0) => return Ok(false),
            Ok(n) => got += n,
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) => {}
            Err(e) => return Err(e),
        }
    }
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::devices::base::SimBaseConfig;

    fn decode(reply: &[u8]) -> (u8, Vec<u8>) {
        assert!(reply.len() >= 3, "reply too short: {reply:?}");
        let len = usize::from(u16::from_le_bytes([reply[1], reply[2]]));
        assert_eq!(
            reply.len(),
            3 + len,
            "length field disagrees with the reply"
        );
        (reply[0], reply[3..].to_vec())
    }

    #[test]
    fn exchange_answers_four_statuses_and_bad_requests_get_errors() {
        let mut base = SimBase::new(SimBaseConfig::default());
        let mut reply = Vec::new();
        // Velocity mode (2), setpoint 0, on every wheel.
        let cmd = [0u8, 0, 0, 0, 2].repeat(4);
        answer_request(0x01, &cmd, &mut base, &mut reply);
        let (kind, body) = decode(&reply);
        assert_eq!(kind, 0x81);
        assert_eq!(body.len(), 64);

        reply.clear();
        answer_request(0x01, &cmd[..19], &mut base, &mut reply);
        assert_eq!(decode(&reply), (0xFF, vec![2]));
        reply.clear();
        answer_request(0x07, &[], &mut base, &mut reply);
        assert_eq!(decode(&reply), (0xFF, vec![1]));
        reply.clear();
        let mut req = vec![4u8];
        req.extend_from_slice(&[0, 136, 0, 0, 0, 0, 0, 0]);
        answer_request(0x02, &req, &mut base, &mut reply);
        assert_eq!(decode(&reply), (0xFF, vec![3]), "wheel 4 does not exist");
    }

    #[test]
    fn mailbox_reaches_the_wheel() {
        let mut base = SimBase::new(SimBaseConfig::default());
        let mut reply = Vec::new();
        // Wheel 0; TMCL request: module 0 (drive), opcode 136 (firmware version), type 0,
        // motor 0, value 0 (docs/youbot.md §1.7).
        let req = [0u8, 0, 136, 0, 0, 0, 0, 0, 0];
        answer_request(0x02, &req, &mut base, &mut reply);
        let (kind, body) = decode(&reply);
        assert_eq!(kind, 0x82);
        assert_eq!(body.len(), 8);
        // TMCL 136 answers with the firmware string `<type>V<version>` in all 8 bytes
        // (docs/youbot.md §1.1), not a status/opcode reply.
        assert_eq!(&body[..], b"1632V200", "{body:?}");
    }
}
