//! Clearway, Rota's default planner: complete navigation in unknown terrain for an omni base.
//!
//! - **Optimistic map.** Unknown space counts as free; only cells the laser has shown occupied
//!   block. The route is re-checked against the map on every scan and re-planned the moment a
//!   segment is blocked, so the robot learns the world as it goes.
//! - **Complete.** A* ([`astar`]) over the whole planning grid, with no depth limit: "impossible" is
//!   declared only when the search has exhausted every cell reachable from the robot, i.e. no route
//!   exists even in the optimistic map. Then it plans back to the start.
//! - **The body's shape, not a disc.** The route is a polyline ([`route`]) whose segments keep half
//!   the 0.38 m body width plus a margin clear (the robot drives each segment along its long axis)
//!   and whose corners, where the robot turns, prefer room for the whole 580 x 380 mm footprint
//!   (its circumradius plus margin). A 0.5 m doorway, which the thesis's 0.35 m dilation closes,
//!   is passed.
//! - **Keeps its distance.** Clearance below a preferred radius costs extra, so the route runs down
//!   the middle of corridors and doorways when that costs little length.
//! - **No step takes long.** A search that finds no route floods every cell it can reach, which
//!   in a mostly unknown (so free) map is the whole grid: 63 000 cells, about 9 ms. So a search
//!   expands at most `⌈W·H / search_slices⌉` cells per step ([`ClearwayConfig::search_slices`],
//!   8 by default: about 1 ms) and, when that is not enough, returns [`Decision::Hold`] and is
//!   [`Planner::busy`]; the loop steps it again on its next cycles, and it answers within
//!   `search_slices` steps (80 ms at the simulator's 10 ms cycle, less than the URG's 100 ms scan
//!   period). Each slice reads the map as it is then. Short searches, most of them, still answer
//!   in the step that starts them.

pub mod astar;
pub mod route;

use crate::geometry::{Footprint, Point2, Pose2};
use crate::map::ClearanceGrid;
use crate::plan::{Decision, MapView, Marker, MarkerKind, Planner};
use astar::{AStar, SearchCost, SearchError};
use core::task::Poll;
use route::Route;

/// Around the robot, within this distance, cells need only the start's own clearance in a search
/// (`SearchCost::escape_radius_m`), so a robot closer to an obstacle than the pass radius can
/// still leave, metres.
pub const ESCAPE_RADIUS_M: f32 = 0.4;
/// Longest route, in planning cells, that one search returns.
pub const MAX_PATH_CELLS: usize = 4096;
/// Step of the walk that brings a stand-in closer to the goal than its planning cell's centre,
/// metres.
pub const STAND_IN_STEP_M: f32 = 0.01;
/// Most steps of that walk (each [`STAND_IN_STEP_M`]).
pub const STAND_IN_STEPS: usize = 40;
/// The walk is driven only if it brings the robot at least this much nearer the goal, metres.
pub const STAND_IN_GAIN_M: f32 = 0.01;
/// How near the robot comes to the walk's end, metres (the goal tolerance would give back most
/// of what the walk gained).
pub const STAND_IN_TOLERANCE_M: f32 = 0.015;

/// Clearway's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClearwayConfig {
    /// Margin added to the body's half width for straight segments, metres.
    pub pass_margin_m: f32,
    /// Margin added to the footprint's circumradius at corners, metres.
    pub turn_margin_m: f32,
    /// Clearance from which the route pays no penalty, metres.
    pub preferred_clearance_m: f32,
    /// Weight of the clearance penalty (dimensionless).
    pub clearance_weight: f32,
    /// Distance at which an intermediate waypoint counts as reached, metres.
    pub waypoint_tolerance_m: f32,
    /// Distance at which the goal (or the start, when returning) counts as reached, metres
    /// (thesis: 0.05).
    pub goal_tolerance_m: f32,
    /// How far the true goal may lie from the one given, metres: the GPS's error for a goal given
    /// as latitude/longitude. When no route reaches the given goal, the robot goes to the reachable
    /// point nearest to it within this distance (or [`Self::goal_search_radius_m`], if farther)
    /// instead, and says "impossible" only when there is none. 0 (the default, the thesis's
    /// perfect GPS) disables this.
    pub goal_uncertainty_m: f32,
    /// How far from the given goal its stand-in may lie, metres, where that is farther than
    /// [`Self::goal_uncertainty_m`]: the goal is declared impossible only when no point within
    /// this distance is reachable. A GPS's error has no bound, and a region that holds it most of
    /// the time (two CEP, 94 %; one start-up fix in sixteen lies farther off) misses the
    /// reachable space when such a fix carries the goal beyond an outer wall, and a reachable
    /// goal is called impossible. With a GP9 this is its 99.9 % radius
    /// (3.16 CEP, [`crate::drivers::gp9::NEAR_CERTAIN_PER_CEP`]). A wedged robot still counts as
    /// near the goal only within `goal_uncertainty_m` of it. 0 (the default) adds nothing.
    pub goal_search_radius_m: f32,
    /// The body the route makes room for (default: the youBot's).
    pub footprint: Footprint,
    /// Most steps one search is spread over: a step expands at most `⌈W·H / search_slices⌉`
    /// planning cells, so even a search that floods the whole grid (no route, or none yet to a
    /// goal beyond unmapped space) answers within this many steps, and no step takes long. 1
    /// (or 0) runs every search to its end in the step that starts it.
    pub search_slices: u16,
}

impl Default for ClearwayConfig {
    fn default() -> Self {
        Self {
            pass_margin_m: 0.02,
            turn_margin_m: 0.02,
            preferred_clearance_m: 0.5,
            clearance_weight: 3.0,
            waypoint_tolerance_m: 0.08,
            goal_tolerance_m: 0.05,
            goal_uncertainty_m: 0.0,
            goal_search_radius_m: 0.0,
            footprint: Footprint::YOUBOT,
            // Eight slices of the deployed 251 x 251 grid are 7 876 cells each, about 1 ms; the
            // longest search then ends within 80 ms, before the URG's next scan.
            search_slices: 8,
        }
    }
}

impl ClearwayConfig {
    /// Smallest clearance along a segment, metres.
    pub fn pass_radius_m(&self) -> f32 {
        self.footprint.half_width_m + self.pass_margin_m
    }

    /// Clearance wanted where the robot turns in place, metres.
    pub fn turn_radius_m(&self) -> f32 {
        self.footprint.circumradius_m() + self.turn_margin_m
    }
}

/// Counters for benchmarks and reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClearwayStats {
    /// Searches run.
    pub searches: u32,
    /// Searches forced by a blocked route.
    pub replans: u32,
    /// Cells expanded by the last search.
    pub last_expanded: u32,
    /// Searches that overflowed the open list.
    pub inconclusive: u32,
}

/// Clearway planner over a `W` x `H` clearance grid (see the module docs); it implements
/// [`Planner`] for maps of any size whose planning grid is `W` x `H`.
///
/// Holds the search state (about 2.5 MB by default): build it in place with [`Self::init`] where
/// the stack is small; all-zero bytes are a valid value for `init`.
pub struct ClearwayPlanner<const W: usize = 251, const H: usize = 251> {
    config: ClearwayConfig,
    search: AStar<W, H>,
    path: heapless::Vec<(u16, u16), MAX_PATH_CELLS>,
    route: Route,
    start: Point2,
    goal: Point2,
    has_mission: bool,
    returning: bool,
    impossible: bool,
    done: bool,
    stats: ClearwayStats,
    no_go: heapless::Deque<Point2, MAX_NO_GO>,
    /// The reachable point standing in for an unreachable goal (see `goal_uncertainty_m`).
    substitute: Option<Point2>,
    /// The last centimetres from the stand-in's planning cell towards the goal, once there.
    approach: Option<Point2>,
    /// The search under way across steps, if any.
    pending: Option<PendingSearch>,
    /// Cells the current step may still expand.
    budget_left: u32,
}

/// Why a search runs: what its answer is for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Purpose {
    /// At the goal's stand-in (then at `standing_at`): is there a route to the goal now?
    StandIn { standing_at: Option<Point2> },
    /// The route is blocked (or there is none yet): a new one.
    Replan,
    /// The goal was just declared impossible: the route back to the start.
    WayBack,
}

/// A search begun in an earlier step.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PendingSearch {
    purpose: Purpose,
    /// Where the robot was when it began (the route starts there), metres.
    from: Point2,
    /// The planning cell searched for.
    goal_cell: (usize, usize),
}

/// Most spots a mission remembers as impassable for the footprint (oldest forgotten first).
pub const MAX_NO_GO: usize = astar::MAX_AVOID;
/// Radius of a spot reported blocked, metres.
pub const NO_GO_RADIUS_M: f32 = 0.25;

impl<const W: usize, const H: usize> ClearwayPlanner<W, H> {
    /// A planner with `config`.
    pub fn new(config: ClearwayConfig) -> Self {
        Self {
            config,
            search: AStar::new(),
            path: heapless::Vec::new(),
            route: Route::new(),
            start: Point2::default(),
            goal: Point2::default(),
            has_mission: false,
            returning: false,
            impossible: false,
            done: false,
            stats: ClearwayStats::default(),
            no_go: heapless::Deque::new(),
            substitute: None,
            approach: None,
            pending: None,
            budget_left: 0,
        }
    }

    /// Re-initialises in place (valid on zeroed memory).
    pub fn init(&mut self, config: ClearwayConfig) {
        self.config = config;
        self.path.clear();
        self.route.clear();
        self.has_mission = false;
        self.returning = false;
        self.impossible = false;
        self.done = false;
        self.stats = ClearwayStats::default();
        self.no_go.clear();
        self.substitute = None;
        self.approach = None;
        self.pending = None;
    }

    /// Counters.
    pub fn stats(&self) -> ClearwayStats {
        self.stats
    }

    /// The current route's vertices, robot end first.
    pub fn route(&self) -> &[Point2] {
        self.route.vertices()
    }

    /// Where the robot is heading: the start when returning, else the goal or its stand-in.
    fn destination(&self) -> Point2 {
        if self.returning {
            self.start
        } else {
            self.substitute.unwrap_or(self.goal)
        }
    }

    /// The point searches aim at: the start when returning, else always the given goal (a
    /// stand-in is only chosen when that search fails, and dropped when it succeeds again).
    fn search_target(&self) -> Point2 {
        if self.returning {
            self.start
        } else {
            self.goal
        }
    }

    /// Cells one step may expand ([`ClearwayConfig::search_slices`]).
    fn slice_budget(&self) -> u32 {
        match self.config.search_slices {
            0 | 1 => u32::MAX,
            n => ((W * H) as u32).div_ceil(u32::from(n)),
        }
    }

    /// Begins a search from `from` to the search target for `purpose` and spends what is left of
    /// this step's budget on it.
    fn start_search(
        &mut self,
        grid: &ClearanceGrid<W, H>,
        from: Point2,
        purpose: Purpose,
    ) -> Poll<Result<(), SearchError>> {
        self.stats.searches += 1;
        self.pending = None;
        let to = self.search_target();
        let (Some(s), Some(g)) = (grid.cell_at(from), grid.cell_at(to)) else {
            return Poll::Ready(Err(SearchError::OffGrid));
        };
        let cost = SearchCost {
            pass_radius_m: self.config.pass_radius_m(),
            preferred_radius_m: self.config.preferred_clearance_m,
            weight: self.config.clearance_weight,
            escape_radius_m: ESCAPE_RADIUS_M,
        };
        let mut avoid: heapless::Vec<((usize, usize), f32), MAX_NO_GO> = heapless::Vec::new();
        let radius_cells = NO_GO_RADIUS_M / grid.cell_size_m();
        for p in self.no_go.iter() {
            // A spot the robot now stands on cannot be avoided; skip it rather than trap the search.
            if p.distance(from) > NO_GO_RADIUS_M + grid.cell_size_m() {
                if let Some(cell) = grid.cell_at(*p) {
                    let _ = avoid.push((cell, radius_cells));
                }
            }
        }
        if let Err(e) = self.search.begin(grid, s, g, &cost, &avoid) {
            return Poll::Ready(Err(e));
        }
        self.pending = Some(PendingSearch {
            purpose,
            from,
            goal_cell: g,
        });
        self.continue_search(grid)
    }

    /// Spends what is left of this step's budget on the search under way; once it answers, takes
    /// the answer (a stand-in for a goal no route reaches, the route built) and returns it.
    fn continue_search(&mut self, grid: &ClearanceGrid<W, H>) -> Poll<Result<(), SearchError>> {
        let Some(pending) = self.pending else {
            return Poll::Ready(Err(SearchError::NoRoute));
        };
        let before = self.search.expanded;
        let answer = self.search.resume(grid, self.budget_left, &mut self.path);
        self.budget_left = self
            .budget_left
            .saturating_sub(self.search.expanded - before);
        let Poll::Ready(result) = answer else {
            return Poll::Pending;
        };
        self.pending = None;
        self.stats.last_expanded = self.search.expanded;
        Poll::Ready(self.finish_search(grid, pending, result))
    }

    fn finish_search(
        &mut self,
        grid: &ClearanceGrid<W, H>,
        pending: PendingSearch,
        result: Result<(), SearchError>,
    ) -> Result<(), SearchError> {
        if result == Err(SearchError::OpenListFull) {
            self.stats.inconclusive += 1;
        }
        let g = pending.goal_cell;
        let mut to = self.search_target();
        match result {
            Ok(()) => {
                if !self.returning {
                    self.substitute = None;
                }
            }
            Err(SearchError::NoRoute)
                if !self.returning && self.config.goal_uncertainty_m > 0.0 =>
            {
                let reach_m = self
                    .config
                    .goal_uncertainty_m
                    .max(self.config.goal_search_radius_m);
                let radius = reach_m / grid.cell_size_m();
                let Some(cell) = self.search.nearest_reached(g, radius) else {
                    return Err(SearchError::NoRoute);
                };
                self.search.route_to(cell, &mut self.path);
                to = grid.cell_centre(cell.0, cell.1);
                self.substitute = Some(to);
            }
            Err(e) => return Err(e),
        }
        self.route.build(
            grid,
            &self.path,
            pending.from,
            to,
            self.config.pass_radius_m(),
            self.config.turn_radius_m(),
        );
        Ok(())
    }
}

// The mission-level calls are inherent as well as the `Planner` implementation's: that
// implementation is generic over the fine grid's size (clearway reads only the planning grid), so
// on a concrete `ClearwayPlanner` a trait call other than `step` could not tell which fine size
// is meant; the inherent ones need no annotation. The trait's methods forward to them.
impl<const W: usize, const H: usize> ClearwayPlanner<W, H> {
    /// Short name, as given to `--planner`: `clearway` (see [`Planner::name`]).
    pub fn name(&self) -> &'static str {
        "clearway"
    }

    /// Starts a mission from `start` to `goal`, world frame, metres (see [`Planner::begin`]).
    pub fn begin(&mut self, start: Point2, goal: Point2) {
        self.start = start;
        self.goal = goal;
        self.has_mission = true;
        self.returning = false;
        self.impossible = false;
        self.done = false;
        self.route.clear();
        self.no_go.clear();
        self.substitute = None;
        self.approach = None;
        self.pending = None;
    }

    /// Avoids the spot ahead of `pose` towards `target`, where the robot could not move, from now
    /// on, and re-plans on the next scan (see [`Planner::report_blocked`]).
    pub fn report_blocked(&mut self, pose: &Pose2, target: Point2) {
        // The spot just ahead of the robot, towards where it could not go.
        let here = pose.position;
        let d = here.distance(target);
        let ahead = if d > 0.3 {
            here + (target - here) * (0.3 / d)
        } else {
            target
        };
        if self.no_go.is_full() {
            self.no_go.pop_front();
        }
        let _ = self.no_go.push_back(ahead);
        if self.approach.take().is_some() {
            // The last centimetres to a stand-in are refused: settle where the robot stands.
            self.done = true;
        }
        // Re-plan on the next scan (a search under way did not avoid the spot).
        self.route.clear();
        self.pending = None;
    }

    /// True while a search is spread over steps ([`ClearwayConfig::search_slices`]; see
    /// [`Planner::busy`]): the last step returned [`Decision::Hold`] for it.
    pub fn busy(&self) -> bool {
        self.pending.is_some()
    }

    /// True once the goal has been declared impossible in this mission (see
    /// [`Planner::impossible_declared`]).
    pub fn impossible_declared(&self) -> bool {
        self.impossible
    }

    /// How far the true goal may lie from the one given, metres
    /// ([`ClearwayConfig::goal_uncertainty_m`]).
    pub fn goal_uncertainty_m(&self) -> f32 {
        self.config.goal_uncertainty_m
    }

    /// The route's last vertex, when it is the next one, or the stand-in's last centimetres:
    /// where the robot is to stand (see [`Planner::stop_point`]).
    pub fn stop_point(&self) -> Option<Point2> {
        if !self.has_mission || self.done {
            return None;
        }
        match (self.approach, self.route.vertices()) {
            (Some(p), _) => Some(p),
            (None, [last]) => Some(*last),
            _ => None,
        }
    }

    /// A stand-in nearer the goal than `at` (where the robot stands, at the stand-in the search
    /// found): from `at` towards the goal, [`STAND_IN_STEP_M`] at a time, each step to whichever
    /// of the eight neighbouring points comes nearest the goal while keeping the body's clearance
    /// to the exact obstacle cells, for at most [`STAND_IN_STEPS`] steps and two planning cells
    /// from `at`. The search
    /// answers per planning cell (4 fine cells wide), whose centre can lie most of a cell further
    /// from the goal than the body has to stand; and where the goal lies beside a wall, closer
    /// than the body can stand, the nearest point it can stand at is beside the goal along the
    /// wall, not on the straight line from `at` (which runs into the wall): the steps slide
    /// along the wall to it.
    fn closer_stand_in(&self, grid: &ClearanceGrid<W, H>, at: Point2) -> Point2 {
        let pass = self.config.pass_radius_m();
        let limit = grid.cell_size_m() * 2.0;
        let mut best = at;
        for _ in 0..STAND_IN_STEPS {
            let gap = best.distance(self.goal);
            if gap <= STAND_IN_STEP_M {
                break;
            }
            let mut next: Option<(Point2, f32)> = None;
            for &(dc, dr, len) in astar::NEIGHBOURS.iter() {
                let step = STAND_IN_STEP_M / len;
                let p = best + Point2::new(dc as f32 * step, dr as f32 * step);
                let d = p.distance(self.goal);
                if d >= gap
                    || p.distance(at) > limit
                    || next.is_some_and(|(_, nd)| d >= nd)
                    || grid.point_clearance(p, pass + 0.05) < pass
                {
                    continue;
                }
                next = Some((p, d));
            }
            match next {
                Some((p, _)) => best = p,
                None => break,
            }
        }
        best
    }

    /// Reports the current route's waypoints to `f` (see [`Planner::markers`]).
    pub fn markers(&self, f: &mut dyn FnMut(Marker)) {
        for &position in self.route.vertices() {
            f(Marker {
                position,
                kind: MarkerKind::Waypoint,
            });
        }
    }
}

/// Clearway plans on the planning grid alone, so it runs over a fine grid of any size `FW` x `FH`
/// whose planning grid is its own `W` x `H`.
impl<const FW: usize, const FH: usize, const W: usize, const H: usize> Planner<FW, FH, W, H>
    for ClearwayPlanner<W, H>
{
    fn name(&self) -> &'static str {
        Self::name(self)
    }

    fn begin(&mut self, start: Point2, goal: Point2) {
        Self::begin(self, start, goal)
    }

    fn report_blocked(&mut self, pose: &Pose2, target: Point2) {
        Self::report_blocked(self, pose, target)
    }

    fn step(&mut self, maps: &MapView<'_, FW, FH, W, H>, pose: &Pose2) -> Decision {
        if !self.has_mission {
            return Decision::Hold;
        }
        let grid = maps.clearance;
        let here = pose.position;
        self.budget_left = self.slice_budget();
        // A search begun in an earlier step goes on first; the robot holds until it answers.
        let mut finished = None;
        if let Some(pending) = self.pending {
            match self.continue_search(grid) {
                Poll::Pending => return Decision::Hold,
                Poll::Ready(result) => finished = Some((pending.purpose, result)),
            }
        }
        let stand_in_check = match finished {
            Some((Purpose::StandIn { standing_at }, _)) => Some(standing_at),
            Some(_) => None,
            None if !self.done
                && !self.returning
                && self.approach.is_none()
                && self.substitute.is_some()
                && here.distance(self.destination()) <= self.config.goal_tolerance_m =>
            {
                // At the stand-in: search once more for the goal itself (the map has changed on
                // the way), else go the last centimetres the planning grid's cells hide.
                let standing_at = self.substitute;
                if self
                    .start_search(grid, here, Purpose::StandIn { standing_at })
                    .is_pending()
                {
                    return Decision::Hold;
                }
                Some(standing_at)
            }
            None => None,
        };
        if let Some(standing_at) = stand_in_check {
            if self.substitute.is_some() {
                // Still no route to the goal: stay with this stand-in (another one as near
                // would only trade places with it).
                self.substitute = standing_at;
            }
            if self.substitute.is_some() {
                // From where the robot stands (within the goal tolerance of the stand-in).
                let closer = self.closer_stand_in(grid, here);
                if closer.distance(self.goal) + STAND_IN_GAIN_M < here.distance(self.goal) {
                    self.approach = Some(closer);
                }
            }
        }
        if let Some(closer) = self.approach {
            // The last centimetres to a stand-in, checked against the exact obstacle cells (the
            // route's check answers per planning cell) and by the loop's safety check.
            if here.distance(closer) > STAND_IN_TOLERANCE_M
                && grid.point_clearance(here, 1.0) >= self.config.pass_radius_m() - 0.005
            {
                return Decision::Drive {
                    target: closer,
                    returning: false,
                };
            }
            self.approach = None;
            self.done = true;
        }
        if self.done || here.distance(self.destination()) <= self.config.goal_tolerance_m {
            self.done = true;
            return if self.returning {
                Decision::BackAtStart
            } else if self.substitute.is_some()
                && here.distance(self.goal) > self.config.goal_tolerance_m
            {
                // A stand-in for a goal no route reaches: not the goal, and not to be called so
                // (unless its last centimetres brought the robot within the goal's own tolerance,
                // where it has arrived whichever way it came).
                Decision::NearGoal {
                    distance_m: here.distance(self.goal),
                }
            } else {
                Decision::Arrived
            };
        }
        // Drop reached waypoints (never the destination itself: it has its own tolerance).
        while self.route.len() > 1
            && here.distance(self.route.vertices()[0]) <= self.config.waypoint_tolerance_m
        {
            self.route.pop_front();
        }
        let replanned = match finished {
            Some((Purpose::Replan, result)) => Some(result),
            Some((Purpose::WayBack, result)) => {
                if result.is_err() {
                    self.route.clear();
                    return Decision::Hold;
                }
                None
            }
            _ => {
                let blocked = self.route.is_empty()
                    || !self
                        .route
                        .is_clear(grid, here, self.config.pass_radius_m() - 0.005);
                if blocked {
                    if !self.route.is_empty() {
                        self.stats.replans += 1;
                    }
                    match self.start_search(grid, here, Purpose::Replan) {
                        Poll::Pending => return Decision::Hold,
                        Poll::Ready(result) => Some(result),
                    }
                } else {
                    None
                }
            }
        };
        match replanned {
            None | Some(Ok(())) => {}
            Some(Err(SearchError::NoRoute)) | Some(Err(SearchError::OffGrid)) => {
                if self.returning {
                    // Even the way back is closed (the map changed): stand still.
                    self.route.clear();
                    return Decision::Hold;
                }
                self.impossible = true;
                self.returning = true;
                match self.start_search(grid, here, Purpose::WayBack) {
                    Poll::Pending => return Decision::Hold,
                    Poll::Ready(Err(_)) => {
                        self.route.clear();
                        return Decision::Hold;
                    }
                    Poll::Ready(Ok(())) => {}
                }
            }
            Some(Err(SearchError::OpenListFull)) | Some(Err(SearchError::TooManyAvoided)) => {
                self.route.clear();
                return Decision::Hold;
            }
        }
        match self.route.vertices().first() {
            Some(&target) => Decision::Drive {
                target,
                returning: self.returning,
            },
            None => Decision::Hold,
        }
    }

    fn busy(&self) -> bool {
        Self::busy(self)
    }

    fn impossible_declared(&self) -> bool {
        Self::impossible_declared(self)
    }

    fn goal_uncertainty_m(&self) -> f32 {
        Self::goal_uncertainty_m(self)
    }

    fn markers(&self, f: &mut dyn FnMut(Marker)) {
        Self::markers(self, f)
    }

    fn stop_point(&self) -> Option<Point2> {
        Self::stop_point(self)
    }
}
