//! Replay of a capture file (`rota-sim replay CAPTURE`, docs/interfaces.md).
//!
//! The firmware is rebuilt exactly as the runner built it, from the capture's parameters alone
//! (planner, goal, GP9 home, grid geometry: the world is not loaded, since every byte the
//! firmware saw is in the capture). Then the same simulated clock is stepped, one
//! [`CYCLE_US`] cycle at a time, in the runner's order:
//! 1. the recorded device → firmware bytes of this cycle (and any earlier ones not yet
//!    delivered) are queued on the URG and GP9 links, as the emulators queued them;
//! 2. [`Controller::poll`] runs once; its base transactions are answered with the recorded
//!    statuses and mailbox replies, and its base requests compared with the recorded ones as
//!    they happen;
//! 3. every byte the firmware wrote to the URG and GP9 in this poll is compared with the
//!    recording, and what the recording holds for this cycle but the firmware did not send is a
//!    difference too.
//!
//! Offsets count the bytes the firmware sent on one link since the start: for the serial links
//! the bytes themselves, for the base each transaction's subtype byte (1 exchange, 3 mailbox)
//! followed by its request payload (the `capture` module docs), so an exchange where a mailbox
//! transaction was recorded shows up as a difference in that first byte.

use crate::capture::{base_sub, Capture, CaptureLink, Event, EventKind, WORLD_HASH};
use crate::files::read_regular_file;
use crate::link::{ByteLink, DevicePort, Direction, HostPort};
use crate::rig::{controller_config, firmware_goal, with_planner, PlannerRun, CYCLE_US};
use crate::stack::{on_big_stack, FIRMWARE_STACK_BYTES};
use crate::world::limits::MAX_WORLD_FILE_LEN;
use rota_firmware::controller::{Controller, Maps};
use rota_firmware::drivers::base::{BaseLink, LinkError, LinkErrorKind, Wheel, STATUS_LEN, WHEELS};
use rota_firmware::drivers::gp9::GeoPoint;
use rota_firmware::geometry::Point2;
use rota_firmware::map::{ClearanceGrid, GridGeometry, OccupancyGrid};
use rota_firmware::nav::NavMode;
use rota_firmware::plan::Planner;
use rota_firmware::time::Instant;
use rota_protocol::youbot::WHEEL_COMMAND_LEN;
use std::fmt;
use std::path::Path;

/// The first place where the firmware's bytes and the recording part.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Difference {
    /// The link.
    pub link: CaptureLink,
    /// Offset in the firmware's outgoing byte stream on that link (module docs).
    pub offset: u64,
    /// Simulated time of the cycle, µs.
    pub time_us: u64,
    /// The recorded byte; `None` when the recording has nothing at this time (the firmware sent
    /// more, or earlier, than recorded).
    pub expected: Option<u8>,
    /// The firmware's byte; `None` when it sent nothing where the recording has a byte.
    pub got: Option<u8>,
    /// Index of the record holding the expected byte, if any.
    pub record: Option<u64>,
}

impl fmt::Display for Difference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fn byte(b: Option<u8>) -> String {
            match b {
                Some(b) if b.is_ascii_graphic() || b == b' ' => {
                    format!("0x{b:02x} '{}'", b as char)
                }
                Some(b) => format!("0x{b:02x}"),
                None => "nothing".into(),
            }
        }
        write!(
            f,
            "difference: link {}, offset {}, expected {}, got {} (cycle at t = {:.2} s",
            self.link.name(),
            self.offset,
            byte(self.expected),
            byte(self.got),
            self.time_us as f64 * 1e-6
        )?;
        match self.record {
            Some(r) => write!(f, ", record {r})"),
            None => write!(f, ")"),
        }
    }
}

/// What a replay of a matching capture covered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReplayStats {
    /// Control cycles stepped (10 ms of simulated time each, one `Controller::poll`).
    pub cycles: u64,
    /// Laser scans the firmware processed (`run --json`'s `cycles` and `scans`).
    pub scans: u64,
    /// Bytes the firmware sent on the URG link, all matching.
    pub urg_bytes: u64,
    /// Bytes the firmware sent on the GP9 link, all matching.
    pub gp9_bytes: u64,
    /// Process-data exchanges, all matching.
    pub exchanges: u64,
    /// Mailbox transactions, all matching.
    pub mailbox: u64,
    /// Bytes fed to the firmware (URG, GP9, base answers).
    pub fed_bytes: u64,
}

/// The verdict of a replay.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplayOutcome {
    /// Every byte matched.
    Identical(ReplayStats),
    /// The first difference.
    Different(Difference),
}

/// A capture this build cannot replay (it is readable, but not by this runner).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplayError {
    /// The capture was stepped with another cycle length.
    CycleLength {
        /// The capture's cycle, µs.
        captured_us: u64,
        /// This build's cycle, µs.
        supported_us: u64,
    },
    /// The grid geometry in the parameters is unusable (non-finite or non-positive cell).
    BadGrid,
}

impl fmt::Display for ReplayError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::CycleLength {
                captured_us,
                supported_us,
            } => write!(
                f,
                "captured with {captured_us} µs cycles, this build steps {supported_us} µs"
            ),
            Self::BadGrid => write!(f, "unusable grid geometry in the parameters"),
        }
    }
}

impl std::error::Error for ReplayError {}

/// Whether the world file named in the capture still has the captured bytes: `None` when the
/// capture has no hash or the file cannot be read (replay does not need it). Only a regular
/// file of at most [`MAX_WORLD_FILE_LEN`] bytes is read: a capture naming `/dev/zero` or a
/// FIFO gets `None` at once, without reading it.
pub fn world_matches(capture: &Capture, base_dir: &Path) -> Option<bool> {
    let want = capture.params.world_hash?;
    let path = Path::new(&capture.params.world_path);
    let path = if path.is_absolute() {
        path.to_path_buf()
    } else {
        base_dir.join(path)
    };
    let bytes = read_regular_file(&path, MAX_WORLD_FILE_LEN).ok()?;
    Some(WORLD_HASH.checksum(&bytes) == want)
}

/// Replays `capture` (module docs). Runs on a thread with a large stack (the maps are
/// megabytes), so it may be called from any thread.
pub fn replay(capture: &Capture) -> Result<ReplayOutcome, ReplayError> {
    if capture.params.cycle_us != CYCLE_US {
        return Err(ReplayError::CycleLength {
            captured_us: capture.params.cycle_us,
            supported_us: CYCLE_US,
        });
    }
    let [cx, cy, res] = capture.params.grid;
    if !(cx.is_finite() && cy.is_finite() && res.is_finite() && res > 0.0) {
        return Err(ReplayError::BadGrid);
    }
    Ok(on_big_stack(FIRMWARE_STACK_BYTES, "replay", || {
        replay_on_this_thread(capture)
    }))
}

fn replay_on_this_thread(capture: &Capture) -> ReplayOutcome {
    let [cx, cy, res] = capture.params.grid;
    let geometry = GridGeometry {
        centre: Point2::new(cx, cy),
        resolution_m: res,
    };
    let mut maps = Box::new(Maps {
        grid: OccupancyGrid::new(geometry),
        clearance: ClearanceGrid::new(),
    });
    maps.reset(geometry);
    with_planner(
        capture.params.planner,
        capture.params.noise,
        Replayer { capture, maps },
    )
}

struct Replayer<'c> {
    capture: &'c Capture,
    maps: Box<Maps>,
}

impl PlannerRun for Replayer<'_> {
    type Output = ReplayOutcome;

    fn run<P: Planner>(mut self, planner: &mut P, nav_mode: NavMode) -> ReplayOutcome {
        run(self.capture, &mut self.maps, planner, nav_mode)
    }
}

/// Recorded firmware → device bytes of one serial link, consumed as the firmware sends.
struct Expected<'c> {
    link: CaptureLink,
    chunks: Vec<&'c Event>,
    chunk: usize,
    pos: usize,
    offset: u64,
}

impl<'c> Expected<'c> {
    fn new(link: CaptureLink, events: &'c [Event]) -> Self {
        let chunks = events
            .iter()
            .filter(|e| {
                matches!(&e.kind, EventKind::Serial { link: l, direction: Direction::ToDevice, .. } if *l == link)
            })
            .collect();
        Self {
            link,
            chunks,
            chunk: 0,
            pos: 0,
            offset: 0,
        }
    }

    /// The next recorded byte if it was sent at or before `now`, with its record index.
    fn due(&self, now: u64) -> Option<(u8, u64)> {
        let e = self.chunks.get(self.chunk)?;
        let EventKind::Serial { bytes, .. } = &e.kind else {
            return None;
        };
        if e.time_us > now {
            return None;
        }
        bytes.get(self.pos).map(|&b| (b, e.record))
    }

    fn advance(&mut self) {
        self.offset += 1;
        self.pos += 1;
        if let Some(EventKind::Serial { bytes, .. }) = self.chunks.get(self.chunk).map(|e| &e.kind)
        {
            if self.pos >= bytes.len() {
                self.chunk += 1;
                self.pos = 0;
            }
        }
    }

    /// Compares what the firmware sent in the cycle at `now`, then requires that nothing
    /// recorded for this cycle is left.
    fn check(&mut self, now: u64, got: &[u8]) -> Result<(), Difference> {
        for &g in got {
            match self.due(now) {
                Some((b, _)) if b == g => self.advance(),
                other => return Err(self.difference(now, other, Some(g))),
            }
        }
        match self.due(now) {
            Some(exp) => Err(self.difference(now, Some(exp), None)),
            None => Ok(()),
        }
    }

    fn difference(&self, now: u64, exp: Option<(u8, u64)>, got: Option<u8>) -> Difference {
        Difference {
            link: self.link,
            offset: self.offset,
            time_us: now,
            expected: exp.map(|e| e.0),
            got,
            record: exp.map(|e| e.1),
        }
    }
}

/// A recorded base transaction: what the firmware must send, and the answer it gets.
struct BaseTxn {
    time_us: u64,
    record: u64,
    request: Vec<u8>,
    answer: Answer,
}

enum Answer {
    Statuses([[u8; STATUS_LEN]; WHEELS]),
    Reply([u8; 8]),
    Error(LinkErrorKind),
}

/// The transport error of a replayed base: the capture only keeps the error's kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordedTransportError;

/// Answers base transactions from the recording and checks their requests.
struct ReplayBase {
    txns: Vec<BaseTxn>,
    next: usize,
    offset: u64,
    now: u64,
    difference: Option<Difference>,
    exchanges: u64,
    mailbox: u64,
    fed: u64,
}

impl ReplayBase {
    fn new(events: &[Event]) -> Self {
        let mut txns = Vec::new();
        for e in events {
            let (request, answer) = match &e.kind {
                EventKind::Exchange { commands, result } => {
                    let mut r = vec![base_sub::EXCHANGE];
                    r.extend_from_slice(commands.as_flattened());
                    let a = match result {
                        Ok(s) => Answer::Statuses(*s),
                        Err(k) => Answer::Error(*k),
                    };
                    (r, a)
                }
                EventKind::Mailbox {
                    wheel,
                    request,
                    result,
                } => {
                    let mut r = vec![base_sub::MAILBOX_REQUEST];
                    r.extend_from_slice(&u32::from(u8::from(*wheel)).to_le_bytes());
                    r.extend_from_slice(request);
                    let a = match result {
                        Ok(reply) => Answer::Reply(*reply),
                        Err(k) => Answer::Error(*k),
                    };
                    (r, a)
                }
                EventKind::Serial { .. } => continue,
            };
            txns.push(BaseTxn {
                time_us: e.time_us,
                record: e.record,
                request,
                answer,
            });
        }
        Self {
            txns,
            next: 0,
            offset: 0,
            now: 0,
            difference: None,
            exchanges: 0,
            mailbox: 0,
            fed: 0,
        }
    }

    /// Matches the firmware's request against the next recorded transaction; its answer if
    /// they agree.
    fn transact(&mut self, got: &[u8]) -> Option<&Answer> {
        if self.difference.is_some() {
            return None;
        }
        let now = self.now;
        let txn = self.txns.get(self.next).filter(|t| t.time_us <= now);
        let Some(txn) = txn else {
            self.difference = Some(Difference {
                link: CaptureLink::Base,
                offset: self.offset,
                time_us: now,
                expected: None,
                got: got.first().copied(),
                record: None,
            });
            return None;
        };
        for (i, &g) in got.iter().enumerate() {
            let exp = txn.request.get(i).copied();
            if exp != Some(g) {
                self.difference = Some(Difference {
                    link: CaptureLink::Base,
                    offset: self.offset + i as u64,
                    time_us: now,
                    expected: exp,
                    got: Some(g),
                    record: exp.map(|_| txn.record),
                });
                return None;
            }
        }
        if let Some(&exp) = txn.request.get(got.len()) {
            self.difference = Some(Difference {
                link: CaptureLink::Base,
                offset: self.offset + got.len() as u64,
                time_us: now,
                expected: Some(exp),
                got: None,
                record: Some(txn.record),
            });
            return None;
        }
        self.offset += got.len() as u64;
        self.next += 1;
        self.txns.get(self.next - 1).map(|t| &t.answer)
    }

    /// After a poll: a recorded transaction due by now that the firmware did not make.
    fn check_cycle(&mut self) -> Result<(), Difference> {
        if let Some(d) = self.difference {
            return Err(d);
        }
        match self.txns.get(self.next) {
            Some(t) if t.time_us <= self.now => Err(Difference {
                link: CaptureLink::Base,
                offset: self.offset,
                time_us: self.now,
                expected: t.request.first().copied(),
                got: None,
                record: Some(t.record),
            }),
            _ => Ok(()),
        }
    }
}

fn to_link_error(k: LinkErrorKind) -> LinkError<RecordedTransportError> {
    k.map_transport(|()| RecordedTransportError)
}

impl BaseLink for ReplayBase {
    type Error = RecordedTransportError;

    fn exchange(
        &mut self,
        commands: &[[u8; WHEEL_COMMAND_LEN]; WHEELS],
        statuses: &mut [[u8; STATUS_LEN]; WHEELS],
    ) -> Result<(), LinkError<Self::Error>> {
        let mut got = vec![base_sub::EXCHANGE];
        got.extend_from_slice(commands.as_flattened());
        // After a difference the replay stops at the end of this poll; until then the base is
        // simply not there.
        let answer = match self.transact(&got) {
            Some(Answer::Statuses(s)) => Ok(*s),
            Some(Answer::Error(k)) => Err(to_link_error(*k)),
            Some(Answer::Reply(_)) | None => Err(LinkError::NotOperational),
        };
        match answer {
            Ok(s) => {
                *statuses = s;
                self.exchanges += 1;
                self.fed += (STATUS_LEN * WHEELS) as u64;
                Ok(())
            }
            Err(e) => {
                if self.difference.is_none() {
                    self.exchanges += 1;
                }
                Err(e)
            }
        }
    }

    fn mailbox(
        &mut self,
        wheel: Wheel,
        request: &[u8; 8],
    ) -> Result<[u8; 8], LinkError<Self::Error>> {
        let mut got = vec![base_sub::MAILBOX_REQUEST];
        got.extend_from_slice(&u32::from(u8::from(wheel)).to_le_bytes());
        got.extend_from_slice(request);
        let answer = match self.transact(&got) {
            Some(Answer::Reply(r)) => Ok(*r),
            Some(Answer::Error(k)) => Err(to_link_error(*k)),
            Some(Answer::Statuses(_)) | None => Err(LinkError::NotOperational),
        };
        if self.difference.is_none() {
            self.mailbox += 1;
            if answer.is_ok() {
                self.fed += 8;
            }
        }
        answer
    }
}

/// Recorded device → firmware bytes of one serial link, delivered by time.
struct Feed<'c> {
    chunks: Vec<(u64, &'c [u8])>,
    next: usize,
}

impl<'c> Feed<'c> {
    fn new(link: CaptureLink, events: &'c [Event]) -> Self {
        let chunks = events
            .iter()
            .filter_map(|e| match &e.kind {
                EventKind::Serial {
                    link: l,
                    direction: Direction::ToHost,
                    bytes,
                } if *l == link => Some((e.time_us, bytes.as_slice())),
                _ => None,
            })
            .collect();
        Self { chunks, next: 0 }
    }

    /// Queues every chunk recorded at or before `now` on `port`; returns the bytes queued.
    fn deliver(&mut self, now: u64, port: &mut DevicePort) -> u64 {
        let mut n = 0;
        while let Some(&(t, bytes)) = self.chunks.get(self.next) {
            if t > now {
                break;
            }
            port.write(bytes);
            n += bytes.len() as u64;
            self.next += 1;
        }
        n
    }
}

fn run<P: Planner>(
    capture: &Capture,
    maps: &mut Maps,
    planner: &mut P,
    nav_mode: NavMode,
) -> ReplayOutcome {
    let p = &capture.params;
    let home = GeoPoint {
        lat_deg: p.gp9_home[0],
        lon_deg: p.gp9_home[1],
    };
    let goal = firmware_goal((p.goal[0], p.goal[1]), p.goal_as_latlon, home);
    let mut controller = Controller::new(controller_config(nav_mode, p.noise), maps, planner, goal);
    let (mut urg_host, mut urg_dev): (HostPort, DevicePort) = ByteLink::new().split();
    let (mut gp9_host, mut gp9_dev) = ByteLink::new().split();
    let events = capture.events.as_slice();
    let mut urg_feed = Feed::new(CaptureLink::Urg, events);
    let mut gp9_feed = Feed::new(CaptureLink::Gp9, events);
    let mut urg_exp = Expected::new(CaptureLink::Urg, events);
    let mut gp9_exp = Expected::new(CaptureLink::Gp9, events);
    let mut base = ReplayBase::new(events);
    let mut stats = ReplayStats::default();
    let mut sent = Vec::with_capacity(4096);
    let mut now = 0u64;
    while now <= capture.end_time_us {
        stats.fed_bytes += urg_feed.deliver(now, &mut urg_dev);
        stats.fed_bytes += gp9_feed.deliver(now, &mut gp9_dev);
        base.now = now;
        let report = controller.poll(
            Instant::from_micros(now),
            &mut urg_host,
            &mut gp9_host,
            &mut base,
        );
        stats.cycles += 1;
        stats.scans += u64::from(report.scan_processed);
        // The controller's own order within a poll: GP9, URG, base.
        sent.clear();
        gp9_dev.read_all(&mut sent);
        if let Err(d) = gp9_exp.check(now, &sent) {
            return ReplayOutcome::Different(d);
        }
        sent.clear();
        urg_dev.read_all(&mut sent);
        if let Err(d) = urg_exp.check(now, &sent) {
            return ReplayOutcome::Different(d);
        }
        if let Err(d) = base.check_cycle() {
            return ReplayOutcome::Different(d);
        }
        // An end time near u64::MAX (an edited capture) ends the replay instead of overflowing.
        match now.checked_add(CYCLE_US) {
            Some(t) => now = t,
            None => break,
        }
    }
    stats.urg_bytes = urg_exp.offset;
    stats.gp9_bytes = gp9_exp.offset;
    stats.exchanges = base.exchanges;
    stats.mailbox = base.mailbox;
    stats.fed_bytes += base.fed;
    ReplayOutcome::Identical(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn serial(record: u64, time_us: u64, link: CaptureLink, dir: Direction, b: &[u8]) -> Event {
        Event {
            record,
            offset: 0,
            time_us,
            kind: EventKind::Serial {
                link,
                direction: dir,
                bytes: b.to_vec(),
            },
        }
    }

    fn urg_out(record: u64, time_us: u64, b: &[u8]) -> Event {
        serial(record, time_us, CaptureLink::Urg, Direction::ToDevice, b)
    }

    #[test]
    fn serial_bytes_must_match_in_content_and_cycle() {
        let events = [
            urg_out(1, 0, b"QT\n"),
            serial(2, 0, CaptureLink::Urg, Direction::ToHost, b"QT\n00P\n\n"),
            urg_out(3, 20_000, b"MD"),
        ];
        // Exactly as recorded, split differently over the cycles' writes.
        let mut e = Expected::new(CaptureLink::Urg, &events);
        assert_eq!(e.check(0, b"QT\n"), Ok(()));
        assert_eq!(e.check(10_000, b""), Ok(()));
        assert_eq!(e.check(20_000, b"MD"), Ok(()));
        assert_eq!(e.offset, 5);
        // A wrong byte.
        let mut e = Expected::new(CaptureLink::Urg, &events);
        let d = e.check(0, b"QX\n").unwrap_err();
        assert_eq!(
            (d.offset, d.expected, d.got, d.record),
            (1, Some(b'T'), Some(b'X'), Some(1))
        );
        // Sent too early: the recording has nothing due at 10 ms.
        let mut e = Expected::new(CaptureLink::Urg, &events);
        e.check(0, b"QT\n").unwrap();
        let d = e.check(10_000, b"M").unwrap_err();
        assert_eq!((d.offset, d.expected, d.got), (3, None, Some(b'M')));
        // Sent too little.
        let mut e = Expected::new(CaptureLink::Urg, &events);
        let d = e.check(0, b"QT").unwrap_err();
        assert_eq!((d.offset, d.expected, d.got), (2, Some(b'\n'), None));
    }

    #[test]
    fn feed_delivers_by_time_and_only_its_link() {
        let events = [
            serial(1, 0, CaptureLink::Gp9, Direction::ToHost, b"snp"),
            serial(2, 0, CaptureLink::Urg, Direction::ToHost, b"ab"),
            urg_out(3, 0, b"zz"),
            serial(4, 20_000, CaptureLink::Urg, Direction::ToHost, b"c"),
        ];
        let mut feed = Feed::new(CaptureLink::Urg, &events);
        let (_host, mut dev) = ByteLink::new().split();
        assert_eq!(feed.deliver(0, &mut dev), 2);
        assert_eq!(feed.deliver(10_000, &mut dev), 0);
        assert_eq!(feed.deliver(20_000, &mut dev), 1);
    }

    #[test]
    fn base_answers_matching_requests_and_flags_others() {
        let st = [[9u8; STATUS_LEN]; WHEELS];
        let events = [
            Event {
                record: 1,
                offset: 0,
                time_us: 0,
                kind: EventKind::Mailbox {
                    wheel: Wheel::FrontRight,
                    request: [1, 136, 0, 0, 0, 0, 0, 0],
                    result: Ok(*b"1632V200"),
                },
            },
            Event {
                record: 3,
                offset: 0,
                time_us: 0,
                kind: EventKind::Exchange {
                    commands: [[0, 0, 0, 0, 2]; WHEELS],
                    result: Ok(st),
                },
            },
            Event {
                record: 5,
                offset: 0,
                time_us: 10_000,
                kind: EventKind::Exchange {
                    commands: [[0, 0, 0, 0, 2]; WHEELS],
                    result: Err(LinkErrorKind::WorkingCounter {
                        expected: 12,
                        received: 3,
                    }),
                },
            },
        ];
        let mut b = ReplayBase::new(&events);
        assert_eq!(
            b.mailbox(Wheel::FrontRight, &[1, 136, 0, 0, 0, 0, 0, 0]),
            Ok(*b"1632V200")
        );
        let mut got = [[0u8; STATUS_LEN]; WHEELS];
        assert_eq!(b.exchange(&[[0, 0, 0, 0, 2]; WHEELS], &mut got), Ok(()));
        assert_eq!(got, st);
        assert_eq!(b.check_cycle(), Ok(()));
        b.now = 10_000;
        assert_eq!(
            b.exchange(&[[0, 0, 0, 0, 2]; WHEELS], &mut got),
            Err(LinkError::WorkingCounter {
                expected: 12,
                received: 3
            })
        );
        assert_eq!(b.check_cycle(), Ok(()));
        // Nothing more is recorded: another exchange is a difference at the stream's end
        // (13 + 21 + 21 bytes).
        b.now = 20_000;
        assert!(b.exchange(&[[0, 0, 0, 0, 2]; WHEELS], &mut got).is_err());
        let d = b.check_cycle().unwrap_err();
        assert_eq!((d.offset, d.expected, d.got), (55, None, Some(1)));

        // A mailbox where an exchange was recorded: the subtype byte differs.
        let mut b = ReplayBase::new(&events[1..]);
        assert!(b.mailbox(Wheel::FrontLeft, &[0; 8]).is_err());
        let d = b.check_cycle().unwrap_err();
        assert_eq!((d.offset, d.expected, d.got), (0, Some(1), Some(3)));

        // A recorded transaction the firmware skipped.
        let mut b = ReplayBase::new(&events);
        let d = b.check_cycle().unwrap_err();
        assert_eq!(
            (d.offset, d.expected, d.got, d.record),
            (0, Some(3), None, Some(1))
        );
    }
}
