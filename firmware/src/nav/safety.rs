//! The last check before a command reaches the wheels: never move into an obstacle.
//!
//! The youBot's rectangular footprint (plus a margin) is swept along the commanded translation over
//! its stopping distance (`v²/2a` plus one scan period of travel, as the map is only as fresh as the
//! last scan), and turned through its stopping angle for the commanded rotation. Two sets of
//! obstacle points are held against the sweep:
//! - the newest scan's confirmed returns in the robot frame ([`super::scan_guard`]): they do not
//!   depend on the map or the pose estimate, so a drifted estimate cannot let the robot into
//!   anything the laser sees;
//! - the map's occupied cells near the robot, for the URG's blind sector behind it. A cell the
//!   scan accounts for ([`SeenThrough::accounts_for`]) is left out: inside the field of view, one
//!   the newest scan saw past or ended on (the scan is the truth about now there, and a phantom
//!   cell, a spurious return or a cell the pose error moved off its obstacle, must not wedge the
//!   robot; a cell on the obstacle the scan sees is held by that return, where it is now);
//!   behind, one a remembered return stands beside. Under range noise and pose error a surface
//!   is mapped a cell or two in front of itself, and held off such cells a body never fits
//!   through a gap the scan shows open.
//!
//! If a point lies in the sweep, the command is scaled down until it is clear (first as a whole,
//! then rotation or translation alone), down to a stop. A point already within the margin may not
//! come any closer; a point inside the bare body (a map artefact, or an obstacle that moved) does
//! not freeze the robot. Every capacity limit fails closed: when more map cells lie near the robot
//! than the buffer holds, the rest are checked by walking the map again for each candidate, never
//! skipped.

use super::scan_guard::{GuardPoint, SeenThrough};
use super::NavConfig;
use crate::geometry::{BodyVelocity, Footprint, Point2, Pose2};
use crate::map::ClearanceGrid;

/// Time the robot keeps moving on a command before the next scan can stop it, seconds.
const REACTION_S: f32 = 0.1;
/// Allowance for the pose estimate's error when deciding whether a map cell touches the body,
/// metres.
const POSE_ALLOWANCE_M: f32 = 0.005;
/// Depth inside the body beyond which a map cell is taken as an artefact, metres.
const ARTEFACT_DEPTH_M: f32 = 0.03;
/// Most obstacle cells considered around the robot.
const MAX_NEAR: usize = 4096;
const SCALES: [f32; 5] = [1.0, 0.7, 0.5, 0.3, 0.15];

/// Returns `v` scaled down as far as needed for its stopping sweep to stay clear of the map's
/// obstacles and of the newest scan's returns `scan` (robot frame, now), see the module docs.
/// Map cells the newest scan saw past (`through`) are left out.
pub fn make_safe<const W: usize, const H: usize>(
    grid: &ClearanceGrid<W, H>,
    pose: &Pose2,
    v: BodyVelocity,
    config: &NavConfig,
    scan: &[GuardPoint],
    through: Option<&SeenThrough<'_>>,
) -> BodyVelocity {
    let speed = Point2::new(v.vx_m_s, v.vy_m_s).norm();
    let reach = config.footprint.circumradius_m()
        + config.safety_margin_m
        + stopping_distance(speed, config)
        + 2.0 * grid.fine_resolution_m();
    let mut near: heapless::Vec<Point2, MAX_NEAR> = heapless::Vec::new();
    let overflowed = collect_near(grid, pose, reach, through, &mut near);
    let scan_reach = |g: &GuardPoint| g.position.norm() <= reach + g.want_m;
    if near.is_empty() && !overflowed && !scan.iter().any(scan_reach) {
        return v;
    }
    let want = map_cell_want_m(grid, config);
    // Translation and rotation together first, scaled down as one; then either alone (turning in
    // place, or sliding without turning, may be possible where the combination is not).
    let candidates = SCALES
        .iter()
        .map(|&s| (s, s))
        .chain(SCALES.iter().map(|&s| (0.0, s)))
        .chain(SCALES.iter().map(|&s| (s, 0.0)));
    for (ts, rs) in candidates {
        let cand = BodyVelocity {
            vx_m_s: v.vx_m_s * ts,
            vy_m_s: v.vy_m_s * ts,
            omega_rad_s: v.omega_rad_s * rs,
        };
        let sweep = Sweep::new(&cand, config);
        let clear = scan
            .iter()
            .all(|g| sweep.keeps_clear(g.position, scan_want_m(g, config)))
            && near.iter().all(|&p| sweep.keeps_clear(p, want))
            && (!overflowed || map_stays_clear(grid, pose, reach, through, &sweep, want));
        if clear {
            return cand;
        }
    }
    BodyVelocity::default()
}

/// The clearance the safety check wants from a map cell's centre, metres: a cell's obstacle may
/// lie anywhere in the cell, up to half its diagonal from the centre tested, and the pose
/// estimate is off by a few millimetres, so the margin grows by both.
fn map_cell_want_m<const W: usize, const H: usize>(
    grid: &ClearanceGrid<W, H>,
    config: &NavConfig,
) -> f32 {
    grid.fine_resolution_m() * core::f32::consts::FRAC_1_SQRT_2
        + POSE_ALLOWANCE_M
        + config.safety_margin_m
}

/// The clearance the safety check wants from a scan return, metres: its own (the range error
/// bound plus a margin, or a surface estimate's), never less than the configured margin; a raw
/// return behind a surface point only its own (it may not enter the body: the surface point
/// carries the margin).
fn scan_want_m(g: &GuardPoint, config: &NavConfig) -> f32 {
    if g.raw {
        g.want_m
    } else {
        g.want_m.max(config.safety_margin_m)
    }
}

/// The exhaustive map check for when the near-cell buffer overflowed: walks every occupied cell
/// within `reach` again (slower, never partial).
fn map_stays_clear<const W: usize, const H: usize>(
    grid: &ClearanceGrid<W, H>,
    pose: &Pose2,
    reach: f32,
    through: Option<&SeenThrough<'_>>,
    sweep: &Sweep,
    want: f32,
) -> bool {
    let mut clear = true;
    grid.for_each_obstacle_near(pose.position, reach, |centre| {
        if clear {
            let p = pose.inverse_transform(centre);
            clear = p.norm() > reach || accounted_for(through, p) || sweep.keeps_clear(p, want);
        }
    });
    clear
}

/// Translation directions an escape chooses from, evenly round the body.
pub const ESCAPE_DIRECTIONS: usize = 16;
/// How far ahead each escape direction is tried, metres: farther than one back-off goes, so a
/// direction that leads deeper into a pinch shows it.
pub const ESCAPE_PROBE_M: f32 = 0.1;
/// Positions along that probe at which the body is checked.
const ESCAPE_PROBE_STEPS: usize = 5;

/// The robot-frame direction (a unit vector) in which to back off when every wanted motion is
/// refused, if any known obstacle lies within `reach_m` of the body: of
/// [`ESCAPE_DIRECTIONS`] translations, the one along which the body, moved up to
/// [`ESCAPE_PROBE_M`], keeps the most room to the nearest obstacle (the map's cells and the
/// newest scan's returns `scan`, each less the clearance the safety check wants from it). Ties
/// go to the direction most opposite the pull of the nearest obstacles.
///
/// A push away from the nearest obstacles, summed, is a gradient: wedged between two obstacles
/// on opposite corners (two cylinders, an inner corner and a post), the pushes cancel across the
/// pinch and the sum points along it, often deeper in (`cylinder-forest` seed 2,
/// `thesis-complex` seed 18 ended stuck that way). Trying whole moves finds the way the body
/// came in, which is the one that opens up. Bounded: `ESCAPE_DIRECTIONS · ESCAPE_PROBE_STEPS`
/// distance tests per point near the body.
pub fn escape_direction<const W: usize, const H: usize>(
    grid: &ClearanceGrid<W, H>,
    pose: &Pose2,
    reach_m: f32,
    scan: &[GuardPoint],
    through: Option<&SeenThrough<'_>>,
    config: &NavConfig,
) -> Option<Point2> {
    let footprint = &config.footprint;
    let mut near: heapless::Vec<Point2, MAX_NEAR> = heapless::Vec::new();
    collect_near(
        grid,
        pose,
        footprint.circumradius_m() + reach_m.max(ESCAPE_PROBE_M) + config.safety_margin_m,
        through,
        &mut near,
    );
    let map_want = map_cell_want_m(grid, config);
    let points = || {
        near.iter()
            .map(move |&p| (p, map_want))
            .chain(scan.iter().map(|g| (g.position, scan_want_m(g, config))))
    };
    // Nothing close: nothing to escape from. The pull of what is close breaks ties.
    let mut pull = Point2::default();
    let mut close = false;
    for (p, _) in points() {
        let d = footprint.distance_m(p);
        if d < reach_m && p.norm() > 1e-6 {
            close = true;
            let w = 1.0 / (d.max(0.002) * d.max(0.002));
            pull = pull + p * (w / p.norm());
        }
    }
    if !close {
        return None;
    }
    let reach = footprint.circumradius_m() + ESCAPE_PROBE_M + reach_m;
    let mut best: Option<(Point2, f32, f32)> = None;
    for k in 0..ESCAPE_DIRECTIONS {
        let a = k as f32 * core::f32::consts::TAU / ESCAPE_DIRECTIONS as f32;
        let dir = Point2::new(libm::cosf(a), libm::sinf(a));
        let shifts: [Point2; ESCAPE_PROBE_STEPS] = core::array::from_fn(|i| {
            dir * (ESCAPE_PROBE_M * (i + 1) as f32 / ESCAPE_PROBE_STEPS as f32)
        });
        let mut room = f32::MAX;
        for (p, want) in points() {
            if p.norm() > reach + want {
                continue;
            }
            for &shift in &shifts {
                room = room.min(footprint.distance_m(p - shift) - want);
            }
        }
        // Room to the millimetre: closer than that is a tie. The pull's length is the same for
        // every direction, so it ranks them unnormalised.
        let room = libm::roundf(room * 1000.0);
        let away = -dir.dot(pull);
        if best.is_none_or(|(_, r, w)| room > r || (room == r && away > w)) {
            best = Some((dir, room, away));
        }
    }
    best.map(|(dir, _, _)| dir)
}

/// What the laser has seen: the URG looks forward over 240°, so the space behind the robot is
/// unknown until it turns round, and a map of obstacles alone cannot say it is safe to back into.
pub trait SeenMap {
    /// True if world point `p` (metres) has been seen, free or occupied.
    fn is_seen(&self, p: Point2) -> bool;
}

impl<const W: usize, const H: usize> SeenMap for crate::map::OccupancyGrid<W, H> {
    fn is_seen(&self, p: Point2) -> bool {
        self.cell_at(p).is_some_and(|c| !self.is_unknown(c))
    }
}

/// Treats every point as seen (tests of the obstacle checks alone).
pub struct AllSeen;

impl SeenMap for AllSeen {
    fn is_seen(&self, _p: Point2) -> bool {
        true
    }
}

/// Drops the translation of `v` if it has a backward component and the body's rear edge would
/// sweep, over the stopping distance, through space the laser has never seen. Rotation is kept.
pub fn no_blind_reversing(
    seen: &impl SeenMap,
    pose: &Pose2,
    v: BodyVelocity,
    config: &NavConfig,
) -> BodyVelocity {
    if v.vx_m_s >= -1e-4 {
        return v;
    }
    let speed = Point2::new(v.vx_m_s, v.vy_m_s).norm();
    let dir = Point2::new(v.vx_m_s / speed, v.vy_m_s / speed);
    let d = stopping_distance(speed, config) + config.safety_margin_m;
    let (half_length, half_width) = (
        config.footprint.half_length_m,
        config.footprint.half_width_m,
    );
    let rear = -(half_length + config.safety_margin_m);
    let steps = ((d / 0.02) as usize).clamp(1, 32);
    for k in 0..=steps {
        let shift = dir * (d * k as f32 / steps as f32);
        for j in 0..=8 {
            let y = -half_width + 2.0 * half_width * j as f32 / 8.0;
            if !seen.is_seen(pose.transform(Point2::new(rear, y) + shift)) {
                return BodyVelocity {
                    vx_m_s: 0.0,
                    vy_m_s: 0.0,
                    omega_rad_s: v.omega_rad_s,
                };
            }
        }
    }
    v
}

/// Most samples of one stopping motion.
const MAX_SAMPLES: usize = 256;
/// Farthest any footprint point moves between two samples, metres: a point can come at most
/// about half this closer between samples than at them, well inside the margins.
const SAMPLE_SPACING_M: f32 = 0.004;
/// Integration steps between two samples.
const SUBSTEPS: usize = 4;

/// A candidate command's stopping motion: the command held for the reaction time, then braked at
/// the limits (translation and rotation each at their own), integrated as the base really moves,
/// a body-frame velocity turning with the body, so a turning slide curves. Each sample is the
/// robot's position so far in its starting frame and the sine and cosine of minus its rotation.
struct Sweep {
    samples: heapless::Vec<(Point2, f32, f32), MAX_SAMPLES>,
    /// The body swept.
    footprint: Footprint,
    /// Farthest any footprint point travels, metres.
    reach_m: f32,
    /// Largest translation from one sample to the next (or from the start to the first), metres.
    max_shift_m: f32,
    /// Largest turn from one sample to the next, radians.
    max_turn_rad: f32,
}

/// Samples per coarse step of [`Sweep::keeps_clear`].
const COARSE: usize = 8;

impl Sweep {
    fn new(v: &BodyVelocity, config: &NavConfig) -> Self {
        let mut samples = heapless::Vec::new();
        let speed = Point2::new(v.vx_m_s, v.vy_m_s).norm();
        let w = v.omega_rad_s;
        if speed == 0.0 && w == 0.0 {
            return Self {
                samples,
                footprint: config.footprint,
                reach_m: 0.0,
                max_shift_m: 0.0,
                max_turn_rad: 0.0,
            };
        }
        let d = stopping_distance(speed, config);
        let angle = w * w / (2.0 * config.max_alpha_rad_s2) + w.abs() * REACTION_S;
        let duration =
            REACTION_S + (speed / config.max_accel_m_s2).max(w.abs() / config.max_alpha_rad_s2);
        // The corners are a circumradius from the centre.
        let reach_m = d + angle * config.footprint.circumradius_m();
        let steps = ((reach_m / SAMPLE_SPACING_M) as usize).clamp(2, MAX_SAMPLES);
        let dt = duration / (steps * SUBSTEPS) as f32;
        let dir = if speed > 0.0 {
            Point2::new(v.vx_m_s / speed, v.vy_m_s / speed)
        } else {
            Point2::default()
        };
        // Speeds at time t: held, then braked linearly to rest.
        let speed_at = |t: f32| {
            if t <= REACTION_S {
                speed
            } else {
                (speed - config.max_accel_m_s2 * (t - REACTION_S)).max(0.0)
            }
        };
        let omega_at = |t: f32| {
            let m = if t <= REACTION_S {
                w.abs()
            } else {
                (w.abs() - config.max_alpha_rad_s2 * (t - REACTION_S)).max(0.0)
            };
            m.copysign(w)
        };
        let (mut pos, mut theta, mut t) = (Point2::default(), 0.0f32, 0.0f32);
        let (mut max_shift_m, mut max_turn_rad) = (0.0f32, 0.0f32);
        for _ in 0..steps {
            let (pos0, theta0) = (pos, theta);
            for _ in 0..SUBSTEPS {
                // Midpoint rule: the body-frame velocity turned by the heading half-way.
                let tm = t + 0.5 * dt;
                let mid_theta = theta + omega_at(tm) * 0.5 * dt;
                pos = pos + (dir * speed_at(tm)).rotated(mid_theta) * dt;
                theta += omega_at(tm) * dt;
                t += dt;
            }
            max_shift_m = max_shift_m.max(pos.distance(pos0));
            max_turn_rad = max_turn_rad.max((theta - theta0).abs());
            let _ = samples.push((pos, libm::sinf(-theta), libm::cosf(-theta)));
        }
        Self {
            samples,
            footprint: config.footprint,
            reach_m,
            max_shift_m,
            max_turn_rad,
        }
    }

    /// True if robot-frame obstacle point `p` keeps its distance during the motion: it may never
    /// come closer to the body than `want` metres, nor closer than it already is if it is nearer
    /// than that. So the robot may move away from, or along, an obstacle it is close to, never
    /// into it. A point deep inside the body (the map says the robot already overlaps it: an
    /// artefact, or something that moved) is ignored rather than freezing the robot.
    fn keeps_clear(&self, p: Point2, want: f32) -> bool {
        let now = self.footprint.distance_m(p);
        if now < -ARTEFACT_DEPTH_M || now > want + self.reach_m + 1e-3 {
            return true;
        }
        // Closer than wanted already: not one more millimetre (tiny creeping steps add up).
        let floor = if now < want { now - 1e-6 } else { want };
        let distance_at = |&(offset, s, c): &(Point2, f32, f32)| {
            let r = p - offset;
            self.footprint
                .distance_m(Point2::new(c * r.x - s * r.y, s * r.x + c * r.y))
        };
        // Coarse to fine: from one sample to the next the body moves at most `max_step_m`, so its
        // distance to the point changes at most that much; a coarse sample clear of the floor by
        // more than the steps to the next coarse one vouches for the samples between.
        // The point's image moves by the translation step plus the turn step times its distance
        // from the robot centre (at most where it is now plus the sweep's reach).
        let lever = p.norm() + self.reach_m;
        let slack = COARSE as f32 * (self.max_shift_m + self.max_turn_rad * lever);
        self.samples.chunks(COARSE).all(|chunk| {
            chunk
                .first()
                .is_some_and(|first| distance_at(first) >= floor + slack)
                || chunk.iter().all(|x| distance_at(x) >= floor)
        })
    }
}

/// [`Sweep::keeps_clear`] for one point and one command.
#[cfg(test)]
fn point_stays_clear(p: Point2, v: &BodyVelocity, config: &NavConfig, want: f32) -> bool {
    Sweep::new(v, config).keeps_clear(p, want)
}

/// Distance covered from speed `v` (m/s) until standstill, including the reaction time, metres.
pub fn stopping_distance(v: f32, config: &NavConfig) -> f32 {
    v * v / (2.0 * config.max_accel_m_s2) + v * REACTION_S
}

/// Collects the robot-frame positions of the occupied cells within `reach` metres into `out`;
/// true if there were more than it holds (the caller must then not trust `out` alone).
fn collect_near<const W: usize, const H: usize, const N: usize>(
    grid: &ClearanceGrid<W, H>,
    pose: &Pose2,
    reach: f32,
    through: Option<&SeenThrough<'_>>,
    out: &mut heapless::Vec<Point2, N>,
) -> bool {
    // Nothing within the clearance: nothing to collect (clearance is exact up to its cap).
    if grid.clearance_at(pose.position) > reach {
        return false;
    }
    let mut full = false;
    grid.for_each_obstacle_near(pose.position, reach, |centre| {
        let p = pose.inverse_transform(centre);
        if !full && p.norm() <= reach && !accounted_for(through, p) && out.push(p).is_err() {
            full = true;
        }
    });
    full
}

/// True if the newest scan (or a remembered return) accounts for robot-frame map point `p` (see
/// [`SeenThrough::accounts_for`]).
fn accounted_for(through: Option<&SeenThrough<'_>>, p: Point2) -> bool {
    through.is_some_and(|t| t.accounts_for(p))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(vx: f32, vy: f32, w: f32) -> BodyVelocity {
        BodyVelocity {
            vx_m_s: vx,
            vy_m_s: vy,
            omega_rad_s: w,
        }
    }

    /// Returns of a cylinder (centre and radius, robot frame, metres) every 5 mm of its rim
    /// facing the body, as the scan guard holds them.
    fn cylinder(centre: Point2, radius: f32, out: &mut heapless::Vec<GuardPoint, 2048>) {
        let n = (core::f32::consts::TAU * radius / 0.005) as usize;
        for k in 0..n {
            let a = k as f32 * core::f32::consts::TAU / n as f32;
            let p = centre + Point2::new(libm::cosf(a), libm::sinf(a)) * radius;
            let _ = out.push(GuardPoint {
                position: p,
                want_m: 0.035,
                raw: false,
            });
        }
    }

    /// The smallest of each return's distance to the body moved by `shift` less the clearance
    /// it wants, metres.
    fn surplus(scan: &[GuardPoint], c: &NavConfig, shift: Point2) -> f32 {
        scan.iter()
            .map(|g| c.footprint.distance_m(g.position - shift) - g.want_m)
            .fold(f32::MAX, f32::min)
    }

    #[test]
    fn wedged_between_two_cylinders_the_escape_backs_out_of_the_pinch_not_into_it() {
        // Where `cylinder-forest` seed 2 ended stuck: one cylinder 5 cm off the front-left
        // corner, another 6 cm off the rear-right one (the youBot's footprint).
        let c = NavConfig::default();
        let mut scan = heapless::Vec::new();
        cylinder(Point2::new(0.373, 0.443), 0.215, &mut scan);
        cylinder(Point2::new(-0.547, -0.359), 0.246, &mut scan);
        let grid: ClearanceGrid<51, 51> = ClearanceGrid::new();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        // The summed push away from what is close points across the pinch, where within
        // 10 cm the rear-right cylinder comes nearer than the safety check allows.
        let mut push = Point2::default();
        for g in scan.iter() {
            let d = c.footprint.distance_m(g.position);
            if d < 0.1 {
                push = push - g.position * (1.0 / (d * d * g.position.norm()));
            }
        }
        let push = push * (1.0 / push.norm());
        let worst_along = |dir: Point2| {
            (1..=10)
                .map(|k| surplus(&scan, &c, dir * (0.01 * k as f32)))
                .fold(f32::MAX, f32::min)
        };
        assert!(worst_along(push) < 0.0, "push {push:?}");
        // The escape takes the move that opens up: along it the body never comes closer to
        // either cylinder than it is, and the safety check lets it go.
        let dir = escape_direction(&grid, &pose, 0.1, &scan, None, &c).expect("a way out");
        let now = surplus(&scan, &c, Point2::default());
        assert!(now > 0.0);
        assert!(worst_along(dir) >= now - 1e-3, "{dir:?}");
        assert!(
            surplus(&scan, &c, dir * ESCAPE_PROBE_M) > now + 0.01,
            "{dir:?}"
        );
        let back = v(dir.x * 0.05, dir.y * 0.05, 0.0);
        assert_eq!(make_safe(&grid, &pose, back, &c, &scan, None), back);
        // Nothing within reach: no escape.
        let far: heapless::Vec<GuardPoint, 4> = heapless::Vec::from_slice(&[GuardPoint {
            position: Point2::new(1.5, 0.0),
            want_m: 0.035,
            raw: false,
        }])
        .unwrap();
        assert_eq!(escape_direction(&grid, &pose, 0.1, &far, None, &c), None);
    }

    #[test]
    fn driving_at_a_point_ahead_is_refused_and_away_from_it_allowed() {
        let c = NavConfig::default();
        let ahead = Point2::new(0.5, 0.0);
        assert!(!point_stays_clear(ahead, &v(0.6, 0.0, 0.0), &c, 0.03));
        assert!(point_stays_clear(ahead, &v(0.1, 0.0, 0.0), &c, 0.03));
        assert!(point_stays_clear(ahead, &v(-0.6, 0.0, 0.0), &c, 0.03));
        // Beside the robot, driving straight on passes it by.
        assert!(point_stays_clear(
            Point2::new(0.5, 0.3),
            &v(0.6, 0.0, 0.0),
            &c,
            0.03
        ));
        // Sideways into it is refused.
        assert!(!point_stays_clear(
            Point2::new(0.0, 0.3),
            &v(0.0, 0.5, 0.0),
            &c,
            0.03
        ));
    }

    #[test]
    fn turning_sweeps_the_corners() {
        let c = NavConfig::default();
        // A point beside the left flank, near the front, is swept by a counter-clockwise turn only.
        let p = Point2::new(0.2, 0.22);
        assert!(!point_stays_clear(p, &v(0.0, 0.0, 1.0), &c, 0.02));
        assert!(point_stays_clear(p, &v(0.0, 0.0, -1.0), &c, 0.02));
    }

    /// Sees only what lies ahead of x = `seen_from_x` (world frame).
    struct SeenAhead(f32);

    impl SeenMap for SeenAhead {
        fn is_seen(&self, p: Point2) -> bool {
            p.x >= self.0
        }
    }

    #[test]
    fn backing_into_unseen_space_is_refused_turning_is_kept() {
        let c = NavConfig::default();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let back = v(-0.2, 0.0, 0.3);
        // Everything behind the robot has been seen: allowed as is.
        assert_eq!(no_blind_reversing(&SeenAhead(-5.0), &pose, back, &c), back);
        // The space just behind the rear bumper never was: the translation goes, the turn stays.
        assert_eq!(
            no_blind_reversing(&SeenAhead(-0.3), &pose, back, &c),
            v(0.0, 0.0, 0.3)
        );
        // Driving forward is never affected.
        let fwd = v(0.3, 0.1, 0.0);
        assert_eq!(no_blind_reversing(&SeenAhead(-0.3), &pose, fwd, &c), fwd);
    }

    #[test]
    fn a_point_already_close_may_not_come_closer() {
        let c = NavConfig::default();
        // 1 cm off the right flank near the front, inside the wanted 3 cm.
        let p = Point2::new(0.25, -0.20);
        // Turning clockwise swings the flank into it: refused, however slowly.
        assert!(!point_stays_clear(p, &v(0.0, 0.0, -0.03), &c, 0.03));
        // Backing away is fine.
        assert!(point_stays_clear(p, &v(-0.2, 0.0, 0.0), &c, 0.03));
        // Deep inside the body: an artefact, ignored.
        assert!(point_stays_clear(
            Point2::new(0.0, 0.0),
            &v(0.5, 0.0, 0.5),
            &c,
            0.03
        ));
    }
}
