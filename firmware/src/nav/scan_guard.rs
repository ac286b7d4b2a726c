//! The newest laser scan as a safety input that depends on neither the map nor the pose estimate
//! (the model is nav2's collision monitor).
//!
//! The map-based check in [`super::safety`] is only as right as the pose the map was built from:
//! under drift every obstacle moves in the map, and a check against the map then lets the robot
//! drive into the real thing. The scan's returns, in the robot frame, are where the obstacles are
//! *now*, whatever the estimate believes. They are kept from one scan to the next and moved by the
//! wheel odometry since the scan (short-term odometry is good to millimetres), so every control
//! cycle checks the commanded stopping sweep against them.
//!
//! Each return carries the clearance it needs: the URG-04LX's range error bound (±30 mm below 1 m,
//! ±3 % of the range beyond: `docs/devices.md`) plus [`EXTRA_MARGIN_M`], so a return measured
//! farther than it is cannot let the body reach the obstacle.
//!
//! Where a return and its [`SURFACE_BEAMS`] neighbours either side lie on one smooth surface
//! (consecutive beams, each within [`SURFACE_TOLERANCE`] bounds of the least-squares line through
//! their ranges, not grazed), the surface is held instead, at that line's range on the return's
//! beam, wanting that estimate's bound: a seventh of the variance of one return, so 1.1 cm where
//! a lone return wants 3 cm. Seen by a hundred beams, a surface always has some measured 2.5σ
//! short, and held one by one those stopped a 0.38 m body in a 0.5 m doorway (6 cm either side)
//! and kept it 4 cm off any wall. The raw return is kept as well: the body may never enter it
//! ([`RAW_MARGIN_M`]). A post or wall end seen by fewer beams than the window, or standing out of
//! the surface behind it, is a return on its own, with its own bound.
//!
//! The URG sees 240°: the sector behind the robot is blind, and a door post the robot drives past
//! leaves the field of view while the rear half of the body is still beside it. So returns within
//! [`MEMORY_RANGE_M`] of the robot that leave the field of view are remembered in the odometry
//! frame (not the map's: they stay right when the pose estimate is wrong) until they come back
//! into view or fall out of range. Odometry drifts with slip, so a remembered return wants
//! [`DRIFT_PER_M`] more clearance per metre driven since it was seen.
//!
//! A lone return that neither a neighbouring beam of the same scan nor any return of the previous
//! scan confirms (within [`CONFIRM_RADIUS_M`]) is a spurious short return (dust, a mixed pixel)
//! and is not held against the robot. A real obstacle is confirmed at once by its neighbouring
//! beams, or one scan (100 ms) later when it is so thin that one beam alone sees it.

use crate::drivers::urg::{range_error_bound_m, STEP_RAD};
use crate::geometry::ScanRay;
use crate::geometry::{Point2, Pose2};

/// Most returns kept: one per measured URG-04LX step.
pub const MAX_RETURNS: usize = crate::drivers::urg::STEPS;
/// Most points kept from one scan: a surface point and its raw return per step.
const MAX_POINTS: usize = 2 * MAX_RETURNS;
/// Beams either side of a return whose ranges, where they lie on one smooth surface with it,
/// locate that surface together.
pub const SURFACE_BEAMS: usize = 3;
/// Steepest change of range along the beams, relative to the range, at which they still do:
/// tan 70°, the incidence beyond which a surface is grazed (per radian of bearing), plus what the
/// noise adds to the measured slope.
const SURFACE_MAX_SLOPE: f32 = 2.75;
/// How far, in its own error bounds, a return may lie off the line through its neighbours and
/// still be the same surface: a return 2.5σ short of a line its neighbours put 1σ long is noise,
/// and such returns are the very ones a body beside the surface must not be held off by.
const SURFACE_TOLERANCE: f32 = 1.5;
/// Allowance for the bend of the range along a flat surface (the mean of the ranges across
/// the beams overstates the range at the middle one by the curvature; 1.5 mm at 70° incidence
/// 0.25 m away, the closest such a surface comes beside the body), metres.
const SURFACE_BEND_M: f32 = 0.003;
/// Clearance a raw return behind a surface point needs, metres: it may not lie inside the body.
pub const RAW_MARGIN_M: f32 = EXTRA_MARGIN_M;
/// Clearance kept from a return beyond its range error bound, metres.
pub const EXTRA_MARGIN_M: f32 = 0.005;
/// Distance within which another return confirms one, metres.
pub const CONFIRM_RADIUS_M: f32 = 0.05;
/// Beams either side whose returns may confirm one.
const CONFIRM_BEAMS: usize = 2;
/// Returns farther than this from the sensor are not kept (no stopping sweep reaches them),
/// metres.
const KEEP_RANGE_M: f32 = 2.5;
/// Returns within this distance of the robot centre are remembered once out of view, metres
/// (farther than any stopping sweep at full speed reaches).
pub const MEMORY_RANGE_M: f32 = 1.1;
/// Most returns remembered out of view; when full, the farthest give way to nearer ones.
pub const MAX_MEMORY: usize = 1024;
/// Capacity of the output of [`ScanGuard::current_into`].
pub const MAX_GUARD_POINTS: usize = MAX_POINTS + MAX_MEMORY;
/// Extra clearance a remembered return wants per metre driven since it was seen, metres per
/// metre (odometry error from wheel slip).
pub const DRIFT_PER_M: f32 = 0.03;
/// The URG's half field of view less a little, radians (±120°: URG-04LX steps 44..=725).
const FOV_HALF_RAD: f32 = 2.04;
/// Nearest and farthest a return inside the field of view is surely measured, metres.
const FOV_RANGE_M: (f32, f32) = (0.03, 4.0);
/// Lever turning odometry rotation into travel for the drift allowance, metres (the body's
/// circumradius).
const TURN_LEVER_M: f32 = 0.35;

/// A remembered return, in the odometry frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct MemoryPoint {
    /// Position in the odometry frame, metres.
    odometry: Point2,
    /// Clearance it wanted when seen, metres.
    want_m: f32,
    /// Odometry travel when it was seen, metres.
    travel_m: f32,
}

/// One kept return: robot-frame position at the time of its scan, and the clearance it wants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardPoint {
    /// Robot-frame position when the scan was taken, metres.
    pub position: Point2,
    /// Clearance the body must keep from it, metres.
    pub want_m: f32,
    /// True for the raw return behind a surface point (see the module docs): the body only has
    /// to stay out of it by `want_m`, and the navigator's own margin does not apply (the surface
    /// point carries it).
    pub raw: bool,
}

/// The confirmed returns of the newest scan (see the module docs).
#[derive(Debug, Clone)]
pub struct ScanGuard {
    points: heapless::Vec<GuardPoint, MAX_POINTS>,
    /// All returns of the newest scan, confirmed or not, robot frame at that scan (to confirm the
    /// next scan's).
    previous: heapless::Vec<Point2, MAX_RETURNS>,
    /// Odometry pose when the newest scan was taken.
    odometry_at_scan: Option<Pose2>,
    /// Returns out of view, remembered (see the module docs).
    memory: heapless::Vec<MemoryPoint, MAX_MEMORY>,
    /// Odometry travel up to the newest scan, metres.
    travel_m: f32,
    /// How far each beam of the newest scan (by beam index) is known free, metres: its measured
    /// range, or 0 for no return or an error code (nothing is known free along it).
    through: heapless::Vec<f32, MAX_RETURNS>,
    /// Bearing of beam 0 of the newest scan, scanner frame, radians.
    bearing0_rad: f32,
    /// Beams of the newest scan (by beam index) whose return was near enough to be checked and
    /// was not confirmed: a bit per beam.
    lone: [u32; LONE_WORDS],
}

/// Words of the lone-return bit set.
const LONE_WORDS: usize = MAX_RETURNS.div_ceil(32);

/// Allowance beyond a point for the beams' and the point's own extent, metres: a map cell's
/// half-diagonal at the coarsest grid (2.3 cm cells) plus the pose allowance.
const THROUGH_ALLOWANCE_M: f32 = 0.02;
/// Beams either side of a point's bearing that must all see past it.
const THROUGH_BEAMS: usize = 1;

/// The newest scan (and the returns remembered out of view) as evidence about the map, for the
/// map-based part of the safety check: inside the field of view, a map cell the scan's beams pass
/// beyond is not there now (a phantom from a spurious return, or a cell the pose error has
/// shifted off its obstacle, which the scan's own returns then hold against the robot instead),
/// and one they end on is held by those returns; behind, a remembered return holds the cell it
/// stands beside. Built by [`ScanGuard::seen_through`].
#[derive(Debug, Clone, Copy)]
pub struct SeenThrough<'a> {
    through: &'a [f32],
    /// The newest scan's unconfirmed returns, a bit per beam.
    lone: &'a [u32; LONE_WORDS],
    /// Returns remembered out of view, odometry frame.
    memory: &'a [MemoryPoint],
    /// Odometry pose now.
    odometry_now: Pose2,
    bearing0_rad: f32,
    /// The scanner's pose in the robot frame now (moved by the odometry since the scan).
    sensor: Pose2,
}

impl SeenThrough<'_> {
    /// True if the newest scan saw past robot-frame point `p` (metres): `p` lies in the field of
    /// view, and the beam at its bearing and [`THROUGH_BEAMS`] either side all measured a return
    /// farther than `p` by more than their range error bound plus [`THROUGH_ALLOWANCE_M`]. A
    /// missing return (no echo, an error code, a dropped step) never counts as seeing past.
    pub fn sees_past(&self, p: Point2) -> bool {
        self.beams_around(p)
            .is_some_and(|(r, beams)| beams.into_iter().all(|(m, _)| past(m, r)))
    }

    /// True if the newest scan accounts for robot-frame point `p` (metres) by itself: each beam
    /// [`Self::sees_past`] looks at either saw past `p`, or ended on it (a confirmed return within
    /// [`KEEP_RANGE_M`] whose range lies within its error bound plus [`THROUGH_ALLOWANCE_M`] of
    /// `p`'s). Such a return is itself held against the robot, at where the obstacle is now, with
    /// the clearance its own error needs; a map cell there says nothing more, and a map cell's
    /// smear (range noise, pose error) must not close a gap the scan shows open (a 0.5 m
    /// doorway's jambs, mapped 2–3 cm into it, kept the 0.38 m body out).
    ///
    /// Out of view, a remembered return within [`CONFIRM_RADIUS_M`] of `p` accounts for it the
    /// same way: the obstacle the map cell stands for was seen there, and is held where the scan
    /// saw it, with the clearance its error and the odometry's drift since need.
    pub fn accounts_for(&self, p: Point2) -> bool {
        match self.beams_around(p) {
            Some((r, beams)) => beams.into_iter().all(|(m, confirmed)| {
                past(m, r)
                    || (confirmed
                        && m <= KEEP_RANGE_M
                        && (m - r).abs() <= range_error_bound_m(m) + THROUGH_ALLOWANCE_M)
            }),
            None => {
                // Distances are the same in either frame: move `p` once, not every memory.
                let q = self.odometry_now.transform(p);
                let r2 = CONFIRM_RADIUS_M * CONFIRM_RADIUS_M;
                // The memory is sorted by x: only the slice within the radius east and west.
                let first = self
                    .memory
                    .partition_point(|m| m.odometry.x < q.x - CONFIRM_RADIUS_M);
                self.memory[first..]
                    .iter()
                    .take_while(|m| m.odometry.x <= q.x + CONFIRM_RADIUS_M)
                    .any(|m| {
                        let d = m.odometry - q;
                        d.dot(d) <= r2
                    })
            }
        }
    }

    /// `p`'s range from the scanner and, for the beam at its bearing and [`THROUGH_BEAMS`] either
    /// side, the measured range (0: no return) and whether that return was confirmed; `None` out
    /// of the field of view or past the scan's beams.
    fn beams_around(&self, p: Point2) -> Option<(f32, [(f32, bool); 2 * THROUGH_BEAMS + 1])> {
        let q = self.sensor.inverse_transform(p);
        if !in_view(q) {
            return None;
        }
        let r = q.norm();
        let k = libm::roundf((q.angle() - self.bearing0_rad) / STEP_RAD);
        if !k.is_finite() || k < THROUGH_BEAMS as f32 {
            return None;
        }
        let first = k as usize - THROUGH_BEAMS;
        let mut beams = [(0.0, false); 2 * THROUGH_BEAMS + 1];
        for (i, b) in beams.iter_mut().enumerate() {
            let j = first + i;
            *b = (*self.through.get(j)?, !is_lone(self.lone, j));
        }
        Some((r, beams))
    }
}

/// Where the returns `now[i - K..=i + K]` (`K` = [`SURFACE_BEAMS`]; beam order, robot frame, with
/// their ranges and beam indices; the window shifted inwards at the scan's ends) all lie on one
/// smooth surface, that surface's range at beam `i` and the bound of its error, metres: the
/// least-squares line through their ranges read at beam `i`, good to `1/√(2K+1)` of one return's
/// error bound at the window's middle (more towards its ends) plus [`SURFACE_BEND_M`]. `None` where
/// a beam is missing, a range lies farther from that line than [`SURFACE_TOLERANCE`] of its error
/// bound (an edge, a thin post in front of a wall: each return then
/// stands for itself), or the surface is grazed ([`SURFACE_MAX_SLOPE`]).
///
/// One return's error bound is its 3σ, and a surface seen by a hundred beams always has some
/// of them measured 2.5σ short: held one by one, a jamb 6 cm beside the body looks 3.5 cm away
/// at every other scan, and a 0.38 m body could never enter a 0.5 m doorway. Together they are
/// good to 1.1 cm.
fn surface_range(now: &[Option<(Point2, f32, u16)>], i: usize) -> Option<(f32, f32)> {
    let n = 2 * SURFACE_BEAMS + 1;
    if now.len() < n || i >= now.len() {
        return None;
    }
    // The window centred on `i`, shifted inwards at the ends of the scan (the last beams either
    // side, beside the body's front half, are the ones a doorway's jambs are seen by).
    let first = i.saturating_sub(SURFACE_BEAMS).min(now.len() - n);
    let window = &now[first..first + n];
    let (_, _, beam) = now[i]?;
    let mid = SURFACE_BEAMS as f32;
    let (mut sum, mut moment, mut square) = (0.0f32, 0.0f32, 0.0f32);
    for (k, entry) in window.iter().enumerate() {
        let (_, r, b) = (*entry)?;
        if i32::from(b) - i32::from(beam) != (first + k) as i32 - i as i32 {
            return None;
        }
        let d = k as f32 - mid;
        sum += r;
        moment += d * r;
        square += d * d;
    }
    let mean = sum / n as f32;
    let slope = moment / square;
    // The slope is itself measured through the noise (its 3σ is one bound over √Σd²): a surface
    // beside the scanner, at 0.25 m, changes range by only 5 mm a beam even at 70°.
    if slope.abs()
        > SURFACE_MAX_SLOPE * mean * STEP_RAD + range_error_bound_m(mean) / libm::sqrtf(square)
    {
        return None;
    }
    let line = |k: usize| mean + slope * (k as f32 - mid);
    let on_line = window.iter().enumerate().all(|(k, entry)| {
        entry.is_some_and(|(_, r, _)| {
            (r - line(k)).abs() <= SURFACE_TOLERANCE * range_error_bound_m(r)
        })
    });
    // The least-squares line read at beam `i`: its variance grows away from the window's middle.
    let at = (i - first) as f32 - mid;
    let spread = libm::sqrtf(1.0 / n as f32 + at * at / square);
    let range = line(i - first);
    on_line.then(|| (range, range_error_bound_m(range) * spread + SURFACE_BEND_M))
}

/// True if scanner-frame point `q` (metres) lies where the URG surely measures: inside its field of
/// view and its range.
fn in_view(q: Point2) -> bool {
    let r = q.norm();
    q.angle().abs() <= FOV_HALF_RAD && r >= FOV_RANGE_M.0 && r <= FOV_RANGE_M.1
}

/// True if beam `beam`'s return is marked in the lone-return bit set `lone` (unconfirmed).
fn is_lone(lone: &[u32; LONE_WORDS], beam: usize) -> bool {
    lone.get(beam / 32)
        .is_some_and(|w| w & (1 << (beam % 32)) != 0)
}

/// True if a beam that measured `m` metres (0: no return) saw past a point `r` metres out.
fn past(m: f32, r: f32) -> bool {
    m > r + range_error_bound_m(m) + THROUGH_ALLOWANCE_M
}

impl Default for ScanGuard {
    fn default() -> Self {
        Self::new()
    }
}

impl ScanGuard {
    /// A guard with no scan yet (it then holds nothing against the robot: the controller does not
    /// move without a fresh scan).
    pub const fn new() -> Self {
        Self {
            points: heapless::Vec::new(),
            previous: heapless::Vec::new(),
            odometry_at_scan: None,
            memory: heapless::Vec::new(),
            travel_m: 0.0,
            through: heapless::Vec::new(),
            bearing0_rad: 0.0,
            lone: [0; LONE_WORDS],
        }
    }

    /// Forgets the scans (after a fault: stale returns may not be trusted or held).
    pub fn clear(&mut self) {
        self.points.clear();
        self.previous.clear();
        self.odometry_at_scan = None;
        self.memory.clear();
        self.through.clear();
        self.lone = [0; LONE_WORDS];
    }

    /// Takes a new scan: `rays` in the scanner frame (the scanner sits at `mount` in the robot
    /// frame), taken at odometry pose `odometry`.
    pub fn update(&mut self, rays: impl Iterator<Item = ScanRay>, mount: &Pose2, odometry: Pose2) {
        // Returns of this scan in beam order, robot frame, with their range and beam index (None:
        // no return).
        let mut now: heapless::Vec<Option<(Point2, f32, u16)>, MAX_RETURNS> = heapless::Vec::new();
        self.through.clear();
        self.lone = [0; LONE_WORDS];
        let mut first = true;
        for ray in rays {
            if first {
                first = false;
                self.bearing0_rad = ray.bearing_rad - f32::from(ray.beam) * STEP_RAD;
            }
            let beam = usize::from(ray.beam);
            while self.through.len() <= beam && self.through.push(0.0).is_ok() {}
            if let (Some(slot), Some(r)) = (self.through.get_mut(beam), ray.range_m) {
                if r.is_finite() && r > 0.0 {
                    *slot = r;
                }
            }
            let entry = ray
                .range_m
                .filter(|r| r.is_finite() && *r > 0.0 && *r <= KEEP_RANGE_M)
                .map(|r| {
                    let local = Point2::new(
                        r * libm::cosf(ray.bearing_rad),
                        r * libm::sinf(ray.bearing_rad),
                    );
                    (mount.transform(local), r, ray.beam)
                });
            if now.push(entry).is_err() {
                break;
            }
        }
        // The previous scan's returns, moved into this scan's robot frame.
        let shift = match self.odometry_at_scan {
            Some(prev) => relative(&odometry, &prev),
            None => None,
        };
        if let (Some(prev), Some(s)) = (self.odometry_at_scan, shift) {
            self.travel_m += s.position.norm() + TURN_LEVER_M * s.theta.abs();
            self.remember(&odometry, &prev, &s, mount);
        } else {
            self.memory.clear();
        }
        self.points.clear();
        let r2 = CONFIRM_RADIUS_M * CONFIRM_RADIUS_M;
        let from_previous = shift.map(|s| s.transformer());
        for (i, entry) in now.iter().enumerate() {
            let Some((p, range, beam)) = *entry else {
                continue;
            };
            let lo = i.saturating_sub(CONFIRM_BEAMS);
            let hi = (i + CONFIRM_BEAMS).min(now.len().saturating_sub(1));
            let by_neighbour = (lo..=hi).any(|j| {
                j != i
                    && now[j].is_some_and(|(q, _, _)| {
                        let d = q - p;
                        d.dot(d) <= r2
                    })
            });
            let by_previous = !by_neighbour
                && from_previous.is_some_and(|moved| {
                    self.previous.iter().any(|&q| {
                        let d = moved(q) - p;
                        d.dot(d) <= r2
                    })
                });
            if let Some((mean, bound)) = surface_range(&now, i) {
                // The surface the neighbouring beams see with this one, at this bearing.
                let sensor = mount.position;
                let _ = self.points.push(GuardPoint {
                    position: sensor + (p - sensor) * (mean / range),
                    want_m: bound + EXTRA_MARGIN_M,
                    raw: false,
                });
                let _ = self.points.push(GuardPoint {
                    position: p,
                    want_m: RAW_MARGIN_M,
                    raw: true,
                });
            } else if by_neighbour || by_previous {
                let _ = self.points.push(GuardPoint {
                    position: p,
                    want_m: range_error_bound_m(range) + EXTRA_MARGIN_M,
                    raw: false,
                });
            } else if let Some(w) = self.lone.get_mut(usize::from(beam) / 32) {
                *w |= 1 << (beam % 32);
            }
        }
        self.previous.clear();
        for (p, _, _) in now.iter().flatten() {
            let _ = self.previous.push(*p);
        }
        self.odometry_at_scan = Some(odometry);
    }

    /// Keeps the remembered returns still out of view and near, and adds those of the previous
    /// scan (taken at odometry pose `prev`; `shift` takes its robot frame into the new one at
    /// `odometry`) that have left the view.
    fn remember(&mut self, odometry: &Pose2, prev: &Pose2, shift: &Pose2, mount: &Pose2) {
        let (to_robot, to_sensor) = (odometry.inverse_transformer(), mount.inverse_transformer());
        let (moved, seen_from) = (shift.transformer(), prev.transformer());
        let out_of_view = |p: Point2| {
            if p.norm() > MEMORY_RANGE_M {
                return false;
            }
            !in_view(to_sensor(p))
        };
        self.memory.retain(|m| out_of_view(to_robot(m.odometry)));
        let travel = self.travel_m;
        let here = |x: &MemoryPoint| to_robot(x.odometry).norm();
        // The farthest remembered return, found again only when it gives way.
        let farthest = |memory: &[MemoryPoint]| {
            memory
                .iter()
                .enumerate()
                .map(|(i, x)| (i, here(x)))
                .max_by(|a, b| a.1.total_cmp(&b.1))
        };
        let mut far = None;
        // The raw returns behind surface points are not remembered: out of view, the surface
        // points (with the odometry's drift on top) hold the obstacle.
        for g in self.points.iter().filter(|g| !g.raw) {
            let p = moved(g.position);
            if !out_of_view(p) {
                continue;
            }
            let m = MemoryPoint {
                odometry: seen_from(g.position),
                want_m: g.want_m,
                travel_m: travel,
            };
            if let Err(m) = self.memory.push(m) {
                // Full: the farthest remembered return gives way, if it is farther than this one
                // (the nearest are the ones a sweep can reach).
                if far.is_none() {
                    far = farthest(&self.memory);
                }
                if let Some((i, d)) = far {
                    if d > p.norm() {
                        self.memory[i] = m;
                        far = farthest(&self.memory);
                    }
                }
            }
        }
        // Sorted east to west in the odometry frame, so [`SeenThrough::accounts_for`] looks only
        // at the slice near a map cell.
        self.memory
            .sort_unstable_by(|a, b| a.odometry.x.total_cmp(&b.odometry.x));
    }

    /// The kept returns in the robot frame at odometry pose `odometry_now`, written to `out`: the
    /// newest scan's (moved by the motion since the scan) and the remembered ones out of view
    /// (with their drift allowance); none if there is no scan.
    pub fn current_into(
        &self,
        odometry_now: &Pose2,
        out: &mut heapless::Vec<GuardPoint, MAX_GUARD_POINTS>,
    ) {
        out.clear();
        let Some(at) = self.odometry_at_scan else {
            return;
        };
        let Some(shift) = relative(odometry_now, &at) else {
            return;
        };
        let moved = shift.transformer();
        for g in &self.points {
            let _ = out.push(GuardPoint {
                position: moved(g.position),
                ..*g
            });
        }
        let travel_now = self.travel_m + shift.position.norm() + TURN_LEVER_M * shift.theta.abs();
        let to_robot = odometry_now.inverse_transformer();
        for m in &self.memory {
            let _ = out.push(GuardPoint {
                position: to_robot(m.odometry),
                want_m: m.want_m + DRIFT_PER_M * (travel_now - m.travel_m).max(0.0),
                raw: false,
            });
        }
    }

    /// The newest scan as evidence of free space, seen from the robot at odometry pose
    /// `odometry_now`, the scanner mounted at `mount`; `None` before a scan.
    pub fn seen_through(&self, odometry_now: &Pose2, mount: &Pose2) -> Option<SeenThrough<'_>> {
        let shift = relative(odometry_now, &self.odometry_at_scan?)?;
        Some(SeenThrough {
            through: &self.through,
            lone: &self.lone,
            memory: &self.memory,
            odometry_now: *odometry_now,
            bearing0_rad: self.bearing0_rad,
            sensor: shift.compose(mount),
        })
    }

    /// False if beam `beam` of the newest scan returned within reach of the confirmation check
    /// and nothing confirmed it: a spurious short return, which the map should not take either
    /// (it would leave a phantom cell that only a later beam crossing that very cell removes).
    pub fn is_confirmed(&self, beam: u16) -> bool {
        !is_lone(&self.lone, usize::from(beam))
    }

    /// Returns remembered out of view.
    pub fn remembered(&self) -> usize {
        self.memory.len()
    }

    /// Returns kept from the newest scan.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True if no return is kept.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// The transform taking robot-frame points at odometry pose `then` into the robot frame at
/// odometry pose `now`, or `None` if either is not finite.
fn relative(now: &Pose2, then: &Pose2) -> Option<Pose2> {
    let ok =
        |p: &Pose2| p.position.x.is_finite() && p.position.y.is_finite() && p.theta.is_finite();
    if !(ok(now) && ok(then)) {
        return None;
    }
    // q_now = now⁻¹ · then · q_then
    let position = now.inverse_transform(then.position);
    let theta = crate::geometry::wrap_angle(then.theta - now.theta);
    Some(Pose2 { position, theta })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray(bearing: f32, range: f32) -> ScanRay {
        ScanRay {
            beam: 0,
            bearing_rad: bearing,
            range_m: Some(range),
        }
    }

    #[test]
    fn a_wall_is_kept_a_lone_spurious_return_is_not_until_confirmed() {
        let mut g = ScanGuard::new();
        let step = 0.006_135_923;
        // A wall 1 m ahead seen by 11 beams, plus one lone return at 0.4 m, far off to the left.
        let rays = (-5..=5)
            .map(|i| ray(i as f32 * step, 1.0))
            .chain([ray(1.0, 0.4)]);
        g.update(rays.clone(), &Pose2::default(), Pose2::default());
        assert_eq!(g.len(), 11);
        // The same lone return again on the next scan: now it is real.
        g.update(rays, &Pose2::default(), Pose2::default());
        assert_eq!(g.len(), 12);
    }

    #[test]
    fn points_move_with_the_odometry_since_the_scan() {
        let mut g = ScanGuard::new();
        let rays = (-2..=2).map(|i| ray(i as f32 * 0.006, 1.0));
        g.update(rays, &Pose2::default(), Pose2::new(0.0, 0.0, 0.0));
        let mut out: heapless::Vec<GuardPoint, MAX_GUARD_POINTS> = heapless::Vec::new();
        // The robot drove 0.3 m forward since: the wall is 0.7 m ahead now.
        g.current_into(&Pose2::new(0.3, 0.0, 0.0), &mut out);
        assert_eq!(out.len(), 5);
        let mid = out[2].position;
        assert!((mid.x - 0.7).abs() < 1e-4 && mid.y.abs() < 1e-4, "{mid:?}");
        // Turned 90° left in place: the wall is now on the right.
        g.current_into(
            &Pose2::new(0.0, 0.0, core::f32::consts::FRAC_PI_2),
            &mut out,
        );
        let mid = out[2].position;
        assert!(mid.x.abs() < 1e-4 && (mid.y + 1.0).abs() < 1e-4, "{mid:?}");
        assert!((out[2].want_m - 0.035).abs() < 1e-6);
    }
}

#[cfg(test)]
mod surface_tests {
    use super::*;

    /// Deterministic range noise for beam `k`: spread over ±2.5σ of the URG below 1 m, with every
    /// seventh beam a full 2.5σ short (the return that, held alone, stops the robot).
    fn noise(k: i32) -> f32 {
        let u = ((k * 37 + 11).rem_euclid(101)) as f32 / 100.0;
        if k % 7 == 0 {
            -0.025
        } else {
            (u - 0.5) * 0.05
        }
    }

    /// A wall along the robot's left side at `lateral` metres from the scanner's line, seen by the
    /// beams between `from` and `to` (bearings, radians), each return off by [`noise`]; beam
    /// indices consecutive from 0.
    fn wall_left(lateral: f32, from: f32, to: f32) -> impl Iterator<Item = ScanRay> + Clone {
        let first = libm::roundf(from / STEP_RAD) as i32;
        let last = libm::roundf(to / STEP_RAD) as i32;
        (first..=last).map(move |k| {
            let bearing = k as f32 * STEP_RAD;
            ScanRay {
                beam: (k - first) as u16,
                bearing_rad: bearing,
                range_m: Some(lateral / libm::sinf(bearing) + noise(k)),
            }
        })
    }

    fn points(g: &ScanGuard) -> heapless::Vec<GuardPoint, MAX_GUARD_POINTS> {
        let mut out = heapless::Vec::new();
        g.current_into(&Pose2::default(), &mut out);
        out
    }

    #[test]
    fn a_noisy_wall_is_held_where_its_beams_agree_and_no_raw_return_is_dropped() {
        let mut g = ScanGuard::new();
        // 0.25 m to the left, seen from 60° to 110° (a doorway's jamb beside the scanner).
        g.update(
            wall_left(0.25, 1.05, 1.92),
            &Pose2::default(),
            Pose2::default(),
        );
        let out = points(&g);
        let (surface, raw): (
            heapless::Vec<GuardPoint, 1024>,
            heapless::Vec<GuardPoint, 1024>,
        ) = (
            out.iter().filter(|p| !p.raw).copied().collect(),
            out.iter().filter(|p| p.raw).copied().collect(),
        );
        // Every return is there raw, and every one is also a surface point.
        let beams = wall_left(0.25, 1.05, 1.92).count();
        assert_eq!((surface.len(), raw.len()), (beams, beams));
        for p in &surface {
            // The surface points lie within their own bound of the true wall, and that bound is
            // well under one return's 3 cm.
            assert!(
                (p.position.y - 0.25).abs() <= p.want_m - EXTRA_MARGIN_M,
                "{p:?} off the wall"
            );
            assert!(p.want_m < 0.03, "{p:?}");
        }
        // Away from the scan's ends (where the window is shifted inwards), well under 2 cm.
        let tight = surface.iter().filter(|p| p.want_m < 0.02).count();
        assert!(tight >= beams - 2 * SURFACE_BEAMS, "{tight} of {beams}");
        // The returns measured 2.5 cm short are kept where they were measured, only not held
        // against the body beyond staying out of it.
        assert!(raw.iter().any(|p| p.position.y < 0.23));
        assert!(raw.iter().all(|p| p.want_m == RAW_MARGIN_M));
    }

    #[test]
    fn a_post_in_front_of_a_wall_and_a_wall_edge_stand_for_themselves() {
        let mut g = ScanGuard::new();
        // A wall 1 m ahead over 41 beams; beam 20 (straight ahead) sees a post 0.1 m in front of
        // it, and the wall ends after beam 40 (nothing beyond).
        let rays = (0..41u16).map(|b| {
            let bearing = (f32::from(b) - 20.0) * STEP_RAD;
            let wall = 1.0 / libm::cosf(bearing);
            ScanRay {
                beam: b,
                bearing_rad: bearing,
                range_m: Some(if b == 20 { 0.9 } else { wall }),
            }
        });
        g.update(rays.clone(), &Pose2::default(), Pose2::default());
        // Seen twice, so the post's lone return is confirmed.
        g.update(rays, &Pose2::default(), Pose2::default());
        let out = points(&g);
        let post: heapless::Vec<GuardPoint, 8> = out
            .iter()
            .filter(|p| p.position.x < 0.95)
            .copied()
            .collect();
        // The post: one point, at its own range, wanting the full range error bound.
        assert_eq!(post.len(), 1, "{post:?}");
        assert!((post[0].position.x - 0.9).abs() < 1e-4);
        assert!(!post[0].raw && (post[0].want_m - 0.035).abs() < 1e-6);
        // Its neighbours within three beams are not averaged with it either.
        for p in out.iter().filter(|p| !p.raw) {
            let beam = libm::roundf(libm::atan2f(p.position.y, p.position.x) / STEP_RAD) as i32;
            if beam.abs() <= SURFACE_BEAMS as i32 && beam != 0 {
                assert!((p.want_m - 0.035).abs() < 1e-4, "{p:?}");
            }
        }
        // Away from the post, and at the wall's last beams, the wall is averaged.
        assert!(out.iter().any(|p| !p.raw && p.want_m < 0.02));
        let edge = out
            .iter()
            .filter(|p| !p.raw)
            .max_by(|a, b| a.position.y.total_cmp(&b.position.y))
            .unwrap();
        assert!(edge.want_m < 0.035, "{edge:?}");
    }

    #[test]
    fn beams_that_do_not_follow_on_are_not_averaged() {
        let mut g = ScanGuard::new();
        // Seven returns on a wall, but with a beam index missing between them (an error code
        // dropped): no surface is claimed across the gap.
        let rays = [0u16, 1, 2, 4, 5, 6, 7].into_iter().map(|b| ScanRay {
            beam: b,
            bearing_rad: f32::from(b) * STEP_RAD,
            range_m: Some(1.0),
        });
        g.update(rays, &Pose2::default(), Pose2::default());
        assert!(points(&g)
            .iter()
            .all(|p| !p.raw && (p.want_m - 0.035).abs() < 1e-6));
    }
}

#[cfg(test)]
mod memory_tests {
    use super::*;

    #[test]
    fn a_post_passed_by_is_remembered_behind_in_the_odometry_frame() {
        let mut g = ScanGuard::new();
        let mount = crate::geometry::URG_MOUNT;
        // A post 0.5 m ahead and 0.3 m to the left of the robot centre, seen by three beams.
        let post = Point2::new(0.5, 0.3);
        let rays = |robot: Pose2| {
            let q = mount.inverse_transform(robot.inverse_transform(post));
            (-1..=1).map(move |k| ScanRay {
                beam: 0,
                bearing_rad: q.angle() + k as f32 * 0.004,
                range_m: Some(q.norm()),
            })
        };
        let mut robot = Pose2::new(0.0, 0.0, 0.0);
        g.update(rays(robot), &mount, robot);
        // Drive 0.8 m forward in 10 cm steps: the post goes behind the scanner's view.
        for _ in 0..8 {
            robot.position.x += 0.1;
            let q = mount.inverse_transform(robot.inverse_transform(post));
            let visible = q.angle().abs() <= FOV_HALF_RAD;
            if visible {
                g.update(rays(robot), &mount, robot);
            } else {
                g.update(core::iter::empty(), &mount, robot);
            }
        }
        assert!(g.remembered() > 0);
        let mut out: heapless::Vec<GuardPoint, MAX_GUARD_POINTS> = heapless::Vec::new();
        g.current_into(&robot, &mut out);
        // The post is now 0.3 m behind the centre, on the left: remembered there.
        let near = out
            .iter()
            .map(|p| p.position.distance(Point2::new(-0.3, 0.3)))
            .fold(f32::MAX, f32::min);
        assert!(near < 0.01, "{out:?}");
        // Its allowance grew with the driving.
        assert!(out.iter().all(|p| p.want_m > 0.035));
        // Out of view, the remembered post accounts for a map cell where it stands, and for none
        // a hand's breadth away from it.
        let seen = g.seen_through(&robot, &mount).unwrap();
        assert!(seen.accounts_for(Point2::new(-0.3, 0.3)));
        assert!(seen.accounts_for(Point2::new(-0.27, 0.32)));
        assert!(!seen.accounts_for(Point2::new(-0.3, 0.42)));
        assert!(!seen.accounts_for(Point2::new(-0.45, 0.3)));
    }
}

#[cfg(test)]
mod through_tests {
    use super::*;

    /// A full-arc scan (beams 0..=681 from −120°) of a wall across the scanner's x axis at `wall_m`,
    /// with beam `gap` reading no return; the scanner is the robot (no mount offset).
    fn wall_scan(wall_m: f32, gap: Option<u16>) -> impl Iterator<Item = ScanRay> + Clone {
        let b0 = -120.0f32.to_radians();
        (0..=681u16).map(move |beam| {
            let bearing = b0 + f32::from(beam) * STEP_RAD;
            let c = libm::cosf(bearing);
            let range_m = (c > 0.05 && Some(beam) != gap).then(|| (wall_m / c).min(4.0));
            ScanRay {
                beam,
                bearing_rad: bearing,
                range_m,
            }
        })
    }

    #[test]
    fn a_point_in_front_of_the_wall_is_seen_past_and_one_behind_it_or_out_of_view_is_not() {
        let mut g = ScanGuard::new();
        let mount = Pose2::default();
        g.update(wall_scan(2.0, None), &mount, Pose2::default());
        let t = g.seen_through(&Pose2::default(), &mount).unwrap();
        assert!(t.sees_past(Point2::new(1.0, 0.0)));
        assert!(t.sees_past(Point2::new(1.5, 0.4)));
        // Within the wall's range error bound (3 % of 2 m) plus the allowance: not past.
        assert!(!t.sees_past(Point2::new(1.95, 0.0)));
        assert!(!t.sees_past(Point2::new(2.3, 0.0)));
        // Behind the scanner: the blind sector says nothing.
        assert!(!t.sees_past(Point2::new(-0.5, 0.0)));
        // After driving 1.2 m towards the wall the same scan, moved by the odometry, still
        // puts the wall 2 m from where the robot was: 0.5 m ahead is short of it, 1 m is not.
        let moved = g.seen_through(&Pose2::new(1.2, 0.0, 0.0), &mount).unwrap();
        assert!(moved.sees_past(Point2::new(0.5, 0.0)));
        assert!(!moved.sees_past(Point2::new(1.0, 0.0)));
    }

    #[test]
    fn a_missing_return_never_counts_as_seeing_past() {
        let mut g = ScanGuard::new();
        let mount = Pose2::default();
        // Beam 340 (straight ahead is 120°/STEP ≈ 341.3) reads nothing: a dropped step.
        g.update(wall_scan(2.0, Some(341)), &mount, Pose2::default());
        let t = g.seen_through(&Pose2::default(), &mount).unwrap();
        let ahead = |beam: u16| {
            let b = -120.0f32.to_radians() + f32::from(beam) * STEP_RAD;
            Point2::new(libm::cosf(b), libm::sinf(b))
        };
        assert!(!t.sees_past(ahead(341)));
        assert!(!t.sees_past(ahead(342)));
        assert!(t.sees_past(ahead(345)));
        // Without any scan there is no evidence at all.
        assert!(ScanGuard::new()
            .seen_through(&Pose2::default(), &mount)
            .is_none());
    }

    #[test]
    fn a_lone_short_return_is_not_confirmed_for_the_map_and_the_wall_is() {
        let mut g = ScanGuard::new();
        let mount = Pose2::default();
        let spurious = 300u16;
        let rays = wall_scan(2.0, None).map(move |mut r| {
            if r.beam == spurious {
                r.range_m = Some(0.6);
            }
            r
        });
        g.update(rays, &mount, Pose2::default());
        assert!(!g.is_confirmed(spurious));
        assert!(g.is_confirmed(spurious + 1));
        assert!(g.is_confirmed(341));
        // Returns beyond the guard's reach are not checked, and so not refused.
        g.update(wall_scan(3.0, None), &mount, Pose2::default());
        assert!((0..=681).all(|b| g.is_confirmed(b)));
    }
}
