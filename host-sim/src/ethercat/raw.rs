//! The emulated segment on a real network interface: a raw `AF_PACKET`/`SOCK_RAW` socket bound to
//! one interface for EtherCAT's ethertype 0x88A4, so a master on the other end of the wire (a
//! veth peer, a USB NIC looped to this one) brings the emulated youBot up as it would the robot.
//!
//! [`RawSocket`] is the socket (Linux only, `CAP_NET_RAW`); [`serve_segment`] is the loop that
//! answers every frame a master sent with the segment's reply. A frame is one a master sent when
//! it is not our own outgoing copy (`sll_pkttype == PACKET_OUTGOING`) and its source MAC does
//! not have the locally-administered (U/L) bit 0x02 set in its first byte: the segment sets that
//! bit in every reply, as a real first ESC does, so replies, ours or another segment's, are
//! never answered again.

use super::segment::{Delivery, YoubotSegment};
use std::ffi::CString;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// EtherCAT's ethertype.
pub const ETHERTYPE_ETHERCAT: u16 = 0x88A4;
/// How long one receive waits before the stop flag is looked at again.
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
                 setcap cap_net_raw+ep on the rota-sim binary)"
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
    /// Opens a raw socket on `iface` for ethertype 0x88A4.
    pub fn open(iface: &str) -> Result<Self, RawSocketError> {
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
            tv_sec: RECV_TIMEOUT.as_secs() as libc::time_t,
            tv_usec: RECV_TIMEOUT.subsec_micros() as libc::suseconds_t,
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

    /// Waits up to [`RECV_TIMEOUT`] for a frame; `Ok(None)` when none came (or a signal
    /// interrupted the wait).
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
/// [`RESPONDER_PRIORITY`]), as a real ESC answers in hardware time whatever else the host does;
/// a master's PDU timeout (10 ms in `rota`) then does not depend on the load of a shared
/// machine. Needs `CAP_SYS_NICE` (root has it); the error says why not otherwise. The thread
/// only wakes for EtherCAT frames and spends microseconds on each.
pub fn run_before_ordinary_threads() -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: RESPONDER_PRIORITY,
    };
    // SAFETY: `param` is a valid sched_param; pthread_self is always a valid thread.
    let r = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::from_raw_os_error(r))
    }
}

/// Real-time priority of the responder thread (1..=99; low: above every ordinary thread, below
/// the kernel's own real-time threads).
pub const RESPONDER_PRIORITY: i32 = 10;

/// What [`serve_segment`] has done, readable while it runs.
#[derive(Debug, Default)]
pub struct RawCounters {
    /// Frames received that a master sent (not ours, not replies).
    pub received: AtomicU64,
    /// Replies sent.
    pub replied: AtomicU64,
    /// Frames received that were refused: malformed, truncated, or lost by fault injection.
    pub dropped: AtomicU64,
    /// Receive or send calls the kernel failed.
    pub io_errors: AtomicU64,
    /// The responder thread runs before ordinary threads ([`run_before_ordinary_threads`]).
    pub realtime: AtomicBool,
}

/// Answers every frame a master sends on `socket` with `segment`'s reply until `stop` is set.
/// The segment is locked only while it processes a frame. Never panics on what arrives.
pub fn serve_segment(
    socket: &RawSocket,
    segment: &Mutex<YoubotSegment>,
    stop: &AtomicBool,
    counters: &RawCounters,
) {
    let mut buf = vec![0u8; MAX_FRAME];
    let mut reply = Vec::with_capacity(MAX_FRAME);
    while !stop.load(Ordering::Relaxed) {
        let got = match socket.recv(&mut buf) {
            Ok(Some(r)) => r,
            Ok(None) => continue,
            Err(_) => {
                counters.io_errors.fetch_add(1, Ordering::Relaxed);
                // A failing socket (interface removed): do not spin.
                std::thread::sleep(RECV_TIMEOUT);
                continue;
            }
        };
        let frame = &buf[..got.len];
        if got.outgoing || is_reply_or_runt(frame) {
            continue;
        }
        counters.received.fetch_add(1, Ordering::Relaxed);
        if got.truncated {
            counters.dropped.fetch_add(1, Ordering::Relaxed);
            continue;
        }
        let delivered = {
            // A panicked holder leaves the segment between two frames: still usable.
            let mut seg = segment.lock().unwrap_or_else(|p| p.into_inner());
            seg.process_frame(frame, &mut reply)
        };
        if !matches!(delivered, Ok(Delivery::Replied)) {
            counters.dropped.fetch_add(1, Ordering::Relaxed);
            continue;
        }
        match socket.send(&reply) {
            Ok(()) => counters.replied.fetch_add(1, Ordering::Relaxed),
            Err(_) => counters.io_errors.fetch_add(1, Ordering::Relaxed),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replies_and_runts_are_not_answered() {
        let mut f = [0u8; 60];
        f[6] = 0x10; // ethercrab's 10:10:10:10:10:10
        assert!(!is_reply_or_runt(&f));
        f[6] = 0x12; // the segment's reply
        assert!(is_reply_or_runt(&f));
        assert!(is_reply_or_runt(&f[..5]));
        assert!(is_reply_or_runt(&[0x10; 13]));
        assert!(is_reply_or_runt(&[]));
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
