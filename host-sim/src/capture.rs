//! Capture files: every byte on every link of one simulated mission, with its direction and
//! simulated time, plus the run's parameters (`rota-sim run --capture PATH`, read back by
//! `rota-sim replay`, see [`crate::replay`]). The format is also described, with examples, in
//! `docs/capture-format.md`.
//!
//! # Layout
//!
//! All integers are little-endian. A file is a 12-byte header followed by records:
//!
//! ```text
//! file header (12 bytes)
//!  0                       8          10         12
//! +-----------------------+----------+----------+
//! | magic "ROTACAP\0"     | version  | flags    |   version = 1, flags = 0
//! +-----------------------+----------+----------+
//!
//! record (20 + n bytes)
//!  0      1      2      3      4                 12         16           16+n      20+n
//! +------+------+------+------+-----------------+----------+------------+---------+
//! | kind | link | dir  | sub  | time (u64, µs)  | n (u32)  | payload    | CRC-32  |
//! +------+------+------+------+-----------------+----------+------------+---------+
//! ```
//!
//! The CRC is CRC-32/ISO-HDLC (the zip/Ethernet CRC) over the record's bytes `0 .. 16 + n`, so a
//! flipped bit anywhere in a record, its header included, makes the record fail. `n` is at most
//! [`MAX_PAYLOAD`].
//!
//! | kind | meaning | link, dir, sub, time | payload |
//! |---|---|---|---|
//! | 1 | parameters (first record, exactly once) | 0, 0, 0, 0 | UTF-8 `key=value` lines ([`CaptureParams`]) |
//! | 2 | link data | see below | see below |
//! | 3 | end (last record, exactly once) | 0, 0, 0, last cycle's time | u64: number of records before it |
//!
//! Link data: `link` 1 = URG, 2 = GP9, 3 = base; `dir` 0 = firmware → device, 1 = device →
//! firmware; `time` is the simulated time of the cycle the bytes crossed in (µs since the start),
//! never decreasing from one record to the next.
//!
//! | link | sub | dir | payload |
//! |---|---|---|---|
//! | 1, 2 | 0 | 0 or 1 | serial bytes, in the order they crossed (consecutive chunks of one link, direction and cycle are merged) |
//! | 3 | 1 | 0 | process-data exchange: 4 × 5 command bytes, wheels FL, FR, BL, BR (youbot.md §1.2) |
//! | 3 | 2 | 1 | its answer: 4 × 16 status bytes, same wheel order |
//! | 3 | 3 | 0 | mailbox request: wheel (u32), 8 TMCL request bytes (youbot.md §1.7) |
//! | 3 | 4 | 1 | its answer: 8 TMCL reply bytes |
//! | 3 | 5 | 1 | the answer was a link error: code (u8), a (u32), b (u32), see [`LinkErrorKind`] |
//!
//! Every base request record (sub 1 or 3) is followed directly by its answer (sub 2 or 5, and 4
//! or 5 respectively) with the same time. Error codes: 1 transport, 2 working counter (a =
//! expected, b = received), 3 not operational, 4 mailbox timeout, 5 invalid wheel (a = wheel).
//!
//! A missing end record (a truncated file), a CRC mismatch, an unknown code, a payload of the
//! wrong length, time running backwards or bytes after the end record make the whole file
//! damaged ([`CaptureError`], with the record index and byte offset); a damaged file is never
//! replayed.
//!
//! # Writing
//!
//! [`CaptureWriter`] buffers records and hands out [`LinkTaps`] for the runner: byte [`Tap`]s for
//! the URG and GP9 [`ByteLink`](crate::link::ByteLink)s, a [`BaseTap`] that the runner's
//! [`TappedBase`] reports every base transaction to, and the shared simulated clock the runner
//! sets at the start of each cycle so records carry their cycle's time.

use crate::files::{read_regular_file, FileError};
use crate::link::{BaseTap, Direction, LinkTaps, Tap};
use crate::noise::NoiseModel;
use crate::rig::{grid_geometry_for, MissionSpec, CYCLE_US, DEFAULT_HOME};
use crate::world::World;
use crc::{Crc, CRC_32_ISO_HDLC, CRC_64_XZ};
use rota_firmware::drivers::base::{LinkErrorKind, STATUS_LEN, WHEELS};
use rota_firmware::plan::PlannerKind;
use rota_protocol::youbot::WHEEL_COMMAND_LEN;
use std::fmt;
use std::io::{self, Write};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

/// The file's first 8 bytes.
pub const MAGIC: [u8; 8] = *b"ROTACAP\0";
/// The format version this module writes and reads.
pub const FORMAT_VERSION: u16 = 1;
/// Bytes of the file header.
pub const FILE_HEADER_LEN: usize = 12;
/// Bytes of a record header (kind, link, dir, sub, time, length).
pub const RECORD_HEADER_LEN: usize = 16;
/// Bytes of a record's CRC.
pub const RECORD_CRC_LEN: usize = 4;
/// Longest record payload, bytes (the writer splits longer chunks).
pub const MAX_PAYLOAD: usize = 1 << 20;
/// Longest parameters payload, bytes.
pub const MAX_PARAMS_LEN: usize = 64 << 10;
/// Largest capture file [`read_capture_file`] accepts, bytes (a 15-minute mission is about
/// 30 MB).
pub const MAX_FILE_LEN: u64 = 1 << 32;

/// The record CRC: CRC-32/ISO-HDLC.
pub const RECORD_CRC: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);
/// The world-file hash: CRC-64/XZ of the file's bytes (identifies the file; not a security hash).
pub const WORLD_HASH: Crc<u64> = Crc::<u64>::new(&CRC_64_XZ);

/// Record kinds (byte 0 of a record).
mod kind {
    pub const PARAMS: u8 = 1;
    pub const DATA: u8 = 2;
    pub const END: u8 = 3;
}

/// Base record subtypes (byte 3 of a base record).
pub mod base_sub {
    /// Exchange: 4 × 5 command bytes (firmware → base).
    pub const EXCHANGE: u8 = 1;
    /// Exchange answer: 4 × 16 status bytes.
    pub const STATUSES: u8 = 2;
    /// Mailbox request: wheel (u32 LE) and 8 request bytes.
    pub const MAILBOX_REQUEST: u8 = 3;
    /// Mailbox answer: 8 reply bytes.
    pub const MAILBOX_REPLY: u8 = 4;
    /// The answer was a link error: code, a, b.
    pub const LINK_ERROR: u8 = 5;
}

/// Payload bytes of an exchange record.
pub const EXCHANGE_LEN: usize = WHEELS * WHEEL_COMMAND_LEN;
/// Payload bytes of a statuses record.
pub const STATUSES_LEN: usize = WHEELS * STATUS_LEN;
/// Payload bytes of a mailbox-request record.
pub const MAILBOX_REQUEST_LEN: usize = 4 + 8;
/// Payload bytes of a link-error record.
pub const LINK_ERROR_LEN: usize = 1 + 4 + 4;

/// A link in a capture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CaptureLink {
    /// The URG-04LX serial link (SCIP 2.0).
    Urg,
    /// The GP9 serial link.
    Gp9,
    /// The youBot base (process data and mailbox).
    Base,
}

impl CaptureLink {
    /// The link's code in a record (byte 1).
    pub fn code(self) -> u8 {
        match self {
            Self::Urg => 1,
            Self::Gp9 => 2,
            Self::Base => 3,
        }
    }

    /// The link for a code, if it is one.
    pub fn from_code(code: u8) -> Option<Self> {
        match code {
            1 => Some(Self::Urg),
            2 => Some(Self::Gp9),
            3 => Some(Self::Base),
            _ => None,
        }
    }

    /// Lower-case name used in messages (`urg`, `gp9`, `base`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Urg => "urg",
            Self::Gp9 => "gp9",
            Self::Base => "base",
        }
    }
}

fn dir_code(d: Direction) -> u8 {
    match d {
        Direction::ToDevice => 0,
        Direction::ToHost => 1,
    }
}

/// The run's parameters: everything replay needs to build the same controller, and what
/// identifies the run. Stored as the first record's `key=value` lines.
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureParams {
    /// Version of `rota-sim` that wrote the capture (`rota_sim_version`).
    pub rota_sim_version: String,
    /// The world file as given on the command line (`world`).
    pub world_path: String,
    /// CRC-64/XZ of the world file's bytes, if it was read (`world_crc64`, hex).
    pub world_hash: Option<u64>,
    /// `--cell-size`, metres, if given (`cell_size_m`).
    pub cell_size_m: Option<f64>,
    /// `--bounds` `[x0, y0, x1, y1]`, metres, if given (`bounds`).
    pub bounds: Option<[f64; 4]>,
    /// Start pose: x, y metres, θ radians (`start`).
    pub start: [f64; 3],
    /// Goal, world frame, metres (`goal`).
    pub goal: [f64; 2],
    /// Planner (`planner`).
    pub planner: PlannerKind,
    /// Noise model (`noise`).
    pub noise: NoiseModel,
    /// Noise seed (`seed`).
    pub seed: u64,
    /// The firmware got the goal as latitude/longitude (`goal_as_latlon`).
    pub goal_as_latlon: bool,
    /// Simulated-time limit, seconds (`max_sim_time_s`).
    pub max_sim_time_s: f64,
    /// GP9 home latitude, longitude, degrees (`gp9_home`).
    pub gp9_home: [f64; 2],
    /// The firmware's grid: centre x, y metres, cell size metres (`grid`).
    pub grid: [f32; 3],
    /// Simulated time per cycle, µs (`cycle_us`).
    pub cycle_us: u64,
}

impl CaptureParams {
    /// The parameters of `spec` run in `world`, loaded from `world_path` (whose bytes are
    /// `world_bytes`, if they could be read) with `--cell-size`/`--bounds` as given.
    pub fn for_mission(
        world_path: &Path,
        world_bytes: Option<&[u8]>,
        cell_size_m: Option<f64>,
        bounds: Option<[f64; 4]>,
        world: &World,
        spec: &MissionSpec,
    ) -> Self {
        let home = world
            .gp9_home()
            .map(|(lat, lon)| [lat, lon])
            .unwrap_or([DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg]);
        let g = grid_geometry_for(world, spec.noise);
        Self {
            rota_sim_version: env!("CARGO_PKG_VERSION").to_string(),
            world_path: world_path.display().to_string(),
            world_hash: world_bytes.map(|b| WORLD_HASH.checksum(b)),
            cell_size_m,
            bounds,
            start: [spec.start.x, spec.start.y, spec.start.theta],
            goal: [spec.goal.0, spec.goal.1],
            planner: spec.planner,
            noise: spec.noise,
            seed: spec.seed,
            goal_as_latlon: spec.goal_as_latlon,
            max_sim_time_s: spec.max_sim_time_s,
            gp9_home: home,
            grid: [g.centre.x, g.centre.y, g.resolution_m],
            cycle_us: CYCLE_US,
        }
    }

    /// The `key=value` text of the parameters record. Numbers use Rust's shortest round-trip
    /// formatting, so parsing gives back the same bits.
    pub fn to_text(&self) -> String {
        fn list<T: fmt::Display>(v: &[T]) -> String {
            v.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(",")
        }
        let mut s = String::new();
        let mut line = |k: &str, v: String| {
            s.push_str(k);
            s.push('=');
            s.push_str(&v);
            s.push('\n');
        };
        line("format", FORMAT_VERSION.to_string());
        line("rota_sim_version", escape(&self.rota_sim_version));
        line("world", escape(&self.world_path));
        if let Some(h) = self.world_hash {
            line("world_crc64", format!("{h:016x}"));
        }
        if let Some(c) = self.cell_size_m {
            line("cell_size_m", c.to_string());
        }
        if let Some(b) = self.bounds {
            line("bounds", list(&b));
        }
        line("start", list(&self.start));
        line("goal", list(&self.goal));
        line("planner", self.planner.name().to_string());
        line("noise", self.noise.name().to_string());
        line("seed", self.seed.to_string());
        line("goal_as_latlon", self.goal_as_latlon.to_string());
        line("max_sim_time_s", self.max_sim_time_s.to_string());
        line("gp9_home", list(&self.gp9_home));
        line("grid", list(&self.grid));
        line("cycle_us", self.cycle_us.to_string());
        s
    }

    /// Parses [`CaptureParams::to_text`]'s output; unknown keys are ignored (later versions may
    /// add some). Errors carry the 1-based line or the missing key.
    pub fn parse(text: &str) -> Result<Self, ParamsError> {
        let mut rota_sim_version = None;
        let mut world_path = None;
        let mut world_hash = None;
        let mut cell_size_m = None;
        let mut bounds = None;
        let mut start = None;
        let mut goal = None;
        let mut planner = None;
        let mut noise = None;
        let mut seed = None;
        let mut goal_as_latlon = None;
        let mut max_sim_time_s = None;
        let mut gp9_home = None;
        let mut grid = None;
        let mut cycle_us = None;
        for (i, raw) in text.lines().enumerate() {
            let line = u32::try_from(i + 1).unwrap_or(u32::MAX);
            let bad = ParamsError::BadLine { line };
            if raw.is_empty() {
                continue;
            }
            let (k, v) = raw.split_once('=').ok_or(bad)?;
            match k {
                "format" => {
                    let f: u16 = v.parse().map_err(|_| bad)?;
                    if f != FORMAT_VERSION {
                        return Err(ParamsError::BadLine { line });
                    }
                }
                "rota_sim_version" => rota_sim_version = Some(unescape(v).ok_or(bad)?),
                "world" => world_path = Some(unescape(v).ok_or(bad)?),
                "world_crc64" => {
                    world_hash = Some(u64::from_str_radix(v, 16).map_err(|_| bad)?);
                }
                "cell_size_m" => cell_size_m = Some(finite(v).ok_or(bad)?),
                "bounds" => bounds = Some(floats::<4>(v).ok_or(bad)?),
                "start" => start = Some(floats::<3>(v).ok_or(bad)?),
                "goal" => goal = Some(floats::<2>(v).ok_or(bad)?),
                "planner" => planner = Some(PlannerKind::from_name(v).ok_or(bad)?),
                "noise" => noise = Some(NoiseModel::from_name(v).ok_or(bad)?),
                "seed" => seed = Some(v.parse::<u64>().map_err(|_| bad)?),
                "goal_as_latlon" => goal_as_latlon = Some(v.parse::<bool>().map_err(|_| bad)?),
                "max_sim_time_s" => max_sim_time_s = Some(finite(v).ok_or(bad)?),
                "gp9_home" => gp9_home = Some(floats::<2>(v).ok_or(bad)?),
                "grid" => {
                    // Written from f32s with f32 formatting, so parsed as f32s.
                    let mut g = [0f32; 3];
                    let mut parts = v.split(',');
                    for o in g.iter_mut() {
                        *o = parts
                            .next()
                            .and_then(|p| p.parse::<f32>().ok())
                            .filter(|x| x.is_finite())
                            .ok_or(bad)?;
                    }
                    if parts.next().is_some() || g[2] <= 0.0 {
                        return Err(bad);
                    }
                    grid = Some(g);
                }
                "cycle_us" => cycle_us = Some(v.parse::<u64>().map_err(|_| bad)?),
                _ => {}
            }
        }
        let need = |key: &'static str| ParamsError::Missing { key };
        Ok(Self {
            rota_sim_version: rota_sim_version.ok_or(need("rota_sim_version"))?,
            world_path: world_path.ok_or(need("world"))?,
            world_hash,
            cell_size_m,
            bounds,
            start: start.ok_or(need("start"))?,
            goal: goal.ok_or(need("goal"))?,
            planner: planner.ok_or(need("planner"))?,
            noise: noise.ok_or(need("noise"))?,
            seed: seed.ok_or(need("seed"))?,
            goal_as_latlon: goal_as_latlon.ok_or(need("goal_as_latlon"))?,
            max_sim_time_s: max_sim_time_s.ok_or(need("max_sim_time_s"))?,
            gp9_home: gp9_home.ok_or(need("gp9_home"))?,
            grid: grid.ok_or(need("grid"))?,
            cycle_us: cycle_us.ok_or(need("cycle_us"))?,
        })
    }
}

fn finite(s: &str) -> Option<f64> {
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

fn floats<const N: usize>(s: &str) -> Option<[f64; N]> {
    let mut out = [0.0; N];
    let mut parts = s.split(',');
    for o in out.iter_mut() {
        *o = finite(parts.next()?)?;
    }
    parts.next().is_none().then_some(out)
}

/// Escapes `\` and line breaks so a value stays on its line.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            c => out.push(c),
        }
    }
    out
}

fn unescape(s: &str) -> Option<String> {
    let mut out = String::with_capacity(s.len());
    let mut it = s.chars();
    while let Some(c) = it.next() {
        if c == '\\' {
            match it.next()? {
                '\\' => out.push('\\'),
                'n' => out.push('\n'),
                'r' => out.push('\r'),
                _ => return None,
            }
        } else {
            out.push(c);
        }
    }
    Some(out)
}

/// Why a parameters record could not be parsed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamsError {
    /// Line `line` (1-based) is malformed or has a bad value.
    BadLine {
        /// 1-based line number.
        line: u32,
    },
    /// A required key is missing.
    Missing {
        /// The key.
        key: &'static str,
    },
}

impl fmt::Display for ParamsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadLine { line } => write!(f, "bad parameter on line {line}"),
            Self::Missing { key } => write!(f, "missing parameter `{key}`"),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Writing

/// Encodes a link error as a link-error record's payload.
pub fn encode_link_error(e: LinkErrorKind) -> [u8; LINK_ERROR_LEN] {
    let (code, a, b) = match e {
        LinkErrorKind::Transport(()) => (1u8, 0u32, 0u32),
        LinkErrorKind::WorkingCounter { expected, received } => {
            (2, u32::from(expected), u32::from(received))
        }
        LinkErrorKind::NotOperational => (3, 0, 0),
        LinkErrorKind::MailboxTimeout => (4, 0, 0),
        LinkErrorKind::InvalidWheel { wheel } => (5, u32::try_from(wheel).unwrap_or(u32::MAX), 0),
    };
    let mut out = [0u8; LINK_ERROR_LEN];
    out[0] = code;
    out[1..5].copy_from_slice(&a.to_le_bytes());
    out[5..9].copy_from_slice(&b.to_le_bytes());
    out
}

/// Decodes a link-error payload; `None` for an unknown code, out-of-range numbers, or a wrong
/// length.
pub fn decode_link_error(p: &[u8]) -> Option<LinkErrorKind> {
    let p: &[u8; LINK_ERROR_LEN] = p.try_into().ok()?;
    let a = u32::from_le_bytes([p[1], p[2], p[3], p[4]]);
    let b = u32::from_le_bytes([p[5], p[6], p[7], p[8]]);
    match (p[0], a, b) {
        (1, 0, 0) => Some(LinkErrorKind::Transport(())),
        (2, a, b) => Some(LinkErrorKind::WorkingCounter {
            expected: u16::try_from(a).ok()?,
            received: u16::try_from(b).ok()?,
        }),
        (3, 0, 0) => Some(LinkErrorKind::NotOperational),
        (4, 0, 0) => Some(LinkErrorKind::MailboxTimeout),
        (5, a, 0) => Some(LinkErrorKind::InvalidWheel {
            wheel: usize::try_from(a).ok()?,
        }),
        _ => None,
    }
}

/// Appends one record (header, payload, CRC) to `out`.
pub fn encode_record(
    out: &mut Vec<u8>,
    kind: u8,
    link: u8,
    dir: u8,
    sub: u8,
    time_us: u64,
    payload: &[u8],
) {
    let start = out.len();
    out.extend_from_slice(&[kind, link, dir, sub]);
    out.extend_from_slice(&time_us.to_le_bytes());
    // Callers keep payloads within MAX_PAYLOAD, far below u32::MAX.
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(payload);
    let crc = RECORD_CRC.checksum(&out[start..]);
    out.extend_from_slice(&crc.to_le_bytes());
}

/// Serial bytes not yet written: consecutive chunks of one link, direction and cycle.
struct Pending {
    link: CaptureLink,
    dir: u8,
    time_us: u64,
    bytes: Vec<u8>,
}

struct WriterState<W> {
    out: Option<W>,
    /// Encoded records waiting for `out` (flushed in blocks, so taps stay cheap).
    buf: Vec<u8>,
    pending: Option<Pending>,
    records: u64,
    bytes_written: u64,
    error: Option<io::Error>,
}

const FLUSH_AT: usize = 256 << 10;

impl<W: Write> WriterState<W> {
    fn record(&mut self, kind: u8, link: u8, dir: u8, sub: u8, time_us: u64, payload: &[u8]) {
        encode_record(&mut self.buf, kind, link, dir, sub, time_us, payload);
        self.records += 1;
        if self.buf.len() >= FLUSH_AT {
            self.flush_buf();
        }
    }

    fn flush_buf(&mut self) {
        if self.buf.is_empty() {
            return;
        }
        if self.error.is_none() {
            if let Some(out) = self.out.as_mut() {
                match out.write_all(&self.buf) {
                    Ok(()) => self.bytes_written += self.buf.len() as u64,
                    Err(e) => self.error = Some(e),
                }
            }
        }
        self.buf.clear();
    }

    fn flush_pending(&mut self) {
        if let Some(p) = self.pending.take() {
            for chunk in p.bytes.chunks(MAX_PAYLOAD) {
                self.record(kind::DATA, p.link.code(), p.dir, 0, p.time_us, chunk);
            }
        }
    }

    fn serial(&mut self, link: CaptureLink, dir: u8, time_us: u64, bytes: &[u8]) {
        if bytes.is_empty() {
            return;
        }
        if let Some(p) = self.pending.as_mut() {
            if p.link == link && p.dir == dir && p.time_us == time_us {
                p.bytes.extend_from_slice(bytes);
                return;
            }
        }
        self.flush_pending();
        self.pending = Some(Pending {
            link,
            dir,
            time_us,
            bytes: bytes.to_vec(),
        });
    }

    fn base(&mut self, dir: u8, sub: u8, time_us: u64, payload: &[u8]) {
        self.flush_pending();
        self.record(
            kind::DATA,
            CaptureLink::Base.code(),
            dir,
            sub,
            time_us,
            payload,
        );
    }
}

type Shared<W> = Arc<Mutex<WriterState<W>>>;

fn lock<W>(s: &Shared<W>) -> std::sync::MutexGuard<'_, WriterState<W>> {
    // A panic while holding the lock leaves whole records behind: keep going.
    s.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Writes a capture file (module docs): create it, hand [`CaptureWriter::taps`] to the runner,
/// then [`CaptureWriter::finish`].
pub struct CaptureWriter<W: Write + Send + 'static> {
    shared: Shared<W>,
    clock: Arc<AtomicU64>,
}

impl CaptureWriter<io::BufWriter<std::fs::File>> {
    /// Creates (or truncates) the file at `path` and writes the header and `params`.
    pub fn create(path: &Path, params: &CaptureParams) -> io::Result<Self> {
        let file = std::fs::File::create(path)?;
        Self::new(io::BufWriter::new(file), params)
    }
}

impl<W: Write + Send + 'static> CaptureWriter<W> {
    /// A capture into `out`, beginning with the header and `params`.
    pub fn new(out: W, params: &CaptureParams) -> io::Result<Self> {
        let text = params.to_text();
        if text.len() > MAX_PARAMS_LEN {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "capture parameters too long",
            ));
        }
        let mut state = WriterState {
            out: Some(out),
            buf: Vec::with_capacity(FLUSH_AT + MAX_PAYLOAD),
            pending: None,
            records: 0,
            bytes_written: 0,
            error: None,
        };
        state.buf.extend_from_slice(&MAGIC);
        state.buf.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        state.buf.extend_from_slice(&0u16.to_le_bytes());
        state.record(kind::PARAMS, 0, 0, 0, 0, text.as_bytes());
        state.flush_buf();
        if let Some(e) = state.error.take() {
            return Err(e);
        }
        Ok(Self {
            shared: Arc::new(Mutex::new(state)),
            clock: Arc::new(AtomicU64::new(0)),
        })
    }

    /// Taps for [`crate::runner::run_mission`]; they share this writer and its clock.
    pub fn taps(&self) -> LinkTaps {
        LinkTaps {
            urg: Box::new(SerialTap {
                link: CaptureLink::Urg,
                shared: self.shared.clone(),
                clock: self.clock.clone(),
            }),
            gp9: Box::new(SerialTap {
                link: CaptureLink::Gp9,
                shared: self.shared.clone(),
                clock: self.clock.clone(),
            }),
            base: Box::new(BaseRecorder {
                shared: self.shared.clone(),
                clock: self.clock.clone(),
            }),
            clock: self.clock.clone(),
        }
    }

    /// The simulated clock records are stamped with, µs (the runner sets it every cycle).
    pub fn clock(&self) -> &Arc<AtomicU64> {
        &self.clock
    }

    /// Writes the end record (stamped with the clock's time: the last cycle's), flushes, and
    /// returns the output; the first write error, if any tap hit one, is returned here.
    pub fn finish(self) -> io::Result<W> {
        let mut s = lock(&self.shared);
        s.flush_pending();
        let count = s.records;
        let end = self.clock.load(Ordering::Relaxed);
        s.record(kind::END, 0, 0, 0, end, &count.to_le_bytes());
        s.flush_buf();
        if let Some(e) = s.error.take() {
            return Err(e);
        }
        let mut out = s
            .out
            .take()
            .ok_or_else(|| io::Error::other("capture already finished"))?;
        out.flush()?;
        Ok(out)
    }
}

struct SerialTap<W> {
    link: CaptureLink,
    shared: Shared<W>,
    clock: Arc<AtomicU64>,
}

impl<W: Write> Tap for SerialTap<W> {
    fn bytes(&mut self, direction: Direction, bytes: &[u8]) {
        let t = self.clock.load(Ordering::Relaxed);
        lock(&self.shared).serial(self.link, dir_code(direction), t, bytes);
    }
}

struct BaseRecorder<W> {
    shared: Shared<W>,
    clock: Arc<AtomicU64>,
}

impl<W: Write> BaseTap for BaseRecorder<W> {
    fn exchange(
        &mut self,
        commands: &[[u8; WHEEL_COMMAND_LEN]; WHEELS],
        result: Result<&[[u8; STATUS_LEN]; WHEELS], LinkErrorKind>,
    ) {
        let t = self.clock.load(Ordering::Relaxed);
        let mut s = lock(&self.shared);
        s.base(0, base_sub::EXCHANGE, t, commands.as_flattened());
        match result {
            Ok(st) => s.base(1, base_sub::STATUSES, t, st.as_flattened()),
            Err(e) => s.base(1, base_sub::LINK_ERROR, t, &encode_link_error(e)),
        }
    }

    fn mailbox(
        &mut self,
        wheel: usize,
        request: &[u8; 8],
        result: Result<&[u8; 8], LinkErrorKind>,
    ) {
        let t = self.clock.load(Ordering::Relaxed);
        let mut req = [0u8; MAILBOX_REQUEST_LEN];
        req[..4].copy_from_slice(&u32::try_from(wheel).unwrap_or(u32::MAX).to_le_bytes());
        req[4..].copy_from_slice(request);
        let mut s = lock(&self.shared);
        s.base(0, base_sub::MAILBOX_REQUEST, t, &req);
        match result {
            Ok(reply) => s.base(1, base_sub::MAILBOX_REPLY, t, reply),
            Err(e) => s.base(1, base_sub::LINK_ERROR, t, &encode_link_error(e)),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Reading

/// A record's content, decoded.
#[derive(Debug, Clone, PartialEq)]
pub enum EventKind {
    /// Serial bytes on the URG or GP9 link.
    Serial {
        /// [`CaptureLink::Urg`] or [`CaptureLink::Gp9`].
        link: CaptureLink,
        /// Which way they went.
        direction: Direction,
        /// The bytes.
        bytes: Vec<u8>,
    },
    /// A process-data exchange (two records: commands, then statuses or error).
    Exchange {
        /// The four wheel commands the firmware sent.
        commands: [[u8; WHEEL_COMMAND_LEN]; WHEELS],
        /// The four statuses it got, or the link error.
        result: Result<[[u8; STATUS_LEN]; WHEELS], LinkErrorKind>,
    },
    /// A mailbox transaction (two records: request, then reply or error).
    Mailbox {
        /// Wheel index the firmware addressed.
        wheel: u32,
        /// The request bytes.
        request: [u8; 8],
        /// The reply, or the link error.
        result: Result<[u8; 8], LinkErrorKind>,
    },
}

/// One event of a capture: a serial-data record or a base transaction.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Index of its (first) record in the file; the parameters record is 0.
    pub record: u64,
    /// Byte offset of that record in the file.
    pub offset: u64,
    /// Simulated time, µs.
    pub time_us: u64,
    /// What it is.
    pub kind: EventKind,
}

/// A capture file, read and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Capture {
    /// The run's parameters.
    pub params: CaptureParams,
    /// Link events in file order.
    pub events: Vec<Event>,
    /// The last cycle's simulated time, µs (the end record's time).
    pub end_time_us: u64,
    /// Records in the file, the end record included.
    pub records: u64,
}

/// Why a capture file is damaged or unreadable. `record` is the 0-based record index and
/// `offset` the byte offset (in the file) of that record's first byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CaptureError {
    /// The file could not be read.
    Io(io::ErrorKind),
    /// The file is larger than [`MAX_FILE_LEN`].
    TooLarge {
        /// Its length, bytes.
        len: u64,
    },
    /// The path is not a regular file (a FIFO, a device such as `/dev/zero`, a directory); it
    /// was not read.
    NotRegularFile,
    /// The file does not start with [`MAGIC`].
    BadMagic,
    /// A format version this reader does not know, or non-zero header flags.
    UnsupportedVersion {
        /// The version field.
        version: u16,
        /// The flags field.
        flags: u16,
    },
    /// The file ends inside a record, or before the end record.
    Truncated {
        /// The record that is incomplete or missing.
        record: u64,
        /// Where it starts (the file's length if it is missing altogether).
        offset: u64,
    },
    /// A record's stored CRC does not match its bytes.
    BadCrc {
        /// Record index.
        record: u64,
        /// Record offset.
        offset: u64,
        /// CRC stored in the file.
        stored: u32,
        /// CRC of the record's bytes.
        computed: u32,
    },
    /// A record's length field exceeds [`MAX_PAYLOAD`] (or [`MAX_PARAMS_LEN`]).
    TooLong {
        /// Record index.
        record: u64,
        /// Record offset.
        offset: u64,
        /// The length field.
        len: u32,
    },
    /// A record's kind, link, direction or subtype is not one this format defines, or does not
    /// fit where it stands (a parameters record later in the file, a base answer without its
    /// request, ...).
    BadRecord {
        /// Record index.
        record: u64,
        /// Record offset.
        offset: u64,
        /// The four code bytes: kind, link, dir, sub.
        codes: [u8; 4],
    },
    /// A record's payload has the wrong length or content for its type.
    BadPayload {
        /// Record index.
        record: u64,
        /// Record offset.
        offset: u64,
        /// The payload's length.
        len: u32,
    },
    /// The parameters record does not parse.
    BadParams {
        /// Where it starts.
        offset: u64,
        /// What is wrong.
        error: ParamsError,
    },
    /// A record's time is before the previous record's, or after the end record's.
    TimeBackwards {
        /// Record index.
        record: u64,
        /// Record offset.
        offset: u64,
        /// Its time, µs.
        time_us: u64,
        /// The previous record's time, µs.
        previous_us: u64,
    },
    /// The end record's count does not match the records before it.
    BadCount {
        /// Record index of the end record.
        record: u64,
        /// Its offset.
        offset: u64,
        /// The count it holds.
        stored: u64,
    },
    /// Bytes follow the end record.
    TrailingBytes {
        /// Offset of the first of them.
        offset: u64,
    },
}

impl fmt::Display for CaptureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Io(k) => write!(f, "cannot read: {k}"),
            Self::TooLarge { len } => write!(f, "file too large ({len} bytes)"),
            Self::NotRegularFile => write!(f, "not a regular file (not read)"),
            Self::BadMagic => write!(f, "not a Rota capture (bad magic)"),
            Self::UnsupportedVersion { version, flags } => {
                write!(f, "unsupported format version {version} (flags {flags:#06x})")
            }
            Self::Truncated { record, offset } => {
                write!(f, "damaged: truncated at record {record} (byte offset {offset})")
            }
            Self::BadCrc {
                record,
                offset,
                stored,
                computed,
            } => write!(
                f,
                "damaged: record {record} at byte offset {offset}: CRC mismatch (stored {stored:#010x}, computed {computed:#010x})"
            ),
            Self::TooLong {
                record,
                offset,
                len,
            } => write!(
                f,
                "damaged: record {record} at byte offset {offset}: length {len} too large"
            ),
            Self::BadRecord {
                record,
                offset,
                codes,
            } => write!(
                f,
                "damaged: record {record} at byte offset {offset}: unexpected record type {codes:?}"
            ),
            Self::BadPayload {
                record,
                offset,
                len,
            } => write!(
                f,
                "damaged: record {record} at byte offset {offset}: bad payload ({len} bytes)"
            ),
            Self::BadParams { offset, error } => {
                write!(f, "damaged: parameters record at byte offset {offset}: {error}")
            }
            Self::TimeBackwards {
                record,
                offset,
                time_us,
                previous_us,
            } => write!(
                f,
                "damaged: record {record} at byte offset {offset}: time {time_us} µs before {previous_us} µs"
            ),
            Self::BadCount {
                record,
                offset,
                stored,
            } => write!(
                f,
                "damaged: end record {record} at byte offset {offset} counts {stored} records, the file has {record}"
            ),
            Self::TrailingBytes { offset } => {
                write!(f, "damaged: bytes after the end record at byte offset {offset}")
            }
        }
    }
}

impl std::error::Error for CaptureError {}

/// One raw record, CRC-checked.
struct RawRecord<'a> {
    index: u64,
    offset: u64,
    codes: [u8; 4],
    time_us: u64,
    payload: &'a [u8],
}

/// Walks the records of a file body, checking lengths and CRCs.
struct Records<'a> {
    data: &'a [u8],
    pos: usize,
    index: u64,
}

impl<'a> Records<'a> {
    fn next(&mut self) -> Result<Option<RawRecord<'a>>, CaptureError> {
        let rest = self.data.get(self.pos..).unwrap_or(&[]);
        if rest.is_empty() {
            return Ok(None);
        }
        let offset = self.pos as u64;
        let index = self.index;
        let truncated = CaptureError::Truncated {
            record: index,
            offset,
        };
        let header: &[u8; RECORD_HEADER_LEN] = rest
            .get(..RECORD_HEADER_LEN)
            .and_then(|h| h.try_into().ok())
            .ok_or(truncated)?;
        let codes = [header[0], header[1], header[2], header[3]];
        let mut t = [0u8; 8];
        t.copy_from_slice(&header[4..12]);
        let time_us = u64::from_le_bytes(t);
        let len = u32::from_le_bytes([header[12], header[13], header[14], header[15]]);
        let limit = if codes[0] == kind::PARAMS {
            MAX_PARAMS_LEN
        } else {
            MAX_PAYLOAD
        };
        let n = len as usize;
        if n > limit {
            // A damaged length field: say so, unless the CRC could not be checked anyway.
            return Err(CaptureError::TooLong {
                record: index,
                offset,
                len,
            });
        }
        let total = RECORD_HEADER_LEN + n + RECORD_CRC_LEN;
        let body = rest.get(..total).ok_or(truncated)?;
        let (covered, crc) = body.split_at(RECORD_HEADER_LEN + n);
        let stored = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
        let computed = RECORD_CRC.checksum(covered);
        if stored != computed {
            return Err(CaptureError::BadCrc {
                record: index,
                offset,
                stored,
                computed,
            });
        }
        self.pos += total;
        self.index += 1;
        Ok(Some(RawRecord {
            index,
            offset,
            codes,
            time_us,
            payload: &covered[RECORD_HEADER_LEN..],
        }))
    }
}

/// Reads and checks a capture file: only a regular file of at most [`MAX_FILE_LEN`] bytes is
/// read (a FIFO or a device is refused without reading, see [`crate::files`]).
pub fn read_capture_file(path: &Path) -> Result<Capture, CaptureError> {
    let bytes = read_regular_file(path, MAX_FILE_LEN).map_err(|e| match e {
        FileError::Io(kind) => CaptureError::Io(kind),
        FileError::NotRegular => CaptureError::NotRegularFile,
        FileError::TooLarge { len, .. } => CaptureError::TooLarge { len },
    })?;
    read_capture(&bytes)
}

/// Parses and checks a whole capture (module docs); any damage is an error, never a partial
/// capture.
pub fn read_capture(bytes: &[u8]) -> Result<Capture, CaptureError> {
    if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
        // A file cut inside the magic is as unreadable as a foreign one, but say truncated
        // when what is there matches.
        if bytes.len() < MAGIC.len() && MAGIC.starts_with(bytes) {
            return Err(CaptureError::Truncated {
                record: 0,
                offset: 0,
            });
        }
        return Err(CaptureError::BadMagic);
    }
    let header = bytes
        .get(MAGIC.len()..FILE_HEADER_LEN)
        .ok_or(CaptureError::Truncated {
            record: 0,
            offset: 0,
        })?;
    let version = u16::from_le_bytes([header[0], header[1]]);
    let flags = u16::from_le_bytes([header[2], header[3]]);
    if version != FORMAT_VERSION || flags != 0 {
        return Err(CaptureError::UnsupportedVersion { version, flags });
    }
    let mut recs = Records {
        data: bytes,
        pos: FILE_HEADER_LEN,
        index: 0,
    };
    let eof = |recs: &Records<'_>| CaptureError::Truncated {
        record: recs.index,
        offset: bytes.len() as u64,
    };

    let first = recs.next()?.ok_or_else(|| eof(&recs))?;
    if first.codes != [kind::PARAMS, 0, 0, 0] || first.time_us != 0 {
        return Err(bad_record(&first));
    }
    let text = std::str::from_utf8(first.payload).map_err(|_| bad_payload(&first))?;
    let params = CaptureParams::parse(text).map_err(|error| CaptureError::BadParams {
        offset: first.offset,
        error,
    })?;

    let mut events = Vec::new();
    let mut last_time = 0u64;
    loop {
        let r = recs.next()?.ok_or_else(|| eof(&recs))?;
        if r.time_us < last_time && r.codes[0] != kind::END {
            return Err(CaptureError::TimeBackwards {
                record: r.index,
                offset: r.offset,
                time_us: r.time_us,
                previous_us: last_time,
            });
        }
        match r.codes {
            [kind::END, 0, 0, 0] => {
                if r.time_us < last_time {
                    return Err(CaptureError::TimeBackwards {
                        record: r.index,
                        offset: r.offset,
                        time_us: r.time_us,
                        previous_us: last_time,
                    });
                }
                let count: [u8; 8] = r.payload.try_into().map_err(|_| bad_payload(&r))?;
                let stored = u64::from_le_bytes(count);
                if stored != r.index {
                    return Err(CaptureError::BadCount {
                        record: r.index,
                        offset: r.offset,
                        stored,
                    });
                }
                if recs.pos != bytes.len() {
                    return Err(CaptureError::TrailingBytes {
                        offset: recs.pos as u64,
                    });
                }
                return Ok(Capture {
                    params,
                    events,
                    end_time_us: r.time_us,
                    records: r.index + 1,
                });
            }
            [kind::DATA, link @ (1 | 2), dir @ (0 | 1), 0] => {
                if r.payload.is_empty() {
                    return Err(bad_payload(&r));
                }
                last_time = r.time_us;
                events.push(Event {
                    record: r.index,
                    offset: r.offset,
                    time_us: r.time_us,
                    kind: EventKind::Serial {
                        link: if link == 1 {
                            CaptureLink::Urg
                        } else {
                            CaptureLink::Gp9
                        },
                        direction: if dir == 0 {
                            Direction::ToDevice
                        } else {
                            Direction::ToHost
                        },
                        bytes: r.payload.to_vec(),
                    },
                });
            }
            [kind::DATA, 3, 0, sub @ (base_sub::EXCHANGE | base_sub::MAILBOX_REQUEST)] => {
                last_time = r.time_us;
                let answer = recs.next()?.ok_or_else(|| eof(&recs))?;
                if answer.time_us != r.time_us {
                    return Err(bad_record(&answer));
                }
                let kind = if sub == base_sub::EXCHANGE {
                    let mut commands = [[0u8; WHEEL_COMMAND_LEN]; WHEELS];
                    if r.payload.len() != EXCHANGE_LEN {
                        return Err(bad_payload(&r));
                    }
                    for (c, p) in commands
                        .iter_mut()
                        .zip(r.payload.chunks_exact(WHEEL_COMMAND_LEN))
                    {
                        c.copy_from_slice(p);
                    }
                    let result = match answer.codes {
                        [kind::DATA, 3, 1, base_sub::STATUSES] => {
                            if answer.payload.len() != STATUSES_LEN {
                                return Err(bad_payload(&answer));
                            }
                            let mut st = [[0u8; STATUS_LEN]; WHEELS];
                            for (s, p) in st.iter_mut().zip(answer.payload.chunks_exact(STATUS_LEN))
                            {
                                s.copy_from_slice(p);
                            }
                            Ok(st)
                        }
                        [kind::DATA, 3, 1, base_sub::LINK_ERROR] => {
                            Err(decode_link_error(answer.payload)
                                .ok_or_else(|| bad_payload(&answer))?)
                        }
                        _ => return Err(bad_record(&answer)),
                    };
                    EventKind::Exchange { commands, result }
                } else {
                    let p: &[u8; MAILBOX_REQUEST_LEN] =
                        r.payload.try_into().map_err(|_| bad_payload(&r))?;
                    let wheel = u32::from_le_bytes([p[0], p[1], p[2], p[3]]);
                    let mut request = [0u8; 8];
                    request.copy_from_slice(&p[4..]);
                    let result = match answer.codes {
                        [kind::DATA, 3, 1, base_sub::MAILBOX_REPLY] => Ok(answer
                            .payload
                            .try_into()
                            .map_err(|_| bad_payload(&answer))?),
                        [kind::DATA, 3, 1, base_sub::LINK_ERROR] => {
                            Err(decode_link_error(answer.payload)
                                .ok_or_else(|| bad_payload(&answer))?)
                        }
                        _ => return Err(bad_record(&answer)),
                    };
                    EventKind::Mailbox {
                        wheel,
                        request,
                        result,
                    }
                };
                events.push(Event {
                    record: r.index,
                    offset: r.offset,
                    time_us: r.time_us,
                    kind,
                });
            }
            _ => return Err(bad_record(&r)),
        }
    }
}

fn bad_record(r: &RawRecord<'_>) -> CaptureError {
    CaptureError::BadRecord {
        record: r.index,
        offset: r.offset,
        codes: r.codes,
    }
}

fn bad_payload(r: &RawRecord<'_>) -> CaptureError {
    CaptureError::BadPayload {
        record: r.index,
        offset: r.offset,
        len: r.payload.len() as u32,
    }
}

/// Where each record of a well-formed capture starts: `(offset, length)` of every record in
/// file order, for tools that edit captures (and for the tests). Stops at the first record
/// that does not fit.
pub fn record_spans(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut pos = FILE_HEADER_LEN;
    while let Some(h) = bytes.get(pos..pos + RECORD_HEADER_LEN) {
        let n = u32::from_le_bytes([h[12], h[13], h[14], h[15]]) as usize;
        let total = RECORD_HEADER_LEN + n + RECORD_CRC_LEN;
        if n > MAX_PAYLOAD || bytes.len() - pos < total {
            break;
        }
        out.push((pos, total));
        pos += total;
    }
    out
}

/// Recomputes the CRC of the record spanning `bytes[offset..offset + len]` (after an edit).
pub fn fix_record_crc(bytes: &mut [u8], offset: usize, len: usize) -> bool {
    let Some(rec) = bytes.get_mut(offset..offset + len) else {
        return false;
    };
    if len < RECORD_HEADER_LEN + RECORD_CRC_LEN {
        return false;
    }
    let (covered, crc) = rec.split_at_mut(len - RECORD_CRC_LEN);
    crc.copy_from_slice(&RECORD_CRC.checksum(covered).to_le_bytes());
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> CaptureParams {
        CaptureParams {
            rota_sim_version: "0.1.0".into(),
            world_path: "worlds/a b\\c\nd.toml".into(),
            world_hash: Some(0x0123_4567_89ab_cdef),
            cell_size_m: Some(0.05),
            bounds: None,
            start: [0.1, -2.5, std::f64::consts::FRAC_PI_3],
            goal: [1.0 / 3.0, 7.25],
            planner: PlannerKind::Thesis,
            noise: NoiseModel::Datasheet,
            seed: u64::MAX,
            goal_as_latlon: true,
            max_sim_time_s: 15.0,
            gp9_home: [38.75, -9.125],
            grid: [0.1, -0.3, 0.01],
            cycle_us: 10_000,
        }
    }

    fn sample() -> Vec<u8> {
        let w = CaptureWriter::new(Vec::new(), &params()).unwrap();
        let mut taps = w.taps();
        taps.urg.bytes(Direction::ToDevice, b"M");
        taps.urg.bytes(Direction::ToDevice, b"D");
        taps.gp9.bytes(Direction::ToHost, b"snp");
        taps.clock.store(10_000, Ordering::Relaxed);
        taps.urg.bytes(Direction::ToHost, b"MD\n");
        let st = [[7u8; STATUS_LEN]; WHEELS];
        taps.base.exchange(&[[1, 2, 3, 4, 5]; WHEELS], Ok(&st));
        taps.base.mailbox(
            2,
            b"\x01\x88\0\0\0\0\0\0",
            Err(LinkErrorKind::MailboxTimeout),
        );
        w.finish().unwrap()
    }

    #[test]
    fn params_round_trip_exactly() {
        let p = params();
        assert_eq!(CaptureParams::parse(&p.to_text()).unwrap(), p);
    }

    #[test]
    fn params_missing_key_and_bad_line() {
        let text = params().to_text().replace("seed=", "sed=");
        assert_eq!(
            CaptureParams::parse(&text),
            Err(ParamsError::Missing { key: "seed" })
        );
        let text = params().to_text().replace("goal=", "goal=1,");
        assert!(matches!(
            CaptureParams::parse(&text),
            Err(ParamsError::BadLine { .. })
        ));
    }

    #[test]
    fn written_capture_reads_back() {
        let bytes = sample();
        let c = read_capture(&bytes).unwrap();
        assert_eq!(c.params, params());
        assert_eq!(c.end_time_us, 10_000);
        assert_eq!(c.events.len(), 5);
        // "M" and "D" were merged into one record.
        assert_eq!(
            c.events[0].kind,
            EventKind::Serial {
                link: CaptureLink::Urg,
                direction: Direction::ToDevice,
                bytes: b"MD".to_vec()
            }
        );
        assert_eq!(c.events[2].time_us, 10_000);
        assert_eq!(
            c.events[3].kind,
            EventKind::Exchange {
                commands: [[1, 2, 3, 4, 5]; WHEELS],
                result: Ok([[7u8; STATUS_LEN]; WHEELS])
            }
        );
        assert_eq!(
            c.events[4].kind,
            EventKind::Mailbox {
                wheel: 2,
                request: *b"\x01\x88\0\0\0\0\0\0",
                result: Err(LinkErrorKind::MailboxTimeout)
            }
        );
        // params, 3 serial, 2 + 2 base, end
        assert_eq!(c.records, 9);
    }

    #[test]
    fn every_single_byte_flip_is_detected() {
        let bytes = sample();
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x10;
            assert!(read_capture(&b).is_err(), "flip at {i} went unnoticed");
        }
    }

    #[test]
    fn crc_error_names_record_and_offset() {
        let mut bytes = sample();
        let spans = record_spans(&bytes);
        let (off, len) = spans[2];
        bytes[off + RECORD_HEADER_LEN] ^= 1;
        match read_capture(&bytes) {
            Err(CaptureError::BadCrc { record, offset, .. }) => {
                assert_eq!(record, 2);
                assert_eq!(offset, off as u64);
            }
            other => panic!("{other:?}"),
        }
        assert!(fix_record_crc(&mut bytes, off, len));
        assert!(read_capture(&bytes).is_ok());
    }

    #[test]
    fn every_truncation_is_detected() {
        let bytes = sample();
        for n in 0..bytes.len() {
            let e = read_capture(&bytes[..n]).unwrap_err();
            if n >= MAGIC.len() {
                assert!(
                    matches!(e, CaptureError::Truncated { .. }),
                    "cut at {n}: {e:?}"
                );
            }
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert_eq!(
            read_capture(&longer),
            Err(CaptureError::TrailingBytes {
                offset: bytes.len() as u64
            })
        );
    }

    #[test]
    fn link_errors_round_trip() {
        for e in [
            LinkErrorKind::Transport(()),
            LinkErrorKind::WorkingCounter {
                expected: 12,
                received: 65535,
            },
            LinkErrorKind::NotOperational,
            LinkErrorKind::MailboxTimeout,
            LinkErrorKind::InvalidWheel { wheel: 9 },
        ] {
            assert_eq!(decode_link_error(&encode_link_error(e)), Some(e));
        }
        assert_eq!(decode_link_error(&[9, 0, 0, 0, 0, 0, 0, 0, 0]), None);
        assert_eq!(decode_link_error(&[1, 0, 0]), None);
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(data in proptest::collection::vec(proptest::num::u8::ANY, 0..600)) {
            let _ = read_capture(&data);
            let mut with_magic = MAGIC.to_vec();
            with_magic.extend_from_slice(&[1, 0, 0, 0]);
            with_magic.extend_from_slice(&data);
            let _ = read_capture(&with_magic);
        }

        #[test]
        fn edited_records_with_fixed_crc_never_panic(pos in 0usize..4096, val in proptest::num::u8::ANY) {
            let mut bytes = sample();
            let spans = record_spans(&bytes);
            let i = pos % bytes.len();
            bytes[i] = val;
            if let Some(&(off, len)) = spans.iter().find(|(o, l)| i >= *o && i < o + l) {
                fix_record_crc(&mut bytes, off, len);
            }
            let _ = read_capture(&bytes);
        }
    }
}
