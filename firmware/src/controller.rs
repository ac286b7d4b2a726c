//! `Controller::poll(now, ...)`: one call per cycle, from device bytes to wheel commands.
//!
//! Each call, without blocking on any device:
//! 1. pumps the GP9 driver, exchanges process data with the base (last command out, encoder
//!    ticks in), moves the estimate by the odometry and blends in a fresh GP9 fix;
//! 2. pumps the URG driver; on a new scan: matches it against the map to correct the pose
//!    ([`crate::estimate::scan_match`]), maps it from the corrected pose, updates the clearance
//!    grid, keeps its returns for the map-independent safety check
//!    ([`crate::nav::scan_guard`]), and asks the planner for a decision (this is the per-scan work
//!    the benchmarks time);
//! 3. while the planner is [`Planner::busy`] (part-way through a computation it slices across
//!    cycles, holding the robot meanwhile), and no scan came in this call, lets it work on;
//! 4. computes the velocity for the current decision and hands it to the base for the next cycle.
//!    The safety checks run on every cycle whatever the planner is doing: a planner that is
//!    thinking says [`Decision::Hold`], which the navigator brakes to a stop within its limits.
//!
//! A robot that loses its sensors stops: no valid scan for [`ControllerConfig::scan_timeout`], no
//! usable GP9 fix (stale, or no lock when one is required), or no wheel status taken for
//! [`ODOMETRY_TIMEOUT`] stops the wheels and reports [`Phase::Fault`] with the reason; the
//! controller resumes by itself when the data is back.
//!
//! A robot that cannot get away from a spot (every motion refused for a second, or no progress
//! for [`PROGRESS_WINDOW`]) tells the planner, backs out along its driven path, and after
//! [`MAX_ESCAPES`] failures there ends the mission as [`Phase::NearGoal`] or [`Phase::Stuck`].
//!
//! Storage: the maps and the planner are large (megabytes at the default sizes), so the caller
//! provides them ([`Maps`], and the planner), in a `static` on a microcontroller or in a `Box` on
//! a host.
//!
//! Sizes: the maps' sizes are const parameters of [`Maps`], [`MapView`], [`Planner`] and
//! [`Controller`] (fine grid `W` x `H`, planning grid `PW` x `PH`), defaulting to the deployed
//! 1001 x 1001 and 251 x 251, so memory stays fixed at build time and tests can run the whole
//! controller at small capacities ([`Controller::new_sized`]). Stable Rust cannot derive the
//! planning grid's size from the fine grid's in a type (`W / 4`), so both are given and checked to
//! agree when the code is built.

use crate::drivers::base::{BaseLink, BaseState, YoubotBase, YoubotBaseConfig};
use crate::drivers::gp9::{latlon_to_north_east, GeoPoint, Gp9Config, Gp9Driver};
use crate::drivers::urg::{UrgConfig, UrgDriver};
use crate::estimate::{Estimator, EstimatorConfig, MatchConfig, ScanMatcher};
use crate::geometry::BodyVelocity;
use crate::geometry::{Point2, Pose2, URG_MOUNT};
use crate::map::clearance::CELL_FACTOR;
use crate::map::{ClearanceGrid, GridGeometry, OccupancyGrid};
use crate::nav::breadcrumbs::Breadcrumbs;
use crate::nav::scan_guard::{GuardPoint, ScanGuard, MAX_GUARD_POINTS};
use crate::nav::{NavConfig, NavMode, Navigator};
use crate::plan::{Decision, MapView, Planner};
use crate::time::{Duration, Instant};
use embedded_hal_nb::serial::{Read, Write};

/// Where the robot is to go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Goal {
    /// World frame, metres (x east, y north of the GP9 home).
    Metres(Point2),
    /// WGS-84 latitude/longitude, degrees; converted through the GP9's home.
    LatLon(GeoPoint),
}

/// Why the controller stopped the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultReason {
    /// No valid laser scan within the scan timeout.
    NoScan,
    /// No usable GP9 fix (stale, or without a required GPS lock).
    StalePose,
    /// The base driver is in [`BaseState::Fault`]: transient faults (link lost, over-current,
    /// I²t, power, sensor) clear by themselves and the mission resumes; permanent ones
    /// (firmware mismatch, commutation timeout, start-up mailbox) do not.
    Base,
    /// No wheel status has been taken for [`ODOMETRY_TIMEOUT`] (silent, or refused as
    /// physically impossible): the robot does not know how it moves.
    Odometry,
}

impl core::fmt::Display for FaultReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            FaultReason::NoScan => "no valid laser scan in time",
            FaultReason::StalePose => "no usable GP9 fix",
            FaultReason::Base => "the base is in fault",
            FaultReason::Odometry => "no usable wheel status in time",
        })
    }
}

impl core::error::Error for FaultReason {}

/// The mission's phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Waiting for the first scan, the first fix, the base and (for a lat/lon goal) the GP9 home.
    Starting,
    /// On the way to the goal.
    Seeking,
    /// The goal was declared impossible; on the way back to the start.
    Returning,
    /// At the goal.
    Arrived,
    /// The given goal is out of reach; at the reachable point nearest to it within its
    /// uncertainty (see [`Decision::NearGoal`]).
    NearGoal,
    /// Wedged: [`MAX_ESCAPES`] ways out from the same spot failed (and it is not near the goal);
    /// the wheels are stopped for good.
    Stuck,
    /// Declared impossible, and back at the start.
    BackAtStart,
    /// Stopped because of `FaultReason`; resumes by itself when the data is back.
    Fault(FaultReason),
}

/// Controller parameters.
#[derive(Debug, Clone)]
pub struct ControllerConfig {
    /// URG driver settings.
    pub urg: UrgConfig,
    /// GP9 driver settings.
    pub gp9: Gp9Config,
    /// Base driver settings.
    pub base: YoubotBaseConfig,
    /// Motion limits.
    pub nav: NavConfig,
    /// Turn-then-drive (thesis) or turn-while-driving (omni).
    pub nav_mode: NavMode,
    /// Pose filter settings.
    pub estimator: EstimatorConfig,
    /// Scan-to-map matching settings.
    pub matcher: MatchConfig,
    /// Longest gap between valid scans before the robot stops (issue: 250 ms).
    pub scan_timeout: Duration,
    /// How far a beam without a return is taken as seen-free, metres (thesis: 4 m rated range).
    pub free_range_m: f32,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            urg: UrgConfig::default(),
            gp9: Gp9Config::default(),
            base: YoubotBaseConfig::default(),
            nav: NavConfig::default(),
            nav_mode: NavMode::Omni,
            estimator: EstimatorConfig::default(),
            matcher: MatchConfig::default(),
            scan_timeout: Duration::from_millis(250),
            free_range_m: 4.0,
        }
    }
}

/// The maps the controller keeps: caller-provided storage (about 1.4 MB at the default sizes).
///
/// A `W` x `H` fine grid (about `W·H` bytes) and its `PW` x `PH` planning grid (about `6·PW·PH`
/// bytes), which must be the fine grid's size divided by [`CELL_FACTOR`], rounded up: code that
/// resets maps whose sizes disagree, or builds a controller on them, does not compile.
///
/// ```compile_fail,E0080
/// # use rota_firmware::controller::Maps;
/// # use rota_firmware::map::GridGeometry;
/// // 201 / 4 rounds up to 51, not 50.
/// let reset: fn(&mut Maps<201, 201, 50, 51>, GridGeometry) = Maps::reset;
/// std::hint::black_box(reset);
/// ```
pub struct Maps<
    const W: usize = 1001,
    const H: usize = 1001,
    const PW: usize = 251,
    const PH: usize = 251,
> {
    /// Fine occupancy grid.
    pub grid: OccupancyGrid<W, H>,
    /// Clearance of planning cells, derived from `grid`.
    pub clearance: ClearanceGrid<PW, PH>,
}

impl<const W: usize, const H: usize, const PW: usize, const PH: usize> Maps<W, H, PW, PH> {
    /// Evaluated wherever these sizes are instantiated, so a mismatch fails the build rather than
    /// leaving planning cells over no fine cells (or fine cells no planning cell covers).
    const SIZES_AGREE: () = assert!(
        PW == W.div_ceil(CELL_FACTOR) && PH == H.div_ceil(CELL_FACTOR),
        "the planning grid must be the fine grid's size / CELL_FACTOR, rounded up"
    );

    /// Empty maps with `geometry` (valid on zeroed memory too).
    pub fn reset(&mut self, geometry: GridGeometry) {
        let () = Self::SIZES_AGREE;
        self.grid.reset(geometry);
        self.clearance.reset(&self.grid);
    }
}

/// What one [`Controller::poll`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Report {
    /// The mission's phase after this call.
    pub phase: Phase,
    /// True if a new scan was mapped and planned on in this call (the per-scan work ran).
    pub scan_processed: bool,
    /// True if the planner ran in this call: on a new scan, or working on a computation it slices
    /// across cycles ([`Planner::busy`]). Every such call's duration counts towards the loop's
    /// worst cycle.
    pub planned: bool,
    /// The velocity handed to the base, robot frame.
    pub command: BodyVelocity,
    /// The pose estimate, once there is one.
    pub pose: Option<Pose2>,
}

/// The navigation controller (see the module docs) over [`Maps`] of `W` x `H` fine and `PW` x `PH`
/// planning cells (default: the deployed sizes).
pub struct Controller<
    'a,
    P,
    const W: usize = 1001,
    const H: usize = 1001,
    const PW: usize = 251,
    const PH: usize = 251,
> where
    P: Planner<W, H, PW, PH>,
{
    maps: &'a mut Maps<W, H, PW, PH>,
    planner: &'a mut P,
    urg: UrgDriver,
    gp9: Gp9Driver,
    base: YoubotBase,
    estimator: Estimator,
    matcher: ScanMatcher,
    guard: ScanGuard,
    /// The guard's returns in the robot frame this cycle (kept here, not on the stack: 20 kB).
    returns: heapless::Vec<GuardPoint, MAX_GUARD_POINTS>,
    nav: Navigator,
    config: ControllerConfig,
    goal: Goal,
    mission: Option<(Point2, Point2)>,
    phase: Phase,
    decision: Decision,
    last_scan_at: Option<Instant>,
    last_fix_at: Option<Instant>,
    scans: u32,
    blocked_since: Option<Instant>,
    /// Where the robot was first blocked, and how many blocked reports came from near there.
    stuck_at: Option<(Point2, u8)>,
    /// Where and when the current no-progress window started.
    progress_from: Option<(Point2, Instant)>,
    /// The driven path, oldest first, every [`TRAIL_SPACING_M`] (world frame, metres).
    trail: heapless::Deque<Point2, TRAIL_LEN>,
    /// Backing out along the driven path: the point to reach, and until when to try.
    retreat: Option<(Point2, Instant)>,
    /// The loop-erased driven path since the start: the way back when the map has none.
    way_back: Breadcrumbs<WAY_BACK_CRUMBS>,
    /// True once the escape count was restarted for the way back.
    return_counted: bool,
}

/// Longest gap between taken wheel statuses before the robot stops.
pub const ODOMETRY_TIMEOUT: Duration = Duration::from_millis(100);

/// How long the safety check may refuse every motion before the planner is told, so it can route
/// around the spot.
const BLOCKED_REPORT_AFTER: Duration = Duration::from_millis(1000);
/// Blocked reports from within [`STUCK_RADIUS_M`] of one spot after which the mission ends as
/// [`Phase::Stuck`] instead of trying for ever.
pub const MAX_ESCAPES: u8 = 12;
/// Distance the robot must get from where it was first blocked for the escapes to count afresh,
/// metres.
pub const STUCK_RADIUS_M: f32 = 0.5;
/// Time within which the robot must get [`PROGRESS_MIN_M`] from where it was while driving, or
/// the planner is told it is blocked there.
pub const PROGRESS_WINDOW: Duration = Duration::from_millis(10_000);
/// Distance that counts as progress, metres.
pub const PROGRESS_MIN_M: f32 = 0.25;
/// Failed ways out one window without progress counts as.
const NO_PROGRESS_WEIGHT: u8 = 4;
/// Spacing of the recorded driven path, metres.
const TRAIL_SPACING_M: f32 = 0.05;
/// Points of driven path kept (3.2 m at 5 cm).
const TRAIL_LEN: usize = 64;
/// How far a retreat backs out along the driven path, metres.
pub const RETREAT_M: f32 = 0.5;
/// Distance at which the retreat's end counts as reached, metres.
const RETREAT_TOLERANCE_M: f32 = 0.05;
/// Longest a retreat lasts.
const RETREAT_TIMEOUT: Duration = Duration::from_millis(6000);
/// Crumbs of the way back kept (4 kB: 77 m of loop-erased path at 0.15 m before it is thinned).
pub const WAY_BACK_CRUMBS: usize = 512;
/// Distance at which a crumb of the way back counts as reached, and the start as regained,
/// metres (the planner's own goal tolerance).
const WAY_BACK_TOLERANCE_M: f32 = 0.05;

impl<'a, P: Planner> Controller<'a, P> {
    /// A controller for a mission to `goal`, using `maps` (already reset to the mission's grid
    /// geometry) and `planner`, at the deployed map sizes. Being for those sizes only, it lets
    /// callers build the maps with inferred sizes (`OccupancyGrid::new`, `ClearanceGrid::new`);
    /// [`Self::new_sized`] takes maps of any size.
    pub fn new(
        config: ControllerConfig,
        maps: &'a mut Maps,
        planner: &'a mut P,
        goal: Goal,
    ) -> Self {
        Self::new_sized(config, maps, planner, goal)
    }
}

impl<'a, P, const W: usize, const H: usize, const PW: usize, const PH: usize>
    Controller<'a, P, W, H, PW, PH>
where
    P: Planner<W, H, PW, PH>,
{
    /// [`Self::new`] for maps of any size (the sizes come from `maps`' type).
    pub fn new_sized(
        config: ControllerConfig,
        maps: &'a mut Maps<W, H, PW, PH>,
        planner: &'a mut P,
        goal: Goal,
    ) -> Self {
        let () = Maps::<W, H, PW, PH>::SIZES_AGREE;
        Self {
            maps,
            planner,
            urg: UrgDriver::new(config.urg),
            gp9: Gp9Driver::new(config.gp9.clone()),
            base: YoubotBase::new(config.base.clone()),
            estimator: Estimator::new(config.estimator),
            matcher: ScanMatcher::new(config.matcher),
            guard: ScanGuard::new(),
            returns: heapless::Vec::new(),
            nav: Navigator::new(config.nav_mode, config.nav),
            config,
            goal,
            mission: None,
            phase: Phase::Starting,
            decision: Decision::Hold,
            last_scan_at: None,
            last_fix_at: None,
            scans: 0,
            blocked_since: None,
            stuck_at: None,
            progress_from: None,
            trail: heapless::Deque::new(),
            retreat: None,
            way_back: Breadcrumbs::new(),
            return_counted: false,
        }
    }

    /// One cycle (see the module docs). Call it often (the base expects ~100 Hz or more).
    pub fn poll<U, G, B>(&mut self, now: Instant, urg: &mut U, gp9: &mut G, base: &mut B) -> Report
    where
        U: Read<u8> + Write<u8>,
        G: Read<u8> + Write<u8>,
        B: BaseLink,
    {
        // The pose first, so a scan that arrived in this call is mapped from where the robot is
        // now rather than from where it was a cycle ago (at 1 rad/s, 10 ms of lag smears a wall
        // 3 m away by 3 cm).
        self.gp9.poll(now, gp9);
        // One failed exchange or mailbox transaction is not a fault: the driver counts it and
        // turns a run of them into `BaseFault::LinkLost` (and stale odometry stops the robot
        // through `FaultReason::Odometry` within 100 ms anyway). What stops the robot is the
        // driver's state, so a permanent fault found at start-up (a firmware mismatch) shows.
        let _ = self.base.poll(now, base);
        let base_faulted = matches!(self.base.state(), BaseState::Fault(_));
        let odometry = self.base.odometry().pose;
        self.estimator.predict(now, odometry);
        let fix = self.gp9.fix(now);
        if let Some(fix) = fix {
            if Some(fix.position_at) != self.last_fix_at {
                self.last_fix_at = Some(fix.position_at);
                self.estimator.correct_heading(fix.heading_rad);
                let position = Point2::new(fix.east_m, fix.north_m);
                // A fix off the map is outside anything this mission can reach: refused before
                // it can move the frame.
                if self.maps.grid.cell_at(position).is_some() {
                    self.estimator.correct_position(fix.position_at, position);
                } else {
                    self.estimator.reject_fix();
                }
            }
        }
        let mut scan_processed = false;
        if self.urg.poll(now, urg).is_some() {
            self.last_scan_at = Some(now);
            self.scans += 1;
            scan_processed = self.on_scan(now);
        }
        let mut planned = scan_processed;
        if !scan_processed && self.mission.is_some() && self.planner.busy() {
            if let Some(pose) = self.estimator.pose() {
                // The change log is empty here (cleared after the last scan's step).
                let view = MapView {
                    grid: &self.maps.grid,
                    clearance: &self.maps.clearance,
                };
                self.decision = self.planner.step(&view, &pose);
                planned = true;
            }
        }
        let scan_fresh = self
            .last_scan_at
            .is_some_and(|t| now.saturating_since(t) <= self.config.scan_timeout);
        let fault = if base_faulted {
            Some(FaultReason::Base)
        } else if self.mission.is_some() && !scan_fresh {
            Some(FaultReason::NoScan)
        } else if self.mission.is_some() && fix.is_none() {
            Some(FaultReason::StalePose)
        } else if self.mission.is_some()
            && now.saturating_since(self.base.odometry().updated_at) > ODOMETRY_TIMEOUT
        {
            Some(FaultReason::Odometry)
        } else {
            None
        };
        let pose = self.estimator.pose();
        let given_up = self.given_up();
        let command = match (fault, pose) {
            (Some(reason), _) => {
                self.phase = Phase::Fault(reason);
                self.nav.halt(now);
                self.base.stop();
                BodyVelocity::default()
            }
            (None, _) if given_up.is_some() => {
                self.phase = given_up.unwrap_or(Phase::Stuck);
                self.nav.halt(now);
                self.base.stop();
                BodyVelocity::default()
            }
            (None, Some(pose)) if self.mission.is_some() => {
                self.phase = self.phase_for(&self.decision);
                self.guard.current_into(&odometry, &mut self.returns);
                let decision = self.motion_decision(now, &pose);
                if decision == Decision::BackAtStart {
                    self.phase = Phase::BackAtStart;
                }
                // A target the planner did not choose (a retreat along the trail, a crumb of the
                // way back) is on the driven path, never where the robot is to stand.
                let stop = if decision == self.decision {
                    self.planner.stop_point()
                } else {
                    None
                };
                self.nav.set_stop_point(stop);
                let v = self.nav.update(
                    now,
                    &decision,
                    &pose,
                    &self.maps.clearance,
                    &self.maps.grid,
                    &self.returns,
                    self.guard.seen_through(&odometry, &URG_MOUNT).as_ref(),
                );
                self.watch_blocked(now, &pose, &decision);
                self.base.command(now, v);
                v
            }
            _ => {
                // Not started yet (or started without a pose): back to Starting once a fault
                // that came before the mission has cleared.
                if self.mission.is_none() {
                    self.phase = Phase::Starting;
                }
                self.base.stop();
                BodyVelocity::default()
            }
        };
        Report {
            phase: self.phase,
            scan_processed,
            planned,
            command,
            pose,
        }
    }

    /// Maps the latest scan and plans; false if there is no pose to map it from yet.
    fn on_scan(&mut self, _now: Instant) -> bool {
        let Some(pose) = self.estimator.pose() else {
            return false;
        };
        if self.mission.is_none() {
            // The mission (its start, the planner's first route) begins once the base drives:
            // during start-up the wheels turn for commutation and ignore setpoints.
            if self.base.state() != BaseState::Ready {
                return false;
            }
            let goal = match self.goal {
                Goal::Metres(p) => Some(p),
                Goal::LatLon(target) => self.gp9.home().map(|home| {
                    let (n, e) = latlon_to_north_east(home, target);
                    Point2::new(e as f32, n as f32)
                }),
            };
            let Some(goal) = goal else {
                return false;
            };
            self.mission = Some((pose.position, goal));
            self.planner.begin(pose.position, goal);
        }
        let Some(scan) = self.urg.last_scan() else {
            return false;
        };
        self.guard
            .update(scan.rays(), &URG_MOUNT, self.base.odometry().pose);
        self.estimator
            .correct_with_scan(&self.matcher, &self.maps.grid, &URG_MOUNT, scan.rays());
        let pose = self.estimator.pose().unwrap_or(pose);
        let sensor = pose.compose(&URG_MOUNT);
        // The map takes only the returns the guard confirmed (or could not check): a lone spurious
        // short return is neither an obstacle nor the end of seen-free space.
        let guard = &self.guard;
        self.maps.grid.integrate_scan(
            &sensor,
            scan.rays().filter(|r| guard.is_confirmed(r.beam)),
            self.config.free_range_m,
        );
        self.maps.clearance.apply_changes(&self.maps.grid);
        let view = MapView {
            grid: &self.maps.grid,
            clearance: &self.maps.clearance,
        };
        self.decision = self.planner.step(&view, &pose);
        self.maps.grid.clear_changes();
        true
    }

    /// Tells the planner when the robot has been stuck behind the safety check for a while, or
    /// has made no progress (creeping back and forth) for [`PROGRESS_WINDOW`]; counts both
    /// towards giving up at one spot.
    fn watch_blocked(&mut self, now: Instant, pose: &Pose2, decision: &Decision) {
        if self.planner.busy() {
            // Holding while the planner thinks is neither progress nor being blocked: both
            // windows run on, so thinking often cannot hide a robot that gets nowhere.
            return;
        }
        let target = match *decision {
            Decision::Drive { target, .. } => target,
            _ => {
                self.blocked_since = None;
                self.progress_from = None;
                return;
            }
        };
        let here = pose.position;
        let (from, since) = *self.progress_from.get_or_insert((here, now));
        if from.distance(here) > PROGRESS_MIN_M {
            self.progress_from = Some((here, now));
        } else if now.saturating_since(since) >= PROGRESS_WINDOW {
            self.progress_from = Some((here, now));
            self.planner.report_blocked(pose, target);
            self.count_at_spot(here, NO_PROGRESS_WEIGHT);
            self.start_retreat(now, pose);
        }
        if !matches!(
            self.nav.motion(),
            crate::nav::Motion::Blocked | crate::nav::Motion::Escaping
        ) {
            self.blocked_since = None;
            return;
        }
        let since = *self.blocked_since.get_or_insert(now);
        if now.saturating_since(since) >= BLOCKED_REPORT_AFTER {
            self.planner.report_blocked(pose, target);
            self.blocked_since = None;
            self.count_at_spot(here, 1);
            self.start_retreat(now, pose);
        }
    }

    /// What the navigator is to do: the planner's decision, or while retreating, the way back
    /// along the driven path. Records the driven path.
    fn motion_decision(&mut self, now: Instant, pose: &Pose2) -> Decision {
        if let Some((target, until)) = self.retreat {
            if now >= until || pose.position.distance(target) <= RETREAT_TOLERANCE_M {
                self.retreat = None;
            } else if let Decision::Drive { returning, .. } = self.decision {
                return Decision::Drive { target, returning };
            } else {
                self.retreat = None;
            }
        }
        let here = pose.position;
        if self
            .trail
            .back()
            .is_none_or(|&p| p.distance(here) >= TRAIL_SPACING_M)
        {
            if self.trail.is_full() {
                self.trail.pop_front();
            }
            let _ = self.trail.push_back(here);
        }
        self.way_back.record(here);
        if !self.planner.impossible_declared() {
            return self.decision;
        }
        if !self.return_counted {
            // The way back is a new attempt: escapes spent seeking do not count against it.
            self.return_counted = true;
            self.stuck_at = None;
        }
        if !matches!(self.decision, Decision::Hold) {
            return self.decision;
        }
        // The planner has no route back over the map (under noise it can close behind the
        // robot); the driven path is known free, so retrace it.
        match self.way_back.next_back(here, WAY_BACK_TOLERANCE_M) {
            Some(target) => Decision::Drive {
                target,
                returning: true,
            },
            None if self
                .mission
                .is_some_and(|(start, _)| start.distance(here) <= 2.0 * WAY_BACK_TOLERANCE_M) =>
            {
                Decision::BackAtStart
            }
            None => self.decision,
        }
    }

    /// Starts backing out along the driven path (known free: the body was there) for
    /// [`RETREAT_M`], so the planner's next route starts from somewhere it can turn.
    fn start_retreat(&mut self, now: Instant, pose: &Pose2) {
        let mut walked = 0.0;
        let mut prev = pose.position;
        let mut target = None;
        while let Some(p) = self.trail.pop_back() {
            walked += prev.distance(p);
            prev = p;
            target = Some(p);
            if walked >= RETREAT_M {
                break;
            }
        }
        if let Some(t) = target {
            // The way back is also the way forward again: keep it.
            let _ = self.trail.push_back(t);
            self.retreat = Some((t, now + RETREAT_TIMEOUT));
        }
    }

    /// Adds `weight` failed ways out at `here` (a new spot starts the count again).
    fn count_at_spot(&mut self, here: Point2, weight: u8) {
        match self.stuck_at.as_mut() {
            Some((spot, n)) if spot.distance(here) <= STUCK_RADIUS_M => {
                *n = n.saturating_add(weight);
            }
            _ => self.stuck_at = Some((here, weight)),
        }
    }

    /// What the mission ends as once the robot has failed to get away from one spot
    /// [`MAX_ESCAPES`] times: near the goal if it is within the goal's uncertainty of it (the
    /// goal, as the GPS gives it, lies where the robot cannot go), otherwise stuck.
    fn given_up(&self) -> Option<Phase> {
        let (spot, n) = self.stuck_at?;
        if n < MAX_ESCAPES {
            return None;
        }
        // Wedged on the way back is wedged, wherever the goal is.
        let near = !self.planner.impossible_declared()
            && self
                .mission
                .is_some_and(|(_, goal)| spot.distance(goal) <= self.planner.goal_uncertainty_m());
        Some(if near { Phase::NearGoal } else { Phase::Stuck })
    }

    fn phase_for(&self, decision: &Decision) -> Phase {
        match decision {
            Decision::Arrived => Phase::Arrived,
            Decision::NearGoal { .. } => Phase::NearGoal,
            Decision::BackAtStart => Phase::BackAtStart,
            Decision::Drive {
                returning: true, ..
            } => Phase::Returning,
            _ if self.planner.impossible_declared() => Phase::Returning,
            _ => Phase::Seeking,
        }
    }

    /// The mission's start and goal, world frame, once known.
    pub fn mission(&self) -> Option<(Point2, Point2)> {
        self.mission
    }

    /// The maps.
    pub fn maps(&self) -> &Maps<W, H, PW, PH> {
        self.maps
    }

    /// The planner.
    pub fn planner(&self) -> &P {
        self.planner
    }

    /// The URG driver (state, fault counters).
    pub fn urg(&self) -> &UrgDriver {
        &self.urg
    }

    /// The GP9 driver (state, fault counters).
    pub fn gp9(&self) -> &Gp9Driver {
        &self.gp9
    }

    /// The base driver (state, odometry, fault counters).
    pub fn base(&self) -> &YoubotBase {
        &self.base
    }

    /// The navigator (motion state, safety interventions).
    pub fn nav(&self) -> &Navigator {
        &self.nav
    }

    /// The pose filter (estimate, covariance, what it took and refused).
    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }

    /// Scans received so far.
    pub fn scans(&self) -> u32 {
        self.scans
    }
}
