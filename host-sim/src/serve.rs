//! `rota-sim serve`: the emulated URG, GP9 and wheel controllers in real time, for programs
//! outside this process (the `rota` program, hokuyolx, rsl-comm-py, urg_c, ...).
//!
//! One thread owns the world, the true robot pose and the serial devices. Every loop (about
//! every [`IO_TICK`]) it reads what clients wrote, lets the physics catch up with the wall clock
//! in fixed [`CYCLE_US`] steps (the runner's physics: the base emulator's `advance`, the mecanum
//! forward kinematics through [`integrate`], the swept footprint check), lets the URG and GP9
//! emulators advance to the wall clock, and writes their output. Replies therefore leave within a
//! few milliseconds, well inside the 140 ms that urg_c/urg_library allow for QT, PP and VV
//! (scip.md §5, §7), and the GP9 keeps broadcasting, which rsl-comm-py needs (gp9.md §4).
//!
//! - URG on a pseudo-terminal (`--urg-pty LINK`) and/or TCP (`--urg-tcp ADDR`); every TCP
//!   connection gets its own emulated sensor, as if each client had its own unit. The loop
//!   never waits for a client: it reads at most [`MAX_READ_PER_TICK`] bytes from each per loop,
//!   and drops a TCP client that lets [`MAX_PENDING`] bytes of output pile up (it does not
//!   read) or that overflows its sensor's request queue
//!   ([`MAX_QUEUED_REQUESTS`](crate::devices::urg::MAX_QUEUED_REQUESTS) waiting for a scan: it
//!   writes GD faster than a URG answers); past [`MAX_TCP_CLIENTS`] a new connection is closed.
//! - GP9 on a pseudo-terminal (`--gp9-pty LINK`).
//! - Wheel controllers on a Unix stream socket (`--base-socket PATH`), one thread per client,
//!   framing in [`base_socket`] (docs/base-socket.md). The socket threads answer at once, under a
//!   lock shared with the physics; the simulated controllers' own EtherCAT timeout (youbot.md
//!   §1.8) stops the wheels when a client goes quiet. At most [`MAX_BASE_CLIENTS`] clients, one
//!   owner of the wheels at a time, and a client that does not take its reply within
//!   [`BASE_WRITE_LIMIT`] is dropped. A live server's socket is never replaced.
//! - The same wheel controllers as an EtherCAT segment on a network interface
//!   (`--base-ethercat IFACE`): one thread with a raw socket answers every EtherCAT frame a
//!   master sends there with the emulated youBot segment's reply ([`crate::ethercat::raw`]), so
//!   the `rota` program's master (`--base ethercat:IFACE`) runs against it over a real wire, e.g.
//!   a veth pair. Needs `CAP_NET_RAW`.
//!
//! Both base endpoints reach one [`YoubotSegment`]: the socket clients call its wheels
//! ([`YoubotSegment::base_mut`]) directly, EtherCAT frames go through its ESCs to the same
//! wheels, and the physics advances them. A client of either therefore drives the one robot.
//!
//! pty handling (platform-notes.md, scip.md §7): the pair from `TTYPort::pair` has a raw slave;
//! the slave stays open for the whole session so the master never reads EIO while no client has
//! the device open; a symlink at the requested path points at `/dev/pts/N` and is removed on exit.
//! Output a client does not read piles up in the pty until the kernel buffer is full; past that,
//! and past [`MAX_PENDING`] bytes of our own queue, output is dropped, as a real serial line
//! drops it when nobody listens.

use crate::devices::base::{SimBase, SimBaseConfig};
use crate::devices::gp9::{Gp9Emulator, Gp9EmulatorConfig, Gp9Reading};
use crate::devices::urg::{UrgEmulator, UrgEmulatorConfig, DEVICE_STEPS};
use crate::ethercat::raw::{run_before_ordinary_threads, serve_segment, RawCounters, RawSocket};
use crate::ethercat::YoubotSegment;
use crate::noise::{Noise, NoiseModel};
use crate::physics::{gp9_reading, measure_scan, ned_yaw, sensor_pose, Step, TrueRobot};
use crate::rig::{CYCLE_US, DEFAULT_HOME};
use crate::world::{Pose, World};
use rota_firmware::drivers::base::BaseLink;
use rota_firmware::drivers::gp9::GeoPoint;
use std::io::{self, ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// How often the device loop runs, at most.
pub const IO_TICK: Duration = Duration::from_millis(2);
/// Bytes of unsent output kept per client: past it a pty's queue is dropped (a serial line
/// nobody reads), a TCP client is disconnected (a client not reading).
pub const MAX_PENDING: usize = 64 * 1024;
/// Bytes read from one client (pty or TCP) per loop at most, so a client writing as fast as it
/// can does not keep the loop reading.
pub const MAX_READ_PER_TICK: usize = 16 * 1024;
/// URG TCP clients served at once; a connection past it is closed at once.
pub const MAX_TCP_CLIENTS: usize = 128;
/// Base-socket clients served at once (one thread each); a connection past it gets an
/// [`ErrorCode::TooManyClients`](base_socket::ErrorCode::TooManyClients) frame and is closed.
pub const MAX_BASE_CLIENTS: usize = 8;
/// Connections accepted per listener per loop at most.
const MAX_ACCEPTS_PER_TICK: usize = 16;
/// A base-socket reply that cannot be written within this long (the client does not read its
/// replies) closes the connection.
pub const BASE_WRITE_LIMIT: Duration = Duration::from_millis(500);
/// Base-socket threads wait at most this long in one read or write, so they see a stop.
const BASE_IO_SLICE: Duration = Duration::from_millis(50);
/// The robot "stands at the goal" within this distance of it, metres.
pub const GOAL_RADIUS_M: f64 = 0.15;
/// ... and below this speed, m/s.
const STANDING_SPEED_M_S: f64 = 0.02;

/// What to serve and where.
#[derive(Debug, Clone)]
pub struct ServeSpec {
    /// Start pose of the true robot, world frame.
    pub start: Pose,
    /// The world's goal, if it has one (for the `reached` outcome), world frame, metres.
    pub goal: Option<(f64, f64)>,
    /// Noise model.
    pub noise: NoiseModel,
    /// Seed for every noise source.
    pub seed: u64,
    /// Symlink to create for the URG's pty.
    pub urg_pty: Option<PathBuf>,
    /// Address to serve the URG on over TCP (port 0: any free port).
    pub urg_tcp: Option<SocketAddr>,
    /// Symlink to create for the GP9's pty.
    pub gp9_pty: Option<PathBuf>,
    /// Path of the wheel controllers' Unix socket.
    pub base_socket: Option<PathBuf>,
    /// Network interface to serve the wheel controllers on as an EtherCAT segment.
    pub base_ethercat: Option<String>,
    /// Stop by itself after this long (seconds of wall time), if set.
    pub duration_s: Option<f64>,
    /// Print progress to stderr.
    pub progress: bool,
}

/// How a served session looked from the simulator at its end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServeOutcome {
    /// The robot touched an obstacle (it stops moving at the contact).
    Collision,
    /// The robot stands at the world's goal.
    Reached,
    /// Neither.
    Running,
}

impl ServeOutcome {
    /// The name used in the JSON output.
    pub fn name(self) -> &'static str {
        match self {
            Self::Collision => "collision",
            Self::Reached => "reached",
            Self::Running => "running",
        }
    }
}

/// What a session produced.
#[derive(Debug, Clone)]
pub struct ServeResult {
    /// See [`ServeOutcome`].
    pub outcome: ServeOutcome,
    /// Distance the true robot centre travelled, metres.
    pub path_length_m: f64,
    /// Seconds served (simulated time = wall time).
    pub sim_time_s: f64,
    /// Scans the emulated URGs measured (all clients together).
    pub scans: u64,
    /// Contacts between the true footprint and an obstacle (0 or 1: the robot stops at the first).
    pub collisions: u32,
    /// Smallest distance between the true footprint and an obstacle, metres.
    pub min_clearance_m: f64,
    /// Distance between the true final position and the goal (0 without a goal), metres.
    pub final_error_m: f64,
    /// Final true pose.
    pub final_pose: Pose,
    /// Speed of the true robot at the end, m/s.
    pub final_speed_m_s: f64,
    /// What the EtherCAT endpoint saw, when `--base-ethercat` was served.
    pub ethercat: Option<EthercatServed>,
}

/// What the EtherCAT endpoint saw in a session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EthercatServed {
    /// The interface served.
    pub iface: String,
    /// EtherCAT frames received from a master.
    pub frames: u64,
    /// Replies sent.
    pub replies: u64,
    /// Frames refused (malformed or truncated).
    pub dropped: u64,
    /// Receive or send calls the kernel failed.
    pub io_errors: u64,
    /// The responder thread got real-time priority (`SCHED_FIFO`; without it replies wait for
    /// the scheduler on a loaded host).
    pub realtime: bool,
    /// Process-data cycles that reached the wheels (over EtherCAT: the segment's count).
    pub pd_cycles: u64,
    /// TMCL requests the wheels took from their mailboxes.
    pub mailbox_requests: u64,
}

/// One line per served device, as printed: what it is and where.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Endpoint {
    /// `urg-pty`, `urg-tcp`, `gp9-pty`, `base-socket` or `base-ethercat`.
    pub kind: &'static str,
    /// The path or address clients use.
    pub address: String,
    /// For a pty: the `/dev/pts/N` the link points at.
    pub device: Option<String>,
}

impl core::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match &self.device {
            Some(d) => write!(f, "{} {} -> {}", self.kind, self.address, d),
            None => write!(f, "{} {}", self.kind, self.address),
        }
    }
}

/// The wheel controllers' socket framing (docs/base-socket.md).
///
/// Every message, either way: 1 type byte, a little-endian u16 payload length, the payload.
///
/// | type | direction | payload |
/// |---|---|---|
/// | [`EXCHANGE`](base_socket::EXCHANGE) `0x01` | client → server | 4 × 5 command bytes, FL FR BL BR (youbot.md §1.2) |
/// | [`EXCHANGE_REPLY`](base_socket::EXCHANGE_REPLY) `0x81` | server → client | 4 × `STATUS_LEN` (16) status bytes |
/// | [`MAILBOX`](base_socket::MAILBOX) `0x02` | client → server | wheel index (0..4), 8 TMCL request bytes (youbot.md §1.7) |
/// | [`MAILBOX_REPLY`](base_socket::MAILBOX_REPLY) `0x82` | server → client | 8 TMCL reply bytes |
/// | [`ERROR`](base_socket::ERROR) `0xFF` | server → client | 1 error code ([`base_socket::ErrorCode`]) |
///
/// One reply per request, in order. A request with an unknown type or a wrong length gets an
/// error reply; a length above [`MAX_PAYLOAD`](base_socket::MAX_PAYLOAD) closes the connection
/// (the stream cannot be resynchronised). The first connection to send an exchange or mailbox
/// request owns the wheels until it disconnects; the others' get
/// [`NotOwner`](base_socket::ErrorCode::NotOwner). A reply the client does not take within
/// [`BASE_WRITE_LIMIT`] closes the connection; past [`MAX_BASE_CLIENTS`] connections a new one
/// gets one [`TooManyClients`](base_socket::ErrorCode::TooManyClients) frame and is closed.
pub mod base_socket {
    /// Request: one process-data cycle.
    pub const EXCHANGE: u8 = 0x01;
    /// Request: one TMCL mailbox transaction.
    pub const MAILBOX: u8 = 0x02;
    /// Reply to [`EXCHANGE`].
    pub const EXCHANGE_REPLY: u8 = 0x81;
    /// Reply to [`MAILBOX`].
    pub const MAILBOX_REPLY: u8 = 0x82;
    /// Reply: the request failed.
    pub const ERROR: u8 = 0xFF;
    /// Header bytes: type and length.
    pub const HEADER_LEN: usize = 3;
    /// Largest payload accepted, bytes.
    pub const MAX_PAYLOAD: usize = 256;
    /// Payload of an [`EXCHANGE`] request: 4 wheels × 5 bytes.
    pub const EXCHANGE_LEN: usize = 20;
    /// Payload of an [`EXCHANGE_REPLY`]: 4 wheels × 16 bytes.
    pub const EXCHANGE_REPLY_LEN: usize = 64;
    /// Payload of a [`MAILBOX`] request: wheel index + 8 bytes.
    pub const MAILBOX_LEN: usize = 9;
    /// Payload of a [`MAILBOX_REPLY`].
    pub const MAILBOX_REPLY_LEN: usize = 8;

    /// Codes in an [`ERROR`] reply.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum ErrorCode {
        /// The request type is not known.
        UnknownType,
        /// The payload length does not fit the type.
        BadLength,
        /// A wheel index outside 0..4.
        InvalidWheel,
        /// The controller did not answer the mailbox request (malformed TMCL).
        MailboxTimeout,
        /// The wheel controllers are not operational.
        NotOperational,
        /// Another connection owns the wheels (exchange and mailbox requests are refused
        /// until it disconnects).
        NotOwner,
        /// The server has [`MAX_BASE_CLIENTS`](super::MAX_BASE_CLIENTS) connections already;
        /// sent unasked, then the connection is closed.
        TooManyClients,
        /// A code this version does not know.
        Unknown(u8),
    }

    impl ErrorCode {
        /// The wire byte.
        pub fn to_byte(self) -> u8 {
            match self {
                Self::UnknownType => 1,
                Self::BadLength => 2,
                Self::InvalidWheel => 3,
                Self::MailboxTimeout => 4,
                Self::NotOperational => 5,
                Self::NotOwner => 6,
                Self::TooManyClients => 7,
                Self::Unknown(b) => b,
            }
        }

        /// From the wire byte.
        pub fn from_byte(b: u8) -> Self {
            match b {
                1 => Self::UnknownType,
                2 => Self::BadLength,
                3 => Self::InvalidWheel,
                4 => Self::MailboxTimeout,
                5 => Self::NotOperational,
                6 => Self::NotOwner,
                7 => Self::TooManyClients,
                other => Self::Unknown(other),
            }
        }
    }

    /// Appends one framed message to `out`. Payloads longer than [`MAX_PAYLOAD`] are the
    /// caller's bug; they are cut to it.
    pub fn frame(kind: u8, payload: &[u8], out: &mut Vec<u8>) {
        let payload = &payload[..payload.len().min(MAX_PAYLOAD)];
        out.push(kind);
        out.extend_from_slice(&(payload.len() as u16).to_le_bytes());
        out.extend_from_slice(payload);
    }
}

/// Errors that stop `serve` from starting.
#[derive(Debug)]
pub struct ServeError(pub String);

impl core::fmt::Display for ServeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ServeError {}

/// A device on a pseudo-terminal: the master we read and write, the slave we keep open.
struct Pty {
    master: serialport::TTYPort,
    _slave: serialport::TTYPort,
    pending: Vec<u8>,
}

impl Pty {
    fn open(link: &Path) -> Result<(Self, String), ServeError> {
        let (mut master, slave) = serialport::TTYPort::pair()
            .map_err(|e| ServeError(format!("cannot open a pseudo-terminal: {e}")))?;
        // Zero timeout: reads and writes return at once (TimedOut) instead of waiting.
        use serialport::SerialPort;
        master
            .set_timeout(Duration::ZERO)
            .map_err(|e| ServeError(format!("pseudo-terminal: {e}")))?;
        // And never block inside write(2) either: a blocking tty write waits until all of a
        // chunk fits, which stalls the whole loop once a client stops reading (and SA_RESTART
        // would keep it there through SIGINT).
        {
            use nix::fcntl::{fcntl, FcntlArg, OFlag};
            use std::os::fd::AsRawFd;
            fcntl(master.as_raw_fd(), FcntlArg::F_SETFL(OFlag::O_NONBLOCK))
                .map_err(|e| ServeError(format!("pseudo-terminal: {e}")))?;
        }
        let name = slave
            .name()
            .ok_or_else(|| ServeError("pseudo-terminal without a name".into()))?;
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

    fn read_into(&mut self, out: &mut Vec<u8>) {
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

    fn write(&mut self, bytes: &[u8]) {
        queue_output(&mut self.pending, bytes);
        flush_pending(&mut self.master, &mut self.pending);
    }
}

fn queue_output(pending: &mut Vec<u8>, bytes: &[u8]) {
    if pending.len() + bytes.len() > MAX_PENDING {
        pending.clear();
    }
    pending.extend_from_slice(bytes);
}

/// Writes as much of `pending` as `w` takes now; returns false when the writer is gone.
fn flush_pending<W: Write>(w: &mut W, pending: &mut Vec<u8>) -> bool {
    while !pending.is_empty() {
        match w.write(pending) {
            Ok(0) => return false,
            Ok(n) => {
                pending.drain(..n);
            }
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                return true
            }
            Err(_) => return false,
        }
    }
    true
}

fn replace_symlink(target: &Path, link: &Path) -> Result<(), ServeError> {
    match std::fs::symlink_metadata(link) {
        Ok(m) if m.file_type().is_symlink() => {
            std::fs::remove_file(link)
                .map_err(|e| ServeError(format!("{}: {e}", link.display())))?;
        }
        Ok(_) => {
            return Err(ServeError(format!(
                "{} exists and is not a symlink; not replacing it",
                link.display()
            )))
        }
        Err(_) => {}
    }
    std::os::unix::fs::symlink(target, link)
        .map_err(|e| ServeError(format!("cannot create {}: {e}", link.display())))
}

/// One TCP client of the URG, with its own emulated sensor.
struct TcpClient {
    stream: TcpStream,
    urg: UrgEmulator,
    pending: Vec<u8>,
}

/// The state the device loop owns.
struct Sim<'w> {
    world: &'w World,
    segment: Arc<Mutex<YoubotSegment>>,
    noise: Noise,
    robot: TrueRobot,
    gps_error: (f64, f64),
    collided: bool,
    scans: u64,
}

fn lock(segment: &Mutex<YoubotSegment>) -> MutexGuard<'_, YoubotSegment> {
    // A panicking socket thread leaves the segment as it was between two calls: still usable.
    segment.lock().unwrap_or_else(|p| p.into_inner())
}

impl Sim<'_> {
    /// One physics step of `CYCLE_US` (the runner's step, minus the firmware).
    fn step(&mut self) {
        let dt = CYCLE_US as f64 * 1e-6;
        let (vx, vy, w) = {
            let mut segment = lock(&self.segment);
            let base = segment.base_mut();
            base.advance(dt);
            base.body_velocity()
        };
        self.gps_error = self.noise.gps_error(dt);
        if self.collided {
            return;
        }
        if let Step::Contact { .. } = self.robot.step(self.world, (vx, vy, w), dt) {
            // The robot stays where it touched; the outcome is final.
            self.collided = true;
        }
    }

    fn poll_urg(&mut self, urg: &mut UrgEmulator, now_us: u64, out: &mut Vec<u8>) {
        let sensor = sensor_pose(self.robot.pose);
        let (world, noise, scans) = (self.world, &mut self.noise, &mut self.scans);
        urg.poll(now_us, &mut |r: &mut [u16; DEVICE_STEPS]| {
            measure_scan(world, sensor, noise, r);
            *scans += 1;
        });
        urg.drain_output(out);
    }

    fn gp9_reading(&mut self) -> Gp9Reading {
        let (vx, vy, _) = lock(&self.segment).base().body_velocity();
        let (vx, vy) = if self.collided { (0.0, 0.0) } else { (vx, vy) };
        let pose = self.robot.pose;
        let (en, ee) = self.gps_error;
        let yaw = ned_yaw(pose.theta, self.noise.heading_error());
        gp9_reading(pose, (vx, vy), (pose.y + en, pose.x + ee), yaw, true)
    }

    fn speed(&self) -> f64 {
        if self.collided {
            return 0.0;
        }
        let (vx, vy, _) = lock(&self.segment).base().body_velocity();
        (vx * vx + vy * vy).sqrt()
    }
}

/// Removes what `serve` created on the file system, whatever way it ends.
struct Cleanup(Vec<PathBuf>);

impl Drop for Cleanup {
    fn drop(&mut self) {
        for p in &self.0 {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// Serves the devices of `spec` in `world` until `stop` is set (or `spec.duration_s` passes).
///
/// `ready` is called once per endpoint, in the order URG pty, URG TCP, GP9 pty, base socket,
/// base EtherCAT, after all of them are open and before the first byte is served.
pub fn serve(
    world: &World,
    spec: &ServeSpec,
    stop: &AtomicBool,
    ready: &mut dyn FnMut(&Endpoint),
) -> Result<ServeResult, ServeError> {
    // Checked before anything is opened (from_secs_f64 would panic on 1e300 or NaN).
    let deadline = match spec.duration_s {
        Some(d) => Some(Duration::try_from_secs_f64(d).map_err(|_| {
            ServeError(format!("the duration must be a number of seconds, got {d}"))
        })?),
        None => None,
    };
    let home = world
        .gp9_home()
        .map(|(lat_deg, lon_deg)| GeoPoint { lat_deg, lon_deg })
        .unwrap_or(DEFAULT_HOME);
    let segment = Arc::new(Mutex::new(YoubotSegment::new(SimBaseConfig {
        slip: spec.noise.wheel_slip(),
        grip_bias: spec.noise.wheel_grip_bias(),
        seed: spec.seed,
        ..Default::default()
    })));
    let mut cleanup = Cleanup(Vec::new());
    let mut endpoints = Vec::new();

    let mut urg_pty = match &spec.urg_pty {
        Some(link) => {
            let (pty, name) = Pty::open(link)?;
            cleanup.0.push(link.clone());
            endpoints.push(Endpoint {
                kind: "urg-pty",
                address: link.display().to_string(),
                device: Some(name),
            });
            Some((pty, UrgEmulator::new(UrgEmulatorConfig::default())))
        }
        None => None,
    };
    let urg_tcp = match spec.urg_tcp {
        Some(addr) => {
            let l = TcpListener::bind(addr)
                .map_err(|e| ServeError(format!("cannot listen on {addr}: {e}")))?;
            l.set_nonblocking(true)
                .map_err(|e| ServeError(format!("{addr}: {e}")))?;
            let local = l
                .local_addr()
                .map_err(|e| ServeError(format!("{addr}: {e}")))?;
            endpoints.push(Endpoint {
                kind: "urg-tcp",
                address: local.to_string(),
                device: None,
            });
            Some(l)
        }
        None => None,
    };
    let mut gp9_pty = match &spec.gp9_pty {
        Some(link) => {
            let (pty, name) = Pty::open(link)?;
            cleanup.0.push(link.clone());
            endpoints.push(Endpoint {
                kind: "gp9-pty",
                address: link.display().to_string(),
                device: Some(name),
            });
            Some((
                pty,
                Gp9Emulator::new(Gp9EmulatorConfig {
                    home,
                    ..Default::default()
                }),
            ))
        }
        None => None,
    };
    let base_listener = match &spec.base_socket {
        Some(path) => {
            remove_stale_socket(path)?;
            let l = UnixListener::bind(path)
                .map_err(|e| ServeError(format!("cannot listen on {}: {e}", path.display())))?;
            cleanup.0.push(path.clone());
            l.set_nonblocking(true)
                .map_err(|e| ServeError(format!("{}: {e}", path.display())))?;
            endpoints.push(Endpoint {
                kind: "base-socket",
                address: path.display().to_string(),
                device: None,
            });
            Some(l)
        }
        None => None,
    };
    let raw_socket = match &spec.base_ethercat {
        Some(iface) => {
            let socket =
                RawSocket::open(iface).map_err(|e| ServeError(format!("--base-ethercat: {e}")))?;
            endpoints.push(Endpoint {
                kind: "base-ethercat",
                address: iface.clone(),
                device: None,
            });
            Some(socket)
        }
        None => None,
    };
    for e in &endpoints {
        ready(e);
    }
    let raw_counters = Arc::new(RawCounters::default());
    let socket_stop = Arc::new(AtomicBool::new(false));
    let mut socket_threads = Vec::new();
    let base_shared = Arc::new(BaseShared {
        segment: segment.clone(),
        owner: Mutex::new(None),
        stop: socket_stop.clone(),
    });
    let mut base_threads: Vec<std::thread::JoinHandle<()>> = Vec::new();
    let mut next_client_id = 0u64;
    if let Some(socket) = raw_socket {
        let (segment, stop, counters) =
            (segment.clone(), socket_stop.clone(), raw_counters.clone());
        let h = std::thread::Builder::new()
            .name("base-ethercat".into())
            .spawn(move || {
                let realtime = run_before_ordinary_threads().is_ok();
                counters.realtime.store(realtime, Ordering::Relaxed);
                serve_segment(&socket, &segment, &stop, &counters)
            })
            .map_err(|e| ServeError(format!("--base-ethercat: cannot start its thread: {e}")))?;
        socket_threads.push(h);
    }

    let mut sim = Sim {
        world,
        segment: segment.clone(),
        noise: Noise::new(spec.noise, spec.seed),
        robot: TrueRobot::new(spec.start),
        gps_error: (0.0, 0.0),
        collided: false,
        scans: 0,
    };
    sim.robot.sample_clearance(world);
    let mut tcp_clients: Vec<TcpClient> = Vec::new();
    let mut input = Vec::with_capacity(4096);
    let mut output = Vec::with_capacity(8192);
    let start = Instant::now();
    let mut sim_us = 0u64;
    let mut last_progress = start;
    let mut progress = spec
        .progress
        .then(|| crate::progress::Progress::stderr(spec.duration_s));

    while !stop.load(Ordering::Relaxed) {
        let now = start.elapsed();
        if deadline.is_some_and(|d| now >= d) {
            break;
        }
        let now_us = now.as_micros() as u64;

        // New clients.
        if let Some(l) = &urg_tcp {
            for _ in 0..MAX_ACCEPTS_PER_TICK {
                let Ok((stream, _)) = l.accept() else {
                    break;
                };
                // Past the limit the connection is closed at once (dropped here).
                if tcp_clients.len() < MAX_TCP_CLIENTS && stream.set_nonblocking(true).is_ok() {
                    let _ = stream.set_nodelay(true);
                    tcp_clients.push(TcpClient {
                        stream,
                        urg: UrgEmulator::new(UrgEmulatorConfig::default()),
                        pending: Vec::new(),
                    });
                }
            }
        }
        if let Some(l) = &base_listener {
            for _ in 0..MAX_ACCEPTS_PER_TICK {
                let Ok((stream, _)) = l.accept() else {
                    break;
                };
                base_threads.retain(|h: &std::thread::JoinHandle<()>| !h.is_finished());
                if base_threads.len() >= MAX_BASE_CLIENTS {
                    refuse_base_client(stream);
                    continue;
                }
                next_client_id += 1;
                let (id, shared) = (next_client_id, base_shared.clone());
                if let Ok(h) = std::thread::Builder::new()
                    .name("base-socket".into())
                    .spawn(move || serve_base_client(stream, id, &shared))
                {
                    base_threads.push(h);
                }
            }
        }

        // Bytes from clients, stamped with the time they were seen.
        if let Some((pty, urg)) = urg_pty.as_mut() {
            input.clear();
            pty.read_into(&mut input);
            if !input.is_empty() {
                urg.receive(now_us, &input);
            }
        }
        tcp_clients.retain_mut(|c| {
            input.clear();
            let open = read_stream(&mut c.stream, &mut input, MAX_READ_PER_TICK);
            if !input.is_empty() {
                c.urg.receive(now_us, &input);
            }
            // A client that writes requests faster than the sensor answers them is dropped.
            open && c.urg.overflowed_requests() == 0
        });
        if let Some((pty, gp9)) = gp9_pty.as_mut() {
            input.clear();
            pty.read_into(&mut input);
            if !input.is_empty() {
                gp9.receive(now_us, &input);
            }
        }

        // The world catches up with the wall clock.
        while sim_us + CYCLE_US <= now_us {
            sim.step();
            sim_us += CYCLE_US;
        }

        // Devices advance and answer.
        if let Some((pty, urg)) = urg_pty.as_mut() {
            output.clear();
            sim.poll_urg(urg, now_us, &mut output);
            pty.write(&output);
        }
        tcp_clients.retain_mut(|c| {
            output.clear();
            sim.poll_urg(&mut c.urg, now_us, &mut output);
            c.pending.extend_from_slice(&output);
            // Never waited for: what the kernel does not take now waits for the next loop, and
            // a client that lets MAX_PENDING bytes pile up (it does not read) is dropped.
            flush_pending(&mut c.stream, &mut c.pending) && c.pending.len() <= MAX_PENDING
        });
        if let Some((pty, gp9)) = gp9_pty.as_mut() {
            let reading = sim.gp9_reading();
            gp9.poll(now_us, &reading);
            output.clear();
            gp9.drain_output(&mut output);
            pty.write(&output);
        }

        if let Some(p) = progress.as_mut() {
            if last_progress.elapsed() >= Duration::from_secs(1) {
                last_progress = Instant::now();
                let what = format!(
                    "served  ({:.2}, {:.2}, {:.2})  {} scans{}",
                    sim.robot.pose.x,
                    sim.robot.pose.y,
                    sim.robot.pose.theta,
                    sim.scans,
                    if sim.collided { "  COLLISION" } else { "" }
                );
                p.update(now.as_secs_f64(), &what);
            }
        }
        let next = start + Duration::from_micros(now_us) + IO_TICK;
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    if let Some(p) = progress {
        p.finish();
    }
    socket_stop.store(true, Ordering::Relaxed);
    // Every socket thread waits at most BASE_IO_SLICE (or RECV_TIMEOUT) before it sees the stop.
    for h in socket_threads.into_iter().chain(base_threads) {
        let _ = h.join();
    }
    // Links and the socket go before the summary is printed (the caller prints it).
    drop(urg_pty);
    drop(gp9_pty);
    drop(base_listener);
    drop(cleanup);

    let final_error_m = spec.goal.map_or(0.0, |(gx, gy)| {
        ((sim.robot.pose.x - gx).powi(2) + (sim.robot.pose.y - gy).powi(2)).sqrt()
    });
    let final_speed_m_s = sim.speed();
    let ethercat = spec.base_ethercat.as_ref().map(|iface| {
        let c = lock(&segment).counters();
        let get = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed);
        EthercatServed {
            iface: iface.clone(),
            frames: get(&raw_counters.received),
            replies: get(&raw_counters.replied),
            dropped: get(&raw_counters.dropped),
            io_errors: get(&raw_counters.io_errors),
            realtime: raw_counters.realtime.load(Ordering::Relaxed),
            pd_cycles: c.pd_cycles,
            mailbox_requests: c.mailbox_requests,
        }
    });
    let outcome = if sim.collided {
        ServeOutcome::Collision
    } else if spec.goal.is_some()
        && final_error_m <= GOAL_RADIUS_M
        && final_speed_m_s < STANDING_SPEED_M_S
    {
        ServeOutcome::Reached
    } else {
        ServeOutcome::Running
    };
    Ok(ServeResult {
        outcome,
        path_length_m: sim.robot.path_length_m,
        sim_time_s: sim_us as f64 * 1e-6,
        scans: sim.scans,
        collisions: u32::from(sim.collided),
        min_clearance_m: sim.robot.min_clearance_m,
        final_error_m,
        final_pose: sim.robot.pose,
        final_speed_m_s,
        ethercat,
    })
}

/// Removes a socket file nobody listens on (left by a `serve` that was killed); refuses a path
/// that is not a socket or that a live server answers on (a connection succeeds).
fn remove_stale_socket(path: &Path) -> Result<(), ServeError> {
    use std::os::unix::fs::FileTypeExt;
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_socket() => match UnixStream::connect(path) {
            Ok(_) => Err(ServeError(format!(
                "{} is in use: another server answers on it; not replacing it",
                path.display()
            ))),
            // Nobody listens: a stale file.
            Err(e) if e.kind() == ErrorKind::ConnectionRefused => std::fs::remove_file(path)
                .map_err(|e| ServeError(format!("{}: {e}", path.display()))),
            Err(e) => Err(ServeError(format!(
                "{}: cannot tell whether another server uses it ({e}); not replacing it",
                path.display()
            ))),
        },
        Ok(_) => Err(ServeError(format!(
            "{} exists and is not a socket; not replacing it",
            path.display()
        ))),
        Err(_) => Ok(()),
    }
}

/// Reads what a non-blocking stream has, up to `budget` bytes in `out`; false once the peer
/// closed or failed.
fn read_stream<R: Read>(r: &mut R, out: &mut Vec<u8>, budget: usize) -> bool {
    let mut buf = [0u8; 4096];
    while out.len() < budget {
        let want = (budget - out.len()).min(buf.len());
        match r.read(&mut buf[..want]) {
            Ok(0) => return false,
            Ok(n) => out.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) if e.kind() == ErrorKind::WouldBlock => return true,
            Err(_) => return false,
        }
    }
    true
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
    use rota_firmware::drivers::base::LinkError;
    let error = |code: ErrorCode, reply: &mut Vec<u8>| frame(ERROR, &[code.to_byte()], reply);
    let link_error = |e: LinkError<_>, reply: &mut Vec<u8>| {
        let code = match e {
            LinkError::InvalidWheel { .. } => ErrorCode::InvalidWheel,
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
            let Some((&wheel, rest)) = body.split_first() else {
                return error(ErrorCode::BadLength, reply);
            };
            let Ok(request) = <&[u8; 8]>::try_from(rest) else {
                return error(ErrorCode::BadLength, reply);
            };
            match base.mailbox(usize::from(wheel), request) {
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
    use super::base_socket::*;
    use super::*;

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
    fn frames_carry_type_and_little_endian_length() {
        let mut out = Vec::new();
        frame(0x02, &[9, 8, 7], &mut out);
        assert_eq!(out, [0x02, 3, 0, 9, 8, 7]);
        out.clear();
        frame(0x81, &[0u8; 300], &mut out);
        assert_eq!(&out[..3], &[0x81, 0x00, 0x01], "payload cut to 256 bytes");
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
        // motor 0, value 0 (youbot.md §1.7).
        let req = [0u8, 0, 136, 0, 0, 0, 0, 0, 0];
        answer_request(0x02, &req, &mut base, &mut reply);
        let (kind, body) = decode(&reply);
        assert_eq!(kind, 0x82);
        assert_eq!(body.len(), 8);
        // TMCL 136 answers with the firmware string `<type>V<version>` in all 8 bytes
        // (youbot.md §1.1), not a status/opcode reply.
        assert_eq!(&body[..], b"1632V200", "{body:?}");
    }

    /// Motor-rpm commands in velocity mode that drive the base straight forward (FR and BR
    /// turn forwards, FL and BL backwards: youbot.md §2 wheel order and signs).
    fn forward(rpm: i32) -> [[u8; 5]; 4] {
        let mut c = [[0u8; 5]; 4];
        for (i, w) in c.iter_mut().enumerate() {
            let r = if i % 2 == 1 { rpm } else { -rpm };
            w[..4].copy_from_slice(&r.to_le_bytes());
            w[4] = 2;
        }
        c
    }

    #[test]
    fn a_duration_that_is_no_duration_is_an_error_not_a_panic() {
        use crate::world::WorldOptions;
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../worlds/thesis-simple.toml");
        let world = World::load(&path, &WorldOptions::default()).unwrap();
        for d in [1e300, f64::INFINITY, f64::NAN, -1.0] {
            let spec = ServeSpec {
                start: Pose {
                    x: 0.0,
                    y: 0.0,
                    theta: 0.0,
                },
                goal: None,
                noise: NoiseModel::None,
                seed: 0,
                urg_pty: None,
                urg_tcp: Some("127.0.0.1:0".parse().unwrap()),
                gp9_pty: None,
                base_socket: None,
                base_ethercat: None,
                duration_s: Some(d),
                progress: false,
            };
            let mut announced = 0;
            let r = serve(&world, &spec, &AtomicBool::new(false), &mut |_| {
                announced += 1
            });
            let e = r.expect_err("refused");
            assert!(e.0.contains("duration"), "{e}");
            assert_eq!(announced, 0, "refused before anything is served");
        }
    }

    #[test]
    fn a_robot_driven_into_a_box_stops_at_the_contact_and_stays_there() {
        use crate::world::WorldOptions;
        let dir = std::env::temp_dir().join(format!("rota-serve-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("wall-ahead.toml");
        // A thin box whose near face is at x = 1.4, straight ahead of a robot at the origin.
        std::fs::write(
            &path,
            "bounds = [-5.0, -5.0, 5.0, 5.0]\n[[box]]\ncentre = [1.5, 0.0]\nsize = [0.2, 2.0]\n",
        )
        .unwrap();
        let world = World::load(&path, &WorldOptions::default()).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        let segment = Arc::new(Mutex::new(YoubotSegment::new(SimBaseConfig::default())));
        let mut sim = Sim {
            world: &world,
            segment: segment.clone(),
            noise: Noise::new(NoiseModel::None, 0),
            robot: TrueRobot::new(Pose {
                x: 0.0,
                y: 0.0,
                theta: 0.0,
            }),
            gps_error: (0.0, 0.0),
            collided: false,
            scans: 0,
        };
        let mut statuses = [[0u8; 16]; 4];
        for _ in 0..2000 {
            lock(&segment)
                .base_mut()
                .exchange(&forward(3000), &mut statuses)
                .unwrap();
            sim.step();
            if sim.collided {
                break;
            }
        }
        assert!(sim.collided, "never reached the box: {:?}", sim.robot.pose);
        assert!(sim.speed() == 0.0);
        let front = sim.robot.pose.x + crate::truth::body::BODY_HALF_LENGTH_M;
        assert!(
            front <= 1.4 + 1e-9 && front > 1.3,
            "front at {front}, box face at 1.4"
        );
        assert!(sim.robot.path_length_m > 0.9 && sim.robot.path_length_m < 1.2);
        assert_eq!(sim.robot.min_clearance_m, 0.0);
        let frozen = sim.robot.pose;
        for _ in 0..50 {
            lock(&segment)
                .base_mut()
                .exchange(&forward(3000), &mut statuses)
                .unwrap();
            sim.step();
        }
        assert_eq!((sim.robot.pose.x, sim.robot.pose.y), (frozen.x, frozen.y));
    }
}
