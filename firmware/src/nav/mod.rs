//! The navigation loop's motion layer: turn, drive, stop, safely.
//!
//! The planner says where to go ([`crate::plan::Decision`]); this module turns that into a
//! robot-frame velocity within the youBot's limits:
//! - [`NavMode::Thesis`]: the thesis's behaviour (4.2.4): turn in place until the heading is within
//!   0.05 rad of the target's bearing, then translate straight to it without rotating.
//! - [`NavMode::Omni`]: the default for the omni base: translate towards the target while turning
//!   to face it, turning in place first only when the heading is far off.
//!
//! Speeds follow a trapezoidal profile (acceleration limits below) that stops on each target. Every
//! command is checked by [`safety`] against the known obstacles: the footprint swept over the
//! stopping distance must stay clear, otherwise the command is scaled down, down to a stop.

pub mod breadcrumbs;
pub mod safety;
pub mod scan_guard;

use crate::geometry::{wrap_angle, BodyVelocity, Footprint, Point2, Pose2};
use crate::map::ClearanceGrid;
use crate::plan::Decision;
use crate::time::Instant;
use scan_guard::{GuardPoint, SeenThrough};

/// How long a back-off lasts once the robot is wedged, milliseconds.
const ESCAPE_MS: u64 = 600;
/// Obstacles closer than this to the body push the back-off, metres.
const ESCAPE_REACH_M: f32 = 0.1;
/// Back-off speed, m/s.
const ESCAPE_SPEED_M_S: f32 = 0.05;

/// How the robot moves towards a target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NavMode {
    /// Turn in place, then drive straight (the thesis).
    Thesis,
    /// Turn while driving (omni base).
    #[default]
    Omni,
}

/// Motion limits and tolerances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavConfig {
    /// Top translation speed, m/s (youBot: 0.8).
    pub max_speed_m_s: f32,
    /// Translation acceleration and braking limit, m/s².
    pub max_accel_m_s2: f32,
    /// Top rotation rate, rad/s.
    pub max_omega_rad_s: f32,
    /// Rotation acceleration limit, rad/s².
    pub max_alpha_rad_s2: f32,
    /// Heading error below which the thesis mode starts driving, radians (thesis: 0.05).
    pub heading_tolerance_rad: f32,
    /// Heading error above which the omni mode turns in place first, radians.
    pub turn_in_place_above_rad: f32,
    /// Extra clearance the safety check keeps around the footprint, metres.
    pub safety_margin_m: f32,
    /// The body the safety check keeps clear (default: the youBot's).
    pub footprint: Footprint,
}

impl Default for NavConfig {
    fn default() -> Self {
        Self {
            max_speed_m_s: 0.8,
            max_accel_m_s2: 0.6,
            max_omega_rad_s: 1.2,
            max_alpha_rad_s2: 2.5,
            heading_tolerance_rad: 0.05,
            turn_in_place_above_rad: 0.35,
            safety_margin_m: 0.02,
            footprint: Footprint::YOUBOT,
        }
    }
}

/// What the motion layer is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// No target.
    Idle,
    /// Turning in place towards the target's bearing.
    Turning,
    /// Translating towards the target.
    Driving,
    /// Stopped by the safety check: the commanded motion would reach a known obstacle.
    Blocked,
    /// Backing off, slowly, from obstacles after being blocked.
    Escaping,
}

/// Velocity control towards a target (see the module docs).
#[derive(Debug, Clone)]
pub struct Navigator {
    config: NavConfig,
    mode: NavMode,
    motion: Motion,
    last: BodyVelocity,
    last_time: Option<Instant>,
    aligned: bool,
    target: Option<Point2>,
    escape_until: Option<Instant>,
    /// Where the robot is to stand at the end of this drive ([`Self::set_stop_point`]).
    stop_point: Option<Point2>,
    /// The heading chosen to stand at the stop point, once the robot is within
    /// [`PARK_RADIUS_M`] of it: (stop point, heading in radians).
    park: Option<(Point2, f32)>,
    /// Number of cycles in which the safety check reduced the command.
    pub safety_interventions: u32,
}

/// Distance from the stop point within which the omni mode turns the body to the heading with
/// the most room there instead of facing the target, metres.
pub const PARK_RADIUS_M: f32 = 0.6;
/// Room around the footprint at the stop point that is enough: a heading that has this much is
/// kept rather than turned from, metres.
pub const PARK_ROOM_M: f32 = 0.1;
/// Headings tried for parking, over a half turn (the footprint is symmetric).
const PARK_HEADINGS: usize = 16;

impl Navigator {
    /// A navigator in `mode` with `config`.
    pub const fn new(mode: NavMode, config: NavConfig) -> Self {
        Self {
            config,
            mode,
            motion: Motion::Idle,
            last: BodyVelocity {
                vx_m_s: 0.0,
                vy_m_s: 0.0,
                omega_rad_s: 0.0,
            },
            last_time: None,
            aligned: false,
            target: None,
            escape_until: None,
            stop_point: None,
            park: None,
            safety_interventions: 0,
        }
    }

    /// Tells the navigator where the current drive ends with the robot standing still (the
    /// planner's [`crate::plan::Planner::stop_point`]), or `None` when the target is a point to
    /// pass. Within [`PARK_RADIUS_M`] of it the omni mode turns to the heading with the most
    /// room at that point (the youBot is 0.2 m longer than wide: a goal 0.25 m from a wall can be
    /// stood at side-on, not facing the wall).
    pub fn set_stop_point(&mut self, stop: Option<Point2>) {
        if stop != self.stop_point {
            self.stop_point = stop;
            self.park = None;
        }
    }

    /// What the robot is doing.
    pub fn motion(&self) -> Motion {
        self.motion
    }

    /// The last commanded velocity.
    pub fn last_command(&self) -> BodyVelocity {
        self.last
    }

    /// Forgets the motion state and commands a stop from standstill (after a fault or a new mission).
    pub fn halt(&mut self, now: Instant) {
        self.last = BodyVelocity::default();
        self.last_time = Some(now);
        self.motion = Motion::Idle;
        self.aligned = false;
    }

    /// The velocity to command at `now` for `decision`, given the pose estimate, the map, the
    /// newest scan's returns in the robot frame now (`scan`, from [`scan_guard::ScanGuard`]) and
    /// where that scan saw past the map's cells (`through`: those are left out of the check).
    #[allow(clippy::too_many_arguments)]
    pub fn update<const W: usize, const H: usize>(
        &mut self,
        now: Instant,
        decision: &Decision,
        pose: &Pose2,
        grid: &ClearanceGrid<W, H>,
        seen: &impl safety::SeenMap,
        scan: &[GuardPoint],
        through: Option<&SeenThrough<'_>>,
    ) -> BodyVelocity {
        let dt = self
            .last_time
            .map_or(0.0, |t| now.saturating_since(t).as_secs_f32())
            .min(0.2);
        self.last_time = Some(now);
        let target = match *decision {
            Decision::Drive { target, .. } => Some(target),
            _ => None,
        };
        if target != self.target {
            self.target = target;
            self.aligned = false;
        }
        if self.mode == NavMode::Omni && self.park.is_none() {
            if let (Some(t), Some(stop)) = (target, self.stop_point) {
                if t == stop && pose.position.distance(t) <= PARK_RADIUS_M {
                    let heading = park_heading(grid, &self.config.footprint, t, pose.theta);
                    self.park = Some((t, heading));
                }
            }
        }
        let park = self
            .park
            .filter(|&(p, _)| Some(p) == target)
            .map(|(_, h)| h);
        let wanted = match target {
            None => {
                self.motion = Motion::Idle;
                BodyVelocity::default()
            }
            Some(t) => self.towards(t, pose, park),
        };
        let limited = self.limit(wanted, dt);
        let mut safe = safety::make_safe(grid, pose, limited, &self.config, scan, through);
        if self.mode == NavMode::Omni && self.motion == Motion::Turning && safe.omega_rad_s == 0.0 {
            // No room to turn here: an omni base can still translate towards the target without
            // turning (typically backing out of a tight spot), if that sweep is clear.
            if let Some(t) = target {
                let sideways = self.translate_only(t, pose);
                let alt = safety::make_safe(
                    grid,
                    pose,
                    self.limit(sideways, dt),
                    &self.config,
                    scan,
                    through,
                );
                if alt.vx_m_s != 0.0 || alt.vy_m_s != 0.0 {
                    self.motion = Motion::Driving;
                    safe = alt;
                }
            }
        }
        // Stopped by the safety check (not merely still accelerating from rest): nothing left of
        // the motion but a crawl. A translation refused outright with only a sliver of turning
        // left is no progress either, and would otherwise hold the robot in place for ever.
        let refused = safe != limited;
        let speed_of = |v: &BodyVelocity| Point2::new(v.vx_m_s, v.vy_m_s).norm();
        let stopped = refused
            && speed_of(&safe) < 1e-3
            && (safe.omega_rad_s.abs() < 0.05 || speed_of(&limited) > 1e-3);
        if refused {
            self.safety_interventions += 1;
        }
        if target.is_some() && stopped {
            // Wedged: every motion towards the target is refused. Back off, slowly, away from the
            // nearest obstacles for a moment, then try again.
            if self.escape_until.is_none() {
                self.escape_until = Some(now + crate::time::Duration::from_millis(ESCAPE_MS));
            }
        }
        if let Some(until) = self.escape_until {
            if now >= until {
                self.escape_until = None;
            } else if let Some(dir) =
                safety::escape_direction(grid, pose, ESCAPE_REACH_M, scan, through, &self.config)
            {
                let back = BodyVelocity {
                    vx_m_s: dir.x * ESCAPE_SPEED_M_S,
                    vy_m_s: dir.y * ESCAPE_SPEED_M_S,
                    omega_rad_s: 0.0,
                };
                let alt = safety::make_safe(grid, pose, back, &self.config, scan, through);
                let alt = safety::no_blind_reversing(seen, pose, alt, &self.config);
                if alt != BodyVelocity::default() {
                    self.motion = Motion::Escaping;
                    self.last = alt;
                    return alt;
                }
            }
        }
        if stopped && target.is_some() {
            self.motion = Motion::Blocked;
        }
        let safe = safety::no_blind_reversing(seen, pose, safe, &self.config);
        self.last = safe;
        safe
    }

    /// Velocity towards `target`; facing it, or turning to `park` (world heading, radians) when
    /// the robot is to stand there.
    fn towards(&mut self, target: Point2, pose: &Pose2, park: Option<f32>) -> BodyVelocity {
        let local = pose.inverse_transform(target);
        let distance = local.norm();
        let bearing = local.angle();
        let c = &self.config;
        let speed = libm::sqrtf(2.0 * c.max_accel_m_s2 * (distance - 0.005).max(0.0))
            .min(c.max_speed_m_s)
            .min(1.5 * distance);
        let dir = if distance > 1e-6 {
            local * (1.0 / distance)
        } else {
            Point2::default()
        };
        // Near the target the bearing is meaningless: hold the heading and creep in.
        let heading_error = match park {
            Some(h) => wrap_angle(h - pose.theta),
            None if distance < 0.05 => 0.0,
            None => wrap_angle(bearing),
        };
        let omega_for = |err: f32| {
            let w = libm::sqrtf(2.0 * c.max_alpha_rad_s2 * err.abs()).min(c.max_omega_rad_s);
            (w.min(3.0 * err.abs())).copysign(err)
        };
        match self.mode {
            NavMode::Thesis => {
                if !self.aligned && heading_error.abs() >= c.heading_tolerance_rad {
                    self.motion = Motion::Turning;
                    return BodyVelocity {
                        vx_m_s: 0.0,
                        vy_m_s: 0.0,
                        omega_rad_s: omega_for(heading_error),
                    };
                }
                self.aligned = true;
                self.motion = Motion::Driving;
                BodyVelocity {
                    vx_m_s: dir.x * speed,
                    vy_m_s: dir.y * speed,
                    omega_rad_s: 0.0,
                }
            }
            NavMode::Omni => {
                if heading_error.abs() > c.turn_in_place_above_rad {
                    self.motion = Motion::Turning;
                    return BodyVelocity {
                        vx_m_s: 0.0,
                        vy_m_s: 0.0,
                        omega_rad_s: omega_for(heading_error),
                    };
                }
                self.motion = Motion::Driving;
                BodyVelocity {
                    vx_m_s: dir.x * speed,
                    vy_m_s: dir.y * speed,
                    omega_rad_s: omega_for(heading_error),
                }
            }
        }
    }

    /// Translation straight towards `target` at the profile's speed, without turning.
    fn translate_only(&self, target: Point2, pose: &Pose2) -> BodyVelocity {
        let local = pose.inverse_transform(target);
        let distance = local.norm();
        if distance < 1e-6 {
            return BodyVelocity::default();
        }
        let c = &self.config;
        let speed = libm::sqrtf(2.0 * c.max_accel_m_s2 * (distance - 0.005).max(0.0))
            .min(c.max_speed_m_s)
            .min(1.5 * distance)
            .min(0.2);
        BodyVelocity {
            vx_m_s: local.x / distance * speed,
            vy_m_s: local.y / distance * speed,
            omega_rad_s: 0.0,
        }
    }

    /// Applies the acceleration limits relative to the previous command.
    fn limit(&self, wanted: BodyVelocity, dt: f32) -> BodyVelocity {
        let c = &self.config;
        let dv = Point2::new(
            wanted.vx_m_s - self.last.vx_m_s,
            wanted.vy_m_s - self.last.vy_m_s,
        );
        let max_dv = c.max_accel_m_s2 * dt;
        let dv = if dv.norm() > max_dv && dv.norm() > 0.0 {
            dv * (max_dv / dv.norm())
        } else {
            dv
        };
        let max_dw = c.max_alpha_rad_s2 * dt;
        let dw = (wanted.omega_rad_s - self.last.omega_rad_s).clamp(-max_dw, max_dw);
        let mut v = BodyVelocity {
            vx_m_s: self.last.vx_m_s + dv.x,
            vy_m_s: self.last.vy_m_s + dv.y,
            omega_rad_s: self.last.omega_rad_s + dw,
        };
        // Stopping is never limited: braking harder than planned beats sliding on.
        let wanted_speed = Point2::new(wanted.vx_m_s, wanted.vy_m_s).norm();
        if wanted_speed == 0.0 && Point2::new(v.vx_m_s, v.vy_m_s).norm() <= max_dv * 2.0 {
            v.vx_m_s = 0.0;
            v.vy_m_s = 0.0;
        }
        if wanted.omega_rad_s == 0.0 && v.omega_rad_s.abs() <= max_dw * 2.0 {
            v.omega_rad_s = 0.0;
        }
        let speed = Point2::new(v.vx_m_s, v.vy_m_s).norm();
        if speed > c.max_speed_m_s {
            let k = c.max_speed_m_s / speed;
            v.vx_m_s *= k;
            v.vy_m_s *= k;
        }
        v.omega_rad_s = v.omega_rad_s.clamp(-c.max_omega_rad_s, c.max_omega_rad_s);
        v
    }
}

/// The heading (world, radians) with which `footprint` standing at `at` has the most room to
/// the known obstacles (the planning grid's occupied fine cells), preferring the fewest radians of
/// turn from `current` among those with [`PARK_ROOM_M`] or, failing that, within 1 cm of the most.
fn park_heading<const W: usize, const H: usize>(
    grid: &ClearanceGrid<W, H>,
    footprint: &Footprint,
    at: Point2,
    current: f32,
) -> f32 {
    let reach = footprint.circumradius_m() + PARK_ROOM_M;
    // Each candidate's heading, the sine and cosine that take a world offset into the body's
    // frame at that heading, and its room: the current heading first, then a half turn in
    // equal steps.
    let mut candidates = [(0.0f32, 0.0f32, 1.0f32, f32::MAX); PARK_HEADINGS + 1];
    for (k, c) in candidates.iter_mut().enumerate() {
        c.0 = if k == 0 {
            current
        } else {
            (k - 1) as f32 * core::f32::consts::PI / PARK_HEADINGS as f32
        };
        (c.1, c.2) = (libm::sinf(-c.0), libm::cosf(-c.0));
    }
    grid.for_each_obstacle_near(at, reach, |p| {
        let d = p - at;
        if d.norm() > reach {
            return;
        }
        for c in candidates.iter_mut() {
            c.3 = c.3.min(footprint.distance_m(d.rotated_by(c.1, c.2)));
        }
    });
    let best = candidates.iter().map(|c| c.3).fold(f32::MIN, f32::max);
    let enough = best.min(PARK_ROOM_M) - 0.01;
    // The footprint is symmetric under a half turn: measure each candidate's turn both ways.
    let turn = |h: f32| {
        let e = wrap_angle(h - current).abs();
        e.min(core::f32::consts::PI - e)
    };
    let mut choice = (current, f32::MAX);
    for c in candidates.iter().filter(|c| c.3 >= enough) {
        let t = turn(c.0);
        if t < choice.1 {
            choice = (c.0, t);
        }
    }
    // Of the two headings that put the body the same way, the one nearer the current heading.
    let h = choice.0;
    if wrap_angle(h - current).abs() <= core::f32::consts::FRAC_PI_2 {
        h
    } else {
        wrap_angle(h + core::f32::consts::PI)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{GridGeometry, OccupancyGrid};

    fn grid() -> Box<OccupancyGrid<101, 101>> {
        let mut g = crate::test_support::boxed_zeroed::<OccupancyGrid<101, 101>>();
        g.reset(GridGeometry {
            centre: Point2::new(0.0, 0.0),
            resolution_m: 0.05,
        });
        g
    }

    fn clearance_of(grid: &OccupancyGrid<101, 101>) -> Box<ClearanceGrid<26, 26>> {
        let mut c = Box::new(ClearanceGrid::new());
        c.reset(grid);
        c
    }

    fn empty() -> Box<ClearanceGrid<26, 26>> {
        clearance_of(&grid())
    }

    fn drive(target: Point2) -> Decision {
        Decision::Drive {
            target,
            returning: false,
        }
    }

    #[test]
    fn thesis_mode_turns_in_place_then_drives_straight() {
        let grid = empty();
        let mut nav = Navigator::new(NavMode::Thesis, NavConfig::default());
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let d = drive(Point2::new(0.0, 1.0));
        let mut t = Instant::ZERO;
        let v = nav.update(t, &d, &pose, &grid, &safety::AllSeen, &[], None);
        assert_eq!(nav.motion(), Motion::Turning);
        assert_eq!((v.vx_m_s, v.vy_m_s), (0.0, 0.0));
        // Aligned: it translates, without rotating.
        let pose = Pose2::new(0.0, 0.0, core::f32::consts::FRAC_PI_2 - 0.01);
        nav.halt(t);
        for _ in 0..20 {
            t += crate::time::Duration::from_millis(10);
            let v = nav.update(t, &d, &pose, &grid, &safety::AllSeen, &[], None);
            assert_eq!(v.omega_rad_s, 0.0);
        }
        assert_eq!(nav.motion(), Motion::Driving);
        assert!(nav.last_command().vx_m_s > 0.05);
    }

    #[test]
    fn acceleration_and_speed_are_limited() {
        let grid = empty();
        let config = NavConfig::default();
        let mut nav = Navigator::new(NavMode::Omni, config);
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let d = drive(Point2::new(2.0, 0.0));
        let mut t = Instant::ZERO;
        let mut prev = 0.0f32;
        nav.update(t, &d, &pose, &grid, &safety::AllSeen, &[], None);
        for _ in 0..300 {
            t += crate::time::Duration::from_millis(10);
            let v = nav.update(t, &d, &pose, &grid, &safety::AllSeen, &[], None);
            assert!(v.vx_m_s - prev <= config.max_accel_m_s2 * 0.01 + 1e-5);
            assert!(v.vx_m_s <= config.max_speed_m_s + 1e-5);
            prev = v.vx_m_s;
        }
        assert!(prev > 0.7);
    }

    /// A wall along y = `y` m across x in [-1, 1] m, mapped from a scanner at the origin.
    fn wall_north(y: f32) -> Box<ClearanceGrid<26, 26>> {
        let mut g = grid();
        let rays = (-40..=40).map(|i| {
            let x = i as f32 * 0.025;
            crate::geometry::ScanRay {
                beam: 0,
                bearing_rad: libm::atan2f(y, x),
                range_m: Some(libm::hypotf(x, y)),
            }
        });
        g.integrate_scan(
            &Pose2::new(0.0, 0.0, 0.0),
            crate::geometry::consecutive_beams(rays),
            4.0,
        );
        assert!(g.occupied_count() > 20);
        clearance_of(&g)
    }

    #[test]
    fn a_stop_point_beside_a_wall_is_stood_at_side_on() {
        // The wall's cells are 5 cm: their centres 0.3 m north of the stop point. Facing the wall
        // (north) the 0.29 m half-length leaves no room; side-on the 0.19 m half-width leaves
        // about 9 cm.
        let grid = wall_north(0.3);
        let at = Point2::new(0.0, 0.0);
        let h = park_heading(&grid, &Footprint::YOUBOT, at, core::f32::consts::FRAC_PI_2);
        assert!(libm::sinf(h).abs() < 0.2, "heading {h} rad faces the wall");
        // With room whichever way, the robot keeps its heading.
        let h = park_heading(&empty(), &Footprint::YOUBOT, at, 1.0);
        assert_eq!(h, 1.0);
        // Already side-on: nothing to turn.
        let h = park_heading(&grid, &Footprint::YOUBOT, at, 0.02);
        assert!((h - 0.02).abs() < 1e-6, "{h}");
    }

    #[test]
    fn the_navigator_turns_to_the_parking_heading_only_for_a_stop_point() {
        let grid = wall_north(0.3);
        let pose = Pose2::new(0.0, -0.3, core::f32::consts::FRAC_PI_2);
        let target = Point2::new(0.0, 0.0);
        let d = drive(target);
        let turn_after = |stop: Option<Point2>| {
            let mut nav = Navigator::new(NavMode::Omni, NavConfig::default());
            nav.set_stop_point(stop);
            let mut t = Instant::ZERO;
            let mut v = BodyVelocity::default();
            for _ in 0..30 {
                t += crate::time::Duration::from_millis(10);
                v = nav.update(t, &d, &pose, &grid, &safety::AllSeen, &[], None);
            }
            v.omega_rad_s
        };
        // Passing through, the robot faces its target (straight ahead): no turn.
        assert!(turn_after(None).abs() < 1e-3);
        // Stopping there, it turns a quarter turn (either way) to stand side-on to the wall.
        assert!(turn_after(Some(target)).abs() > 0.1);
    }

    #[test]
    fn a_known_obstacle_ahead_stops_the_robot() {
        let mut grid = grid();
        // A wall 0.45 m ahead of the robot centre: the front is at 0.29 m.
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let rays = (-10..=10).map(|i| crate::geometry::ScanRay {
            beam: 0,
            bearing_rad: i as f32 * 0.05,
            range_m: Some((0.45 - 0.3005) / libm::cosf(i as f32 * 0.05)),
        });
        grid.integrate_scan(
            &Pose2::new(0.3005, 0.0, 0.0),
            crate::geometry::consecutive_beams(rays),
            4.0,
        );
        assert!(grid.occupied_count() > 0);
        let grid = clearance_of(&grid);
        let mut nav = Navigator::new(NavMode::Omni, NavConfig::default());
        let d = drive(Point2::new(3.0, 0.0));
        let mut t = Instant::ZERO;
        for _ in 0..100 {
            t += crate::time::Duration::from_millis(10);
            let v = nav.update(t, &d, &pose, &grid, &safety::AllSeen, &[], None);
            // Whatever it commands, the stopping distance must end before the wall.
            let stop = v.vx_m_s * v.vx_m_s / (2.0 * NavConfig::default().max_accel_m_s2);
            assert!(0.29 + stop < 0.45, "v {} would hit", v.vx_m_s);
        }
    }
}
