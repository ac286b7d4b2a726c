//! Fault injection (`rota-sim run --faults SPEC`): what goes wrong, when, and how often, seeded
//! so a run with faults is as reproducible as one without.
//!
//! A spec is a comma-separated list of `KIND:FROM-TO` or `KIND:FROM-TO=VALUE`, times in simulated
//! seconds. Serial faults act on the bytes a device sends to the firmware; rates are per byte
//! (`flip`, `drop`) or per 10 ms cycle (`garbage`, `dup`):
//!
//! | kind | what happens between FROM and TO | VALUE (default) |
//! |---|---|---|
//! | `urg`, `gp9` | the link is silent (cable pulled); it comes back | — |
//! | `urg-flip`, `gp9-flip` | one random bit flipped in a byte | rate per byte (0.001) |
//! | `urg-drop`, `gp9-drop` | a byte lost | rate per byte (0.001) |
//! | `urg-garbage`, `gp9-garbage` | a burst of 1–64 random bytes inserted | rate per cycle (0.05) |
//! | `urg-dup`, `gp9-dup` | a cycle's bytes sent twice (a duplicated packet or reply) | rate per cycle (0.05) |
//! | `urg-delay`, `gp9-delay` | each cycle's bytes held back 0..VALUE ms (order kept) | ms (30) |
//! | `urg-reset`, `gp9-reset` | the device is off; at TO it is back in its power-on state (the URG in SCIP 1.1, the GP9 at its default rates) | — |
//! | `gpsfix` | the GP9 reports its position VALUE m north and east of home (valid checksums) | metres (required) |
//! | `nofix` | the GP9 has no GPS fix (status 0, no satellites) | — |
//! | `heading-freeze` | the GP9's heading stays at its value at FROM | — |
//! | `ticks` | random encoder ticks in one wheel's status | — |
//! | `overcurrent` | wheel 0 reports over-current (bit 0) | — |
//! | `i2t` | wheel 0 reports I²t exceeded (bit 17) from FROM until the firmware clears it | — |
//! | `latch` | every wheel latches its EtherCAT-timeout flag (bit 16) at FROM | — |
//! | `wheel-silent` | wheel 2 stops answering (a wrong working counter on the bus) | — |
//! | `frames` | process-data frames lost | rate per cycle (0.05) |
//! | `safeop` | a SubDevice out of OP (the bus reports "not operational") | — |

use crate::rng::Rng;

/// One fault, active from `from_s` to `to_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outage {
    /// What goes wrong, and on which link.
    pub link: FaultLink,
    /// Start, simulated seconds.
    pub from_s: f64,
    /// End, simulated seconds.
    pub to_s: f64,
    /// The kind's value (see the module docs): a rate, milliseconds or metres.
    pub value: f64,
}

/// The serial links faults act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Serial {
    /// The URG-04LX.
    Urg,
    /// The GP9.
    Gp9,
}

/// The kinds of fault (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultLink {
    /// The URG's bytes to the firmware are cut.
    Urg,
    /// The GP9's bytes to the firmware are cut.
    Gp9,
    /// Bit flips on a serial link.
    Flip(Serial),
    /// Dropped bytes on a serial link.
    Drop(Serial),
    /// Garbage bursts on a serial link.
    Garbage(Serial),
    /// Duplicated chunks on a serial link.
    Duplicate(Serial),
    /// Delay and jitter on a serial link.
    Delay(Serial),
    /// The device is off, then back in its power-on state.
    Reset(Serial),
    /// The GP9 reports its position as [`Outage::value`] metres north and east of home.
    GpsFix,
    /// The GP9 has no GPS fix.
    NoFix,
    /// The GP9's heading is frozen.
    HeadingFreeze,
    /// Random encoder ticks in a wheel status.
    WheelTicks,
    /// Over-current on wheel 0.
    OverCurrent,
    /// I²t exceeded on wheel 0.
    I2t,
    /// EtherCAT-timeout latch on every wheel.
    TimeoutLatch,
    /// Wheel 2 stops answering.
    WheelSilent,
    /// Lost process-data frames.
    Frames,
    /// A SubDevice out of OP.
    SafeOp,
}

impl FaultLink {
    fn from_name(name: &str) -> Option<(Self, Option<f64>)> {
        let serial = |s: &str| match s {
            "urg" => Some(Serial::Urg),
            "gp9" => Some(Serial::Gp9),
            _ => None,
        };
        Some(match name {
            "urg" => (Self::Urg, None),
            "gp9" => (Self::Gp9, None),
            "gpsfix" => (Self::GpsFix, None),
            "nofix" => (Self::NoFix, None),
            "heading-freeze" => (Self::HeadingFreeze, None),
            "ticks" => (Self::WheelTicks, None),
            "overcurrent" => (Self::OverCurrent, None),
            "i2t" => (Self::I2t, None),
            "latch" => (Self::TimeoutLatch, None),
            "wheel-silent" => (Self::WheelSilent, None),
            "frames" => (Self::Frames, Some(0.05)),
            "safeop" => (Self::SafeOp, None),
            _ => {
                let (link, what) = name.split_once('-')?;
                let s = serial(link)?;
                match what {
                    "flip" => (Self::Flip(s), Some(0.001)),
                    "drop" => (Self::Drop(s), Some(0.001)),
                    "garbage" => (Self::Garbage(s), Some(0.05)),
                    "dup" => (Self::Duplicate(s), Some(0.05)),
                    "delay" => (Self::Delay(s), Some(30.0)),
                    "reset" => (Self::Reset(s), None),
                    _ => return None,
                }
            }
        })
    }

    /// True for the kinds that cut a link's data for their whole window (the firmware must stop
    /// moving once the cut outlasts its tolerance).
    pub fn is_data_loss(self) -> bool {
        matches!(
            self,
            Self::Urg | Self::Gp9 | Self::Reset(_) | Self::NoFix | Self::WheelSilent | Self::SafeOp
        )
    }
}

impl Outage {
    /// Parses `--faults` (module docs).
    pub fn parse_list(s: &str) -> Result<Vec<Outage>, String> {
        s.split(',')
            .filter(|p| !p.trim().is_empty())
            .map(|part| Self::parse(part.trim()))
            .collect()
    }

    fn parse(part: &str) -> Result<Outage, String> {
        let bad = |why: &str| format!("fault `{part}`: {why} (see rota-sim run --help)");
        let (name, span) = part
            .split_once(':')
            .ok_or_else(|| bad("expected KIND:FROM-TO[=VALUE]"))?;
        let (link, default) = FaultLink::from_name(name).ok_or_else(|| bad("unknown kind"))?;
        let (span, value) = match span.split_once('=') {
            Some((span, v)) => {
                let v: f64 = v
                    .trim()
                    .parse()
                    .ok()
                    .filter(|v: &f64| v.is_finite())
                    .ok_or_else(|| bad("VALUE is not a number"))?;
                if default.is_none() && link != FaultLink::GpsFix {
                    return Err(bad("this kind takes no VALUE"));
                }
                (span, v)
            }
            None if link == FaultLink::GpsFix => return Err(bad("gpsfix needs =METRES")),
            None => (span, default.unwrap_or(0.0)),
        };
        let rate = matches!(
            link,
            FaultLink::Flip(_)
                | FaultLink::Drop(_)
                | FaultLink::Garbage(_)
                | FaultLink::Duplicate(_)
                | FaultLink::Frames
        );
        if rate && !(0.0..=1.0).contains(&value) {
            return Err(bad("a rate is from 0 to 1"));
        }
        if matches!(link, FaultLink::Delay(_)) && !(0.0..=10_000.0).contains(&value) {
            return Err(bad("a delay is from 0 to 10000 ms"));
        }
        let (a, b) = span
            .split_once('-')
            .ok_or_else(|| bad("expected FROM-TO"))?;
        let from_s: f64 = a.trim().parse().map_err(|_| bad("FROM is not a number"))?;
        let to_s: f64 = b.trim().parse().map_err(|_| bad("TO is not a number"))?;
        if !(from_s.is_finite() && to_s.is_finite() && 0.0 <= from_s && from_s < to_s) {
            return Err(bad("need 0 <= FROM < TO"));
        }
        Ok(Outage {
            link,
            from_s,
            to_s,
            value,
        })
    }

    /// Whether this fault is `link` and active at `now_us`.
    pub fn active(&self, link: FaultLink, now_us: u64) -> bool {
        let t = now_us as f64 * 1e-6;
        self.link == link && t >= self.from_s && t < self.to_s
    }
}

/// What the simulation does on a cycle because of the fault list: the serial mangling with its
/// queues and random numbers, and the edges of the base faults.
pub struct Injector {
    faults: Vec<Outage>,
    rng: Rng,
    /// Held-back chunks per serial link: (release time µs, bytes).
    delayed: [Vec<(u64, Vec<u8>)>; 2],
    /// Faults injected so far: bytes flipped or dropped, bursts, duplicates, windows begun.
    pub injected: u64,
    /// Device resets done.
    pub resets: u64,
    last_us: Option<u64>,
}

/// A base fault starting or ending on this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Edge {
    /// The fault's window began.
    Begin(FaultLink),
    /// It ended.
    End(FaultLink),
}

impl Injector {
    /// An injector for `faults`, seeded.
    pub fn new(faults: &[Outage], seed: u64) -> Self {
        Self {
            faults: faults.to_vec(),
            rng: Rng::new(seed ^ 0x6661_756c_7473),
            delayed: [Vec::new(), Vec::new()],
            injected: 0,
            resets: 0,
            last_us: None,
        }
    }

    /// Whether any fault of kind `link` is active.
    pub fn active(&self, link: FaultLink, now_us: u64) -> bool {
        self.faults.iter().any(|f| f.active(link, now_us))
    }

    /// The value of the active fault of kind `link`, if one is active.
    pub fn value(&self, link: FaultLink, now_us: u64) -> Option<f64> {
        self.faults
            .iter()
            .find(|f| f.active(link, now_us))
            .map(|f| f.value)
    }

    /// The windows that began or ended since the previous call (call once per cycle).
    pub fn edges(&mut self, now_us: u64) -> Vec<Edge> {
        let t = now_us as f64 * 1e-6;
        let prev = self.last_us.map(|u| u as f64 * 1e-6);
        self.last_us = Some(now_us);
        let mut out = Vec::new();
        for f in &self.faults {
            let crossed = |edge: f64| t >= edge && prev.is_none_or(|p| p < edge);
            if crossed(f.from_s) {
                out.push(Edge::Begin(f.link));
            }
            if crossed(f.to_s) {
                out.push(Edge::End(f.link));
            }
        }
        self.injected += out.iter().filter(|e| matches!(e, Edge::Begin(_))).count() as u64;
        self.resets += out
            .iter()
            .filter(|e| matches!(e, Edge::End(FaultLink::Reset(_))))
            .count() as u64;
        out
    }

    /// Applies the serial faults of `link` to this cycle's device → firmware `bytes` (in place:
    /// on return `bytes` is what reaches the firmware now).
    pub fn serial(&mut self, link: Serial, now_us: u64, bytes: &mut Vec<u8>) {
        let cut = match link {
            Serial::Urg => self.active(FaultLink::Urg, now_us),
            Serial::Gp9 => self.active(FaultLink::Gp9, now_us),
        } || self.active(FaultLink::Reset(link), now_us);
        if cut {
            bytes.clear();
        }
        if let Some(p) = self.value(FaultLink::Flip(link), now_us) {
            for b in bytes.iter_mut() {
                if self.rng.uniform() < p {
                    *b ^= 1 << (self.rng.next_u64() % 8);
                    self.injected += 1;
                }
            }
        }
        if let Some(p) = self.value(FaultLink::Drop(link), now_us) {
            let before = bytes.len();
            let rng = &mut self.rng;
            bytes.retain(|_| rng.uniform() >= p);
            self.injected += (before - bytes.len()) as u64;
        }
        if let Some(p) = self.value(FaultLink::Garbage(link), now_us) {
            if self.rng.uniform() < p {
                let n = 1 + (self.rng.next_u64() % 64) as usize;
                let at = if bytes.is_empty() {
                    0
                } else {
                    (self.rng.next_u64() % (bytes.len() as u64 + 1)) as usize
                };
                let burst: Vec<u8> = (0..n).map(|_| self.rng.next_u64() as u8).collect();
                bytes.splice(at..at, burst);
                self.injected += 1;
            }
        }
        if let Some(p) = self.value(FaultLink::Duplicate(link), now_us) {
            if !bytes.is_empty() && self.rng.uniform() < p {
                let copy = bytes.clone();
                bytes.extend_from_slice(&copy);
                self.injected += 1;
            }
        }
        let q = match link {
            Serial::Urg => 0,
            Serial::Gp9 => 1,
        };
        if let Some(max_ms) = self.value(FaultLink::Delay(link), now_us) {
            if !bytes.is_empty() {
                let hold_us = (self.rng.uniform() * max_ms * 1000.0) as u64;
                // Order kept: never released before what was held back earlier.
                let release = self.delayed[q]
                    .last()
                    .map_or(0, |(t, _)| *t)
                    .max(now_us + hold_us);
                self.delayed[q].push((release, std::mem::take(bytes)));
                self.injected += 1;
            }
        }
        // Release what is due (and everything once the delay fault is over).
        let delaying = self.active(FaultLink::Delay(link), now_us);
        let due = self.delayed[q]
            .iter()
            .take_while(|(t, _)| *t <= now_us || !delaying)
            .count();
        if due > 0 {
            let mut out: Vec<u8> = Vec::new();
            for (_, chunk) in self.delayed[q].drain(..due) {
                out.extend_from_slice(&chunk);
            }
            out.extend_from_slice(bytes);
            *bytes = out;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_parses_and_bad_specs_are_refused() {
        let all = "urg:1-2,gp9:1-2,urg-flip:1-2=0.01,gp9-drop:1-2,urg-garbage:1-2,gp9-dup:1-2,\
                   urg-delay:1-2=50,gp9-reset:1-2,gpsfix:1-2=1e4,nofix:1-2,heading-freeze:1-2,\
                   ticks:1-2,overcurrent:1-2,i2t:1-2,latch:1-2,wheel-silent:1-2,frames:1-2=0.1,\
                   safeop:1-2";
        let f = Outage::parse_list(all).unwrap();
        assert_eq!(f.len(), 18);
        assert_eq!(f[2].link, FaultLink::Flip(Serial::Urg));
        assert_eq!(f[2].value, 0.01);
        assert_eq!(f[3].value, 0.001, "default rate");
        for bad in [
            "urg:6-4",
            "lidar:1-2",
            "urg:1",
            "gp9:a-b",
            "urg:-1-2",
            "urg-flip:1-2=2",
            "gpsfix:1-2",
            "nofix:1-2=3",
            "urg-delay:1-2=1e9",
            "urg-bend:1-2",
        ] {
            assert!(Outage::parse_list(bad).is_err(), "{bad}");
        }
    }

    fn mangle(spec: &str, seed: u64, cycles: u64) -> (Vec<u8>, Vec<u8>, u64) {
        let mut inj = Injector::new(&Outage::parse_list(spec).unwrap(), seed);
        let (mut sent, mut got) = (Vec::new(), Vec::new());
        for c in 0..cycles {
            let mut chunk: Vec<u8> = (0..40).map(|i| (c * 40 + i) as u8).collect();
            sent.extend_from_slice(&chunk);
            inj.serial(Serial::Urg, c * 10_000, &mut chunk);
            got.extend_from_slice(&chunk);
        }
        (sent, got, inj.injected)
    }

    #[test]
    fn serial_faults_do_what_they_say_and_are_seeded() {
        let (sent, got, n) = mangle("urg-flip:0-10=0.01", 1, 100);
        assert_eq!(sent.len(), got.len());
        let differing = sent.iter().zip(&got).filter(|(a, b)| a != b).count() as u64;
        assert_eq!(differing, n);
        assert!((10..80).contains(&n), "{n} flips in 4000 bytes at 1 %");
        assert_eq!(
            mangle("urg-flip:0-10=0.01", 1, 100).1,
            got,
            "same seed, same bytes"
        );
        assert_ne!(mangle("urg-flip:0-10=0.01", 2, 100).1, got);

        let (sent, got, n) = mangle("urg-drop:0-10=0.01", 1, 100);
        assert_eq!(sent.len() - got.len(), n as usize);

        let (sent, got, _) = mangle("urg-delay:0-0.5=30", 1, 100);
        assert_eq!(sent, got, "a delay reorders nothing and loses nothing");

        let (_, got, _) = mangle("urg:0.2-0.4", 1, 100);
        assert_eq!(got.len(), 4000 - 20 * 40, "20 cycles cut");

        let (sent, got, n) = mangle("urg-dup:0-10=1", 1, 10);
        assert_eq!((got.len(), n), (2 * sent.len(), 10));
    }

    #[test]
    fn edges_fire_once_per_window_boundary() {
        let mut inj = Injector::new(&Outage::parse_list("i2t:0.05-0.1").unwrap(), 0);
        let mut edges = Vec::new();
        for c in 0..20 {
            edges.extend(inj.edges(c * 10_000));
        }
        assert_eq!(
            edges,
            [Edge::Begin(FaultLink::I2t), Edge::End(FaultLink::I2t)]
        );
    }
}
