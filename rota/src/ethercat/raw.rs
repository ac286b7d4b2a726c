//! A raw `AF_PACKET`/`SOCK_RAW` socket bound to one network interface for EtherCAT's ethertype
//! 0x88A4 (Linux, `CAP_NET_RAW`), and [`RawWire`]: the bus over it for the master, one frame at a
//! time, each matched to its own reply.
//!
//! Why not ethercrab's own `tx_rx_task`: when a reply comes back after its PDU has timed out
//! (a thread stalled for a few milliseconds on a loaded PC), ethercrab 0.7.1's task fails to
//! decode it and ends for good, and the base is lost until `rota` restarts. [`RawWire`] waits for
//! the reply carrying the sent frame's PDU index and drops anything else (a late reply to an
//! earlier frame, another master's traffic), so a late frame costs one retry, never the bus.
//! `rota-sim serve --base-ethercat` uses the same socket for the emulated segment's side.

use super::wire::FrameWire;
use std::ffi::CString;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::time::{Duration, Instant};

/// EtherCAT's ethertype.
pub const ETHERTYPE_ETHERCAT: u16 = 0x88A4;
/// How long one receive waits by default before its caller looks at the clock or a stop flag
/// again ([`RawSocket::open_with_timeout`] sets another).
pub const RECV_TIMEOUT: Duration = Duration::from_millis(50);
/// Largest frame handled, bytes (an Ethernet frame without FCS is at most 1514; longer ones are
/// dropped as truncated).
pub const MAX_FRAME: usize = 2048;

/// Why a raw socket could not be opened.
#[derive(Debug)]
pub enum RawSocketError {
    /// The interface name is empty, too long (IFNAMSIZ) or contains a NUL byte.
    BadName(String),
    /// No interface of that name.
    NoSuchInterface(String),
    /// The interface exists but is administratively down.
    Down(String),
    /// The process lacks `CAP_NET_RAW`.
    PermissionDenied(String),
    /// Anything else the kernel refused.
    Os {
        /// Interface name.
        iface: String,
        /// What was being done.
        what: &'static str,
        /// The kernel's answer.
        error: io::Error,
    },
}

impl core::fmt::Display for RawSocketError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::BadName(n) => write!(
                f,
                "`{n}` is not a network interface name (1 to 15 bytes, no NUL)"
            ),
            Self::NoSuchInterface(n) => write!(
                f,
                "no network interface `{n}` (see `ip link`; for a loopback test create a veth pair: \
                 ip link add vethA type veth peer name vethB)"
            ),
            Self::Down(n) => write!(f, "network interface `{n}` is down (ip link set {n} up)"),
            Self::PermissionDenied(n) => write!(
                f,
                "cannot open a raw socket on `{n}`: needs CAP_NET_RAW (run as root, or \
                 setcap cap_net_raw=pe on the binary)"
            ),
            Self::Os { iface, what, error } => write!(f, "{iface}: {what}: {error}"),
        }
    }
}

impl std::error::Error for RawSocketError {}

/// A raw packet socket bound to one interface, receiving and sending whole Ethernet frames of
/// ethertype 0x88A4. Receives time out after [`RECV_TIMEOUT`].
#[derive(Debug)]
pub struct RawSocket {
    fd: OwnedFd,
    ifindex: u32,
    iface: String,
}

/// One received frame's metadata.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received {
    /// Bytes of the frame in the buffer.
    pub len: usize,
    /// The frame was longer than the buffer (its tail is missing).
    pub truncated: bool,
    /// The frame is one this host sent (`PACKET_OUTGOING`).
    pub outgoing: bool,
}

impl RawSocket {
    /// Opens a raw socket on `iface` for ethertype 0x88A4, receives waiting [`RECV_TIMEOUT`].
    pub fn open(iface: &str) -> Result<Self, RawSocketError> {
        Self::open_with_timeout(iface, RECV_TIMEOUT)
    }

    /// Opens a raw socket on `iface` whose receives wait at most `recv_timeout` (at least 1 µs).
    pub fn open_with_timeout(iface: &str, recv_timeout: Duration) -> Result<Self, RawSocketError> {
        let recv_timeout = recv_timeout.max(Duration::from_micros(1));
        if iface.is_empty() || iface.len() >= libc::IFNAMSIZ {
            return Err(RawSocketError::BadName(iface.into()));
        }
        let name = CString::new(iface).map_err(|_| RawSocketError::BadName(iface.into()))?;
        // SAFETY: `name` is a valid NUL-terminated string for the duration of the call.
        let ifindex = unsafe { libc::if_nametoindex(name.as_ptr()) };
        if ifindex == 0 {
            return Err(RawSocketError::NoSuchInterface(iface.into()));
        }
        let os = |what: &'static str, error: io::Error| RawSocketError::Os {
            iface: iface.into(),
            what,
            error,
        };
        let proto = ETHERTYPE_ETHERCAT.to_be();
        // SAFETY: plain system call; the result is checked.
        let raw = unsafe {
            libc::socket(
                libc::AF_PACKET,
                libc::SOCK_RAW | libc::SOCK_CLOEXEC,
                i32::from(proto),
            )
        };
        if raw < 0 {
            let e = io::Error::last_os_error();
            return Err(match e.raw_os_error() {
                Some(libc::EPERM) | Some(libc::EACCES) => {
                    RawSocketError::PermissionDenied(iface.into())
                }
                _ => os("socket(AF_PACKET, SOCK_RAW)", e),
            });
        }
        // SAFETY: `raw` is a fresh descriptor that nothing else owns.
        let fd = unsafe { OwnedFd::from_raw_fd(raw) };

        let up = interface_is_up(&fd, &name).map_err(|e| os("SIOCGIFFLAGS", e))?;
        if !up {
            return Err(RawSocketError::Down(iface.into()));
        }

        // SAFETY: sockaddr_ll is plain data; all-zero is a valid value.
        let mut sll: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
        sll.sll_family = libc::AF_PACKET as u16;
        sll.sll_protocol = proto;
        sll.sll_ifindex = ifindex as i32;
        // SAFETY: `sll` is a valid sockaddr_ll and the length matches it.
        let r = unsafe {
            libc::bind(
                fd.as_raw_fd(),
                (&sll as *const libc::sockaddr_ll).cast(),
                std::mem::size_of::<libc::sockaddr_ll>() as libc::socklen_t,
            )
        };
        if r < 0 {
            return Err(os("bind", io::Error::last_os_error()));
        }
        let tv = libc::timeval {
            // `as _`: the field types differ between glibc and musl (and musl's change size).
            tv_sec: recv_timeout.as_secs() as _,
            tv_usec: recv_timeout.subsec_micros() as _,
        };
        // SAFETY: `tv` is a valid timeval and the length matches it.
        let r = unsafe {
            libc::setsockopt(
                fd.as_raw_fd(),
                libc::SOL_SOCKET,
                libc::SO_RCVTIMEO,
                (&tv as *const libc::timeval).cast(),
                std::mem::size_of::<libc::timeval>() as libc::socklen_t,
            )
        };
        if r < 0 {
            return Err(os("SO_RCVTIMEO", io::Error::last_os_error()));
        }
        Ok(Self {
            fd,
            ifindex,
            iface: iface.into(),
        })
    }

    /// The interface's name.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    /// The interface's index.
    pub fn ifindex(&self) -> u32 {
        self.ifindex
    }

    /// Waits up to the socket's receive timeout for a frame; `Ok(None)` when none came (or a
    /// signal interrupted the wait).
    pub fn recv(&self, buf: &mut [u8]) -> io::Result<Option<Received>> {
        // SAFETY: as in `open`.
        let mut from: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
        let mut from_len = std::mem::size_of::<libc::sockaddr_ll>() as libc::socklen_t;
        // SAFETY: `buf` is valid for `buf.len()` bytes, `from`/`from_len` describe a valid
        // sockaddr_ll; MSG_TRUNC makes the call return the frame's real length.
        let n = unsafe {
            libc::recvfrom(
                self.fd.as_raw_fd(),
                buf.as_mut_ptr().cast(),
                buf.len(),
                libc::MSG_TRUNC,
                (&mut from as *mut libc::sockaddr_ll).cast(),
                &mut from_len,
            )
        };
        if n < 0 {
            let e = io::Error::last_os_error();
            return match e.kind() {
                io::ErrorKind::WouldBlock
                | io::ErrorKind::TimedOut
                | io::ErrorKind::Interrupted => Ok(None),
                _ => Err(e),
            };
        }
        let n = n as usize;
        Ok(Some(Received {
            len: n.min(buf.len()),
            truncated: n > buf.len(),
            outgoing: from.sll_pkttype == libc::PACKET_OUTGOING,
        }))
    }

    /// Sends one whole Ethernet frame (header included) out of the interface.
    pub fn send(&self, frame: &[u8]) -> io::Result<()> {
        loop {
            // SAFETY: `frame` is valid for `frame.len()` bytes.
            let n =
                unsafe { libc::send(self.fd.as_raw_fd(), frame.as_ptr().cast(), frame.len(), 0) };
            if n >= 0 {
                return Ok(());
            }
            let e = io::Error::last_os_error();
            if e.kind() != io::ErrorKind::Interrupted {
                return Err(e);
            }
        }
    }
}

fn interface_is_up(fd: &OwnedFd, name: &CString) -> io::Result<bool> {
    // SAFETY: ifreq is plain data; all-zero is a valid value.
    let mut req: libc::ifreq = unsafe { std::mem::zeroed() };
    for (d, s) in req.ifr_name.iter_mut().zip(name.as_bytes()) {
        *d = *s as libc::c_char;
    }
    // SAFETY: SIOCGIFFLAGS reads the NUL-terminated name (checked shorter than IFNAMSIZ in
    // `open`) and writes the flags into `req`.
    let r = unsafe { libc::ioctl(fd.as_raw_fd(), libc::SIOCGIFFLAGS as _, &mut req) };
    if r < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: after SIOCGIFFLAGS the union holds the flags.
    let flags = unsafe { req.ifr_ifru.ifru_flags };
    Ok(flags & libc::IFF_UP as libc::c_short != 0)
}

/// True when `frame` is a reply (its source MAC has the U/L bit set) or too short to carry an
/// Ethernet header: not something a master sent.
pub fn is_reply_or_runt(frame: &[u8]) -> bool {
    // Destination MAC 0..6, source MAC 6..12, ethertype 12..14.
    frame.len() < 14 || frame.get(6).is_none_or(|b| b & 0x02 != 0)
}

/// Asks the scheduler to run the calling thread before ordinary ones (`SCHED_FIFO`, priority
/// [`RESPONDER_PRIORITY`]): `rota`'s bus thread (a stall of it is what loses frames) and
/// `rota-sim serve`'s responder (as a real ESC answers in hardware time whatever else the host
/// does). Needs `CAP_SYS_NICE` (root has it); the error says why not otherwise. Both threads
/// only wake for EtherCAT frames or their cycle and spend microseconds on each.
pub fn run_before_ordinary_threads() -> io::Result<()> {
    // SAFETY: sched_param is plain data; all-zero is valid (musl's has more fields than glibc's).
    let mut param: libc::sched_param = unsafe { std::mem::zeroed() };
    param.sched_priority = RESPONDER_PRIORITY;
    // SAFETY: `param` is a valid sched_param; pthread_self is always a valid thread.
    let r = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::from_raw_os_error(r))
    }
}

/// Real-time priority of the bus threads (1..=99; low: above every ordinary thread, below the
/// kernel's own real-time threads).
pub const RESPONDER_PRIORITY: i32 = 10;

/// The Ethernet header, then EtherCAT's 2-byte header: the first datagram's PDU index is at 17.
const FIRST_PDU_INDEX: usize = 17;

/// The bus over a [`RawSocket`], for the master's pump ([`super::wire::pump`]): sends one frame
/// and waits up to its reply timeout for the reply with the same first PDU index.
pub struct RawWire {
    socket: RawSocket,
    reply_timeout: Duration,
    buf: Vec<u8>,
    /// Frames received and dropped while waiting: late replies, frames of others.
    pub dropped: u64,
    /// Frames sent whose reply did not come in time.
    pub unanswered: u64,
}

impl RawWire {
    /// Opens `iface`; each frame waits at most `reply_timeout` for its reply (keep it below the
    /// master's PDU timeout, so the master's retry is what follows a lost frame).
    pub fn open(iface: &str, reply_timeout: Duration) -> Result<Self, RawSocketError> {
        Ok(Self {
            socket: RawSocket::open_with_timeout(iface, Duration::from_micros(500))?,
            reply_timeout,
            buf: vec![0; MAX_FRAME],
            dropped: 0,
            unanswered: 0,
        })
    }
}

/// True when `frame` is the reply to `sent`: an EtherCAT frame from a SubDevice (source MAC with
/// the U/L bit, which the first ESC sets) carrying the same first PDU index.
pub fn is_reply_to(frame: &[u8], sent: &[u8]) -> bool {
    let ethercat = frame.get(12..14) == Some(&ETHERTYPE_ETHERCAT.to_be_bytes()[..]);
    let from_subdevice = frame.get(6).is_some_and(|b| b & 0x02 != 0);
    let index = sent.get(FIRST_PDU_INDEX);
    ethercat && from_subdevice && index.is_some() && frame.get(FIRST_PDU_INDEX) == index
}

impl FrameWire for RawWire {
    fn transfer(&mut self, frame: &[u8], reply: &mut Vec<u8>) -> bool {
        if self.socket.send(frame).is_err() {
            self.unanswered += 1;
            return false;
        }
        let deadline = Instant::now() + self.reply_timeout;
        while Instant::now() < deadline {
            match self.socket.recv(&mut self.buf) {
                Ok(Some(r)) if !r.outgoing && !r.truncated => {
                    let got = &self.buf[..r.len];
                    if is_reply_to(got, frame) {
                        reply.clear();
                        reply.extend_from_slice(got);
                        return true;
                    }
                    self.dropped += 1;
                }
                Ok(_) => {}
                Err(_) => break,
            }
        }
        self.unanswered += 1;
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(src0: u8, index: u8) -> Vec<u8> {
        let mut f = vec![0u8; 32];
        f[6] = src0;
        f[12..14].copy_from_slice(&[0x88, 0xA4]);
        f[FIRST_PDU_INDEX] = index;
        f
    }

    #[test]
    fn only_the_subdevices_reply_with_the_same_index_is_taken() {
        let sent = frame(0x10, 7);
        assert!(is_reply_to(&frame(0x12, 7), &sent));
        assert!(
            !is_reply_to(&frame(0x12, 6), &sent),
            "a late reply to another frame"
        );
        assert!(!is_reply_to(&frame(0x10, 7), &sent), "our own frame echoed");
        let mut ip = frame(0x12, 7);
        ip[12..14].copy_from_slice(&[0x08, 0x00]);
        assert!(!is_reply_to(&ip, &sent));
        assert!(!is_reply_to(&[0x12; 10], &sent), "a runt");
    }

    #[test]
    fn bad_or_missing_interfaces_are_named() {
        assert!(matches!(
            RawSocket::open(""),
            Err(RawSocketError::BadName(_))
        ));
        assert!(matches!(
            RawSocket::open("a-name-longer-than-15"),
            Err(RawSocketError::BadName(_))
        ));
        assert!(matches!(
            RawSocket::open("no\0such"),
            Err(RawSocketError::BadName(_))
        ));
        let e = RawSocket::open("rotanosuch0").unwrap_err();
        assert!(matches!(e, RawSocketError::NoSuchInterface(_)), "{e}");
        assert!(e.to_string().contains("rotanosuch0"));
    }
}
