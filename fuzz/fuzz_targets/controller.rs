//! Drives the whole `Controller` from arbitrary bytes: a stream of steps putting bytes on the
//! URG and GP9 links, choosing what the base answers (statuses, mailbox replies, link errors),
//! and advancing time by 0..=200 ms (zero included) with one `poll` per time step.
//!
//! Besides raw bytes, some steps make the devices answer well-formed (the URG answers the
//! controller's last request, scans with fuzz-chosen ranges, GP9 broadcasts with fuzz-chosen
//! values, acknowledgements of the GP9's configuration): raw bytes alone rarely get a URG
//! through its handshake, and the planner and navigator are behind it. Under `cfg(fuzzing)` the
//! protocol crate accepts any checksum, so mutated device bytes get through as well.
//!
//! Asserted: no panic (the build has overflow checks), and no motion is commanded unless a scan
//! was processed within `ControllerConfig::default().scan_timeout`.
#![no_main]

use std::cell::RefCell;
use std::collections::VecDeque;

use embedded_hal_nb::nb;
use embedded_hal_nb::serial::{ErrorKind, ErrorType, Read, Write};
use libfuzzer_sys::fuzz_target;
use rota_firmware::controller::{Controller, ControllerConfig, Goal, Maps};
use rota_firmware::drivers::base::{BaseLink, LinkError, Wheel};
use rota_firmware::geometry::Point2;
use rota_firmware::map::{ClearanceGrid, GridGeometry, OccupancyGrid};
use rota_firmware::plan::clearway::{ClearwayConfig, ClearwayPlanner};
use rota_firmware::plan::thesis::{ThesisConfig, ThesisPlanner};
use rota_firmware::plan::Planner;
use rota_firmware::time::Instant;
use rota_protocol::gp9::registers::{f32_to_word, i16_pair, GpsStatus, Health};
use rota_protocol::gp9::{Address, Framer, FramerEvent, PacketRepr, MAX_PACKET_LEN};
use rota_protocol::scip::{Body, Encoding, InfoLine, ReplyRepr, Status, StatusLine};

/// The URG's scan: steps 44..=725 (what the driver's MD request asks for).
const STEPS: usize = 682;
const STREAM_REQUEST: &[u8] = b"MD0044072501000";

/// A serial link: bytes queued by the fuzzer come out of `read`; what the driver writes is kept.
#[derive(Default)]
struct Link {
    rx: VecDeque<u8>,
    tx: Vec<u8>,
    /// Read errors still to return before the next byte.
    errors: u8,
    /// `tx.len()` when the last request was answered (a request is answered once).
    answered: usize,
}

impl Link {
    /// What the driver wrote since the last answer, if anything; marks it answered.
    fn take_unanswered(&mut self) -> Option<Vec<u8>> {
        if self.tx.len() == self.answered {
            return None;
        }
        self.answered = self.tx.len();
        // The last request is short: its tail is enough (and keeps long inputs fast).
        Some(self.tx[self.tx.len().saturating_sub(256)..].to_vec())
    }
}

impl ErrorType for Link {
    type Error = ErrorKind;
}

impl Read<u8> for Link {
    fn read(&mut self) -> nb::Result<u8, ErrorKind> {
        if self.errors > 0 {
            self.errors -= 1;
            return Err(nb::Error::Other(ErrorKind::Overrun));
        }
        self.rx.pop_front().ok_or(nb::Error::WouldBlock)
    }
}

impl Write<u8> for Link {
    fn write(&mut self, b: u8) -> nb::Result<(), ErrorKind> {
        if self.tx.len() < 1 << 16 {
            self.tx.push(b);
        }
        Ok(())
    }
    fn flush(&mut self) -> nb::Result<(), ErrorKind> {
        Ok(())
    }
}

/// What the next exchange or mailbox transaction returns; a well-behaved youBot when nothing
/// is queued.
enum BaseReply {
    Statuses([[u8; 16]; 4]),
    Error(u8),
}

struct Base {
    exchanges: VecDeque<BaseReply>,
    mailbox: VecDeque<Result<[u8; 8], u8>>,
}

const BIT_VELOCITY: u32 = 1 << 9;
const BIT_INIT: u32 = 1 << 15;

fn link_error(kind: u8) -> LinkError<()> {
    match kind % 4 {
        0 => LinkError::Transport(()),
        1 => LinkError::WorkingCounter {
            expected: 12,
            received: u16::from(kind),
        },
        2 => LinkError::NotOperational,
        _ => LinkError::MailboxTimeout,
    }
}

impl BaseLink for Base {
    type Error = ();

    fn exchange(
        &mut self,
        _: &[[u8; 5]; 4],
        statuses: &mut [[u8; 16]; 4],
    ) -> Result<(), LinkError<()>> {
        match self.exchanges.pop_front() {
            Some(BaseReply::Statuses(s)) => *statuses = s,
            Some(BaseReply::Error(kind)) => return Err(link_error(kind)),
            None => {
                for s in statuses.iter_mut() {
                    *s = [0; 16];
                    s[12..16].copy_from_slice(&(BIT_INIT | BIT_VELOCITY).to_le_bytes());
                }
            }
        }
        Ok(())
    }

    fn mailbox(&mut self, _: Wheel, request: &[u8; 8]) -> Result<[u8; 8], LinkError<()>> {
        match self.mailbox.pop_front() {
            Some(Ok(reply)) => Ok(reply),
            Some(Err(kind)) => Err(link_error(kind)),
            // Firmware version request (TMCL 136): a version the driver accepts.
            None if request[1] == 136 => Ok(*b"1632V200"),
            None => Ok([2, 1, 100, request[1], 0, 0, 0, 0]),
        }
    }
}

/// Reads the fuzz input.
struct Input<'a>(&'a [u8]);

impl Input<'_> {
    fn u8(&mut self) -> Option<u8> {
        let (&b, rest) = self.0.split_first()?;
        self.0 = rest;
        Some(b)
    }
    fn u16(&mut self) -> Option<u16> {
        Some(u16::from_le_bytes([self.u8()?, self.u8()?]))
    }
    fn bytes(&mut self, n: usize) -> &[u8] {
        let (a, b) = self.0.split_at(n.min(self.0.len()));
        self.0 = b;
        a
    }
}

/// The last complete request line the controller wrote to the URG.
fn last_request(tx: &[u8]) -> Option<&[u8]> {
    let body = tx.strip_suffix(b"\n")?;
    let start = body.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    Some(&body[start..])
}

fn push_reply(link: &mut Link, repr: &ReplyRepr) {
    let mut buf = vec![0u8; repr.buffer_len()];
    if let Ok(n) = repr.emit(&mut buf) {
        link.rx.extend(&buf[..n]);
    }
}

/// A URG that answers the controller's last request as a URG-04LX in SCIP 2.0 would.
fn urg_answer(link: &mut Link, status: u8) {
    let Some(tx) = link.take_unanswered() else {
        return;
    };
    let Some(request) = last_request(&tx).map(<[u8]>::to_vec) else {
        return;
    };
    // Mostly "00"; sometimes another status (SCIP 1.1's single character, errors).
    let status = match status % 8 {
        0 => StatusLine::Scip1(b'0'),
        1 => StatusLine::Scip2(Status::from_code([b'0', b'0' + status % 10])),
        2 => StatusLine::Scip2(Status::from_code([b'0', b'E'])),
        _ => StatusLine::Scip2(Status::Ok),
    };
    let params = [
        InfoLine {
            name: b"MODL",
            value: b"URG-04LX(Hokuyo Automatic Co.,Ltd.)",
        },
        InfoLine {
            name: b"DMIN",
            value: b"20",
        },
        InfoLine {
            name: b"DMAX",
            value: b"5600",
        },
        InfoLine {
            name: b"ARES",
            value: b"1024",
        },
        InfoLine {
            name: b"AMIN",
            value: b"44",
        },
        InfoLine {
            name: b"AMAX",
            value: b"725",
        },
        InfoLine {
            name: b"AFRT",
            value: b"384",
        },
        InfoLine {
            name: b"SCAN",
            value: b"600",
        },
    ];
    let version = [
        InfoLine {
            name: b"VEND",
            value: b"Hokuyo Automatic Co.,Ltd.",
        },
        InfoLine {
            name: b"PROD",
            value: b"URG-04LX",
        },
    ];
    let body = match request.as_slice() {
        b"PP" => Body::Info(&params),
        b"VV" => Body::Info(&version),
        _ => Body::Empty,
    };
    push_reply(
        link,
        &ReplyRepr {
            echo: &request,
            status,
            body,
        },
    );
}

/// One MD scan message with ranges from a few fuzz bytes: a base range, a slope per step and a
/// pattern of "no return" steps and spikes.
fn urg_scan(link: &mut Link, input: &mut Input, timestamp: u32) {
    let base = input.u16().unwrap_or(1500) % 6000;
    let slope = i32::from(input.u8().unwrap_or(0) as i8);
    let pattern = input.u8().unwrap_or(0);
    let len = if pattern == 0xFF {
        usize::from(input.u8().unwrap_or(0)) * 4
    } else {
        STEPS
    };
    let values: Vec<u16> = (0..len)
        .map(|i| {
            let i = i as i32;
            if pattern != 0 && (i * 7 + i32::from(pattern)) % 97 == 0 {
                // A range error code (< 20) or the longest value.
                if pattern & 1 == 0 {
                    (i % 20) as u16
                } else {
                    4095
                }
            } else {
                (i32::from(base) + slope * (i - STEPS as i32 / 2) / 8).clamp(0, 4095) as u16
            }
        })
        .collect();
    let status = if pattern & 0x80 != 0 {
        Status::Resumed
    } else {
        Status::ScanData
    };
    push_reply(
        link,
        &ReplyRepr {
            echo: STREAM_REQUEST,
            status: StatusLine::Scip2(status),
            body: Body::Scan {
                timestamp: timestamp & 0x00FF_FFFF,
                encoding: Encoding::Three,
                values: &values,
            },
        },
    );
}

fn push_packet(link: &mut Link, repr: &PacketRepr) {
    let mut buf = [0u8; MAX_PACKET_LEN];
    if let Ok(n) = repr.emit_into(&mut buf) {
        link.rx.extend(&buf[..n]);
    }
}

/// Answers the last request the controller wrote to the GP9: COMMAND_COMPLETE for a write, the
/// registers for a read (home latitude/longitude), COMMAND_FAILED when `fail`.
fn gp9_answer(link: &mut Link, fail: bool, home: (f32, f32)) {
    let Some(tx) = link.take_unanswered() else {
        return;
    };
    let mut framer: Framer = Framer::new();
    let mut last = None;
    framer.push(&tx, |e| {
        if let FramerEvent::Packet(p) = e {
            if let Ok(repr) = p.repr() {
                last = Some(repr);
            }
        }
    });
    let Some(req) = last else { return };
    let answer = if fail {
        PacketRepr::command_failed(req.address)
    } else if req.packet_type.has_data {
        PacketRepr::command_complete(req.address)
    } else {
        let words = [f32_to_word(home.0), f32_to_word(home.1)];
        let n = usize::from(req.packet_type.register_count()).clamp(1, 2);
        match PacketRepr::with_data(req.address, &words[..n]) {
            Some(r) => r,
            None => return,
        }
    };
    push_packet(link, &answer);
}

/// GP9 broadcasts: position (north, east in centimetres, or raw float bits), heading, health.
fn gp9_broadcast(link: &mut Link, input: &mut Input) {
    let what = input.u8().unwrap_or(0);
    if what & 1 != 0 {
        let (n, e) = if what & 0x10 != 0 {
            let n = u32::from(input.u16().unwrap_or(0)) | u32::from(input.u16().unwrap_or(0)) << 16;
            let e = u32::from(input.u16().unwrap_or(0)) | u32::from(input.u16().unwrap_or(0)) << 16;
            (n, e)
        } else {
            let n = f32::from(input.u16().unwrap_or(0) as i16) / 100.0;
            let e = f32::from(input.u16().unwrap_or(0) as i16) / 100.0;
            (f32_to_word(n), f32_to_word(e))
        };
        if let Some(p) = PacketRepr::with_data(Address::PositionN, &[n, e]) {
            push_packet(link, &p);
        }
    }
    if what & 2 != 0 {
        let psi = input.u16().unwrap_or(0) as i16;
        if let Some(p) = PacketRepr::with_data(Address::EulerPsi, &[i16_pair(psi, 0)]) {
            push_packet(link, &p);
        }
    }
    if what & 4 != 0 {
        let health = Health {
            sats_used: 9,
            hdop_x10: 9,
            sats_in_view: 12,
            overflow: what & 0x20 != 0,
            gps_status: if what & 0x40 != 0 {
                GpsStatus::NoLock
            } else {
                GpsStatus::Good
            },
            pressure_failed: false,
            accel_failed: false,
            gyro_failed: false,
            mag_failed: false,
            gps_timeout: what & 0x80 != 0,
        };
        if let Some(p) = PacketRepr::with_data(Address::Health, &[health.to_word()]) {
            push_packet(link, &p);
        }
    }
}

/// The megabyte maps, allocated once per process (reset at the start of every input).
fn with_maps<R>(f: impl FnOnce(&mut Maps) -> R) -> R {
    thread_local! {
        static MAPS: RefCell<Box<Maps>> = RefCell::new(Box::new(Maps {
            grid: OccupancyGrid::new(GridGeometry::default()),
            clearance: ClearanceGrid::new(),
        }));
    }
    MAPS.with(|m| {
        let mut maps = m.borrow_mut();
        maps.reset(GridGeometry::default());
        f(&mut maps)
    })
}

fn run<P: Planner>(maps: &mut Maps, planner: &mut P, goal: Point2, mut input: Input) {
    let config = ControllerConfig::default();
    let scan_timeout = config.scan_timeout;
    let mut controller = Controller::new(config, maps, planner, Goal::Metres(goal));
    let (mut urg, mut gp9) = (Link::default(), Link::default());
    let mut base = Base {
        exchanges: VecDeque::new(),
        mailbox: VecDeque::new(),
    };
    let mut now = Instant::from_micros(0);
    let mut last_processed: Option<Instant> = None;
    let mut sensor_ms: u32 = 0;
    let mut polls = 0u32;
    let mut moving_polls = 0u32;
    while let Some(op) = input.u8() {
        match op % 12 {
            0 => {
                let n = usize::from(input.u8().unwrap_or(0));
                urg.rx.extend(input.bytes(n));
            }
            1 => {
                let n = usize::from(input.u8().unwrap_or(0));
                gp9.rx.extend(input.bytes(n));
            }
            2 => {
                let mut s = [[0u8; 16]; 4];
                for w in &mut s {
                    let b = input.bytes(16);
                    w[..b.len()].copy_from_slice(b);
                }
                base.exchanges.push_back(BaseReply::Statuses(s));
            }
            3 => base
                .exchanges
                .push_back(BaseReply::Error(input.u8().unwrap_or(0))),
            4 => {
                let kind = input.u8().unwrap_or(0);
                if kind & 0x80 != 0 {
                    base.mailbox.push_back(Err(kind));
                } else {
                    let mut r = [0u8; 8];
                    let b = input.bytes(8);
                    r[..b.len()].copy_from_slice(b);
                    base.mailbox.push_back(Ok(r));
                }
            }
            5 => urg_answer(&mut urg, input.u8().unwrap_or(3)),
            6 => {
                sensor_ms = sensor_ms.wrapping_add(u32::from(input.u8().unwrap_or(100)));
                urg_scan(&mut urg, &mut input, sensor_ms);
            }
            7 => {
                let fail = input.u8().unwrap_or(0) == 0xFF;
                let lat = f32::from(input.u8().unwrap_or(0)) - 90.0;
                let lon = f32::from(input.u8().unwrap_or(0)) - 128.0;
                gp9_answer(&mut gp9, fail, (lat, lon));
            }
            8 => gp9_broadcast(&mut gp9, &mut input),
            9 => {
                let e = input.u8().unwrap_or(0);
                if e & 1 == 0 {
                    urg.errors = e >> 1;
                } else {
                    gp9.errors = e >> 1;
                }
            }
            _ => {
                // A time step of 0..=200 ms, then one poll.
                let step_us = u64::from(input.u16().unwrap_or(10_000)) % 200_001;
                now = Instant::from_micros(now.as_micros() + step_us);
                let report = controller.poll(now, &mut urg, &mut gp9, &mut base);
                polls += 1;
                if report.scan_processed {
                    last_processed = Some(now);
                }
                let moving = report.command.vx_m_s != 0.0
                    || report.command.vy_m_s != 0.0
                    || report.command.omega_rad_s != 0.0;
                if moving {
                    let fresh =
                        last_processed.is_some_and(|t| now.saturating_since(t) <= scan_timeout);
                    assert!(
                        fresh,
                        "motion {:?} commanded at {now:?} with the last scan processed at \
                         {last_processed:?} (phase {:?})",
                        report.command, report.phase
                    );
                }
                if moving {
                    moving_polls += 1;
                }
                if polls > 20_000 {
                    break;
                }
            }
        }
    }
    if verbose() {
        eprintln!(
            "polls {polls}, scans {}, moving {moving_polls}, mission {:?}, urg {:?}, gp9 {:?}, \
             base {:?}",
            controller.scans(),
            controller.mission(),
            controller.urg().state(),
            controller.gp9().state(),
            controller.base().state(),
        );
    }
}

/// `ROTA_FUZZ_VERBOSE=1`: one line per input on what it reached (for seeds and reports).
fn verbose() -> bool {
    static V: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *V.get_or_init(|| std::env::var_os("ROTA_FUZZ_VERBOSE").is_some())
}

fuzz_target!(|data: &[u8]| {
    let mut input = Input(data);
    let Some(head) = input.u8() else { return };
    let gx = f32::from(input.u8().unwrap_or(100) as i8) / 10.0;
    let gy = f32::from(input.u8().unwrap_or(0) as i8) / 10.0;
    let goal = Point2::new(gx, gy);
    with_maps(|maps| {
        if head & 1 == 0 {
            let mut planner = Box::new(ClearwayPlanner::new(ClearwayConfig::default()));
            run(maps, &mut *planner, goal, input);
        } else {
            let mut planner = Box::new(ThesisPlanner::new(ThesisConfig::default()));
            run(maps, &mut *planner, goal, input);
        }
    });
});
