//! The thesis's planner (docs/thesis.md, sections 4.2.3–4.2.4 of the thesis), implemented as written.
//!
//! Each [`Planner::step`]:
//! 1. brings the dilated map ([`dilation`], `bwmorph(maps,'dilate',35)`) up to date from the grid's
//!    change log (the log is the controller's to clear);
//! 2. if the goal is within the reach tolerance (0.05 m in x and in y): [`Decision::Arrived`];
//! 3. if the current tree waypoint is reached, the target becomes the goal (the thesis re-checks the
//!    direct route from every intermediate point);
//! 4. checks the straight route to the target with `configuration_lane` ([`lane`]). Free: drive.
//!    Blocked: the main switch on the tree node under the pointer ([`tree`]): unchecked → `newmiddle`
//!    (vertices of the blocking obstacle, [`skeleton`]) and `ins_tree`; one or two children left →
//!    descend to the open one; impossible → `remove_tree`; at the deepest level → impossible and up.
//!    The new target is checked again in the same step (the map has not changed), so a returned
//!    target is always one whose lane is free; the thesis reaches the same decisions one scan cycle
//!    apart while the robot turns.
//! 5. When the root is impossible ("SOLUÇÃO IMPOSSÍVEL"), the robot retraces the polyline it actually
//!    drove (every reached waypoint and every point where its target changed, loops cut) back to the
//!    start: [`Decision::Drive`] with `returning: true`, then [`Decision::BackAtStart`].
//!
//! Choices where the thesis is ambiguous or where this project's interfaces differ:
//! - Statuses follow section 3.5's prose (see [`tree`]): every new node starts unchecked (0).
//! - Collisions are tested against the dilated map (the configuration space), so a skeleton end,
//!   which lies inside the dilated obstacle, is never reachable as such. A vertex is therefore the
//!   skeleton end pushed outwards along its branch until it leaves the dilated obstacle, then a
//!   further `vertex_clearance_m` (0.25 m) in the dominant axis, so that the lane's side lines
//!   (±0.195 m) end clear of the corner, with a few cells to spare for lanes that run along the
//!   obstacle's side. Only ends within 2 cells of the obstacle's boundary count
//!   (branches out to a corner; thinning spurs inside round shapes do not: the cylinder case).
//! - One visible vertex is inserted as a single child (the thesis's `ins_tree(newpos, [])`), none is
//!   treated like two duplicates (the node is impossible). Ties between extreme vertices go to the
//!   first in MATLAB `find` order (column by column, north to south), like MATLAB's `max`/`min`.
//! - Vertices within 0.2 m of the robot in x and y are ignored (the vertex the robot stands on).
//!
//! Slicing (see [`budget`]): a step spends at most [`ThesisConfig::step_budget`] work units on
//! the expensive parts — rebuilding the dilated map, and `newmiddle`'s labelling, cropping,
//! thinning, branch ends and vertex lanes — and, when that is not enough, stops between two granules
//! and returns [`Decision::Hold`] (the robot stands still while it thinks, as the thesis's robot
//! did while MATLAB computed); [`Planner::busy`] is then true and the next step resumes. While a
//! `newmiddle` is under way the planner's inputs are frozen: the pose is the one the search began
//! from and the dilated map is not updated (grid changes that arrive meanwhile mark it stale, and
//! it is rebuilt, also in slices, once the search has decided). The decisions are therefore exactly
//! those of the unsliced planner (`step_budget` = `u64::MAX`) on the map and pose of the scan the
//! search began on; only the number of steps they take differs.
//!
//! Memory: about 3.2 MB (dilation counters 2 MB, crop image 1 MB, component bitmap 125 kB), all in
//! the struct. All-zero bytes are a valid, empty, uninitialised planner (it holds only integers,
//! floats, bools and arrays of them): a host calls `ThesisPlanner::boxed` (std feature; it
//! allocates zeroed memory and calls [`ThesisPlanner::init`]), a microcontroller puts it in a zeroed
//! `static` and calls `init`. [`ThesisPlanner::new`] builds it on the stack, which a 2 MB test
//! thread cannot hold.
//!
//! Sizes: the planner implements [`Planner`] for the deployed map sizes only (a 1001 x 1001 fine
//! grid; it ignores the planning grid). Its arrays are sized from the grid ([`dilation::GRID_W`],
//! [`dilation::GRID_H`]): the counters at `W·H`, the crop image at `(W + 2)·(H + 2)`, the tiles and
//! the component bitmap at rounded-up quotients of those. Stable Rust cannot write such sizes from
//! a const parameter, so a generic thesis planner would need each of them as a parameter of its
//! own, checked against the grid's: out of proportion for a planner kept to reproduce the thesis.

pub mod budget;
pub mod dilation;
pub mod lane;
pub mod skeleton;
pub mod tree;

use self::budget::Budget;
use self::dilation::Dilation;
use self::skeleton::{Component, Image, Thinning};
use self::tree::{Tree, IMPOSSIBLE, ONE_LEFT, TWO_LEFT, UNCHECKED};
use super::{Decision, MapView, Marker, MarkerKind, Planner};
use crate::geometry::{Point2, Pose2};
use crate::map::OccupancyGrid;
use dilation::{GRID_H, GRID_W};

/// The thesis planner's parameters (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThesisConfig {
    /// Dilation of the obstacles, metres (thesis: 35 passes of a 3x3 mask at 1 cm = 0.35 m; a
    /// square of this half-side, converted with the grid's resolution).
    pub dilation_m: f32,
    /// Offset of the lane's side lines from its centre line, metres (thesis: 0.195).
    pub half_width_m: f32,
    /// Candidates closer than this to a tree node are duplicates, metres (thesis: 0.2).
    pub duplicate_radius_m: f32,
    /// A waypoint is reached within this in x and in y, metres (thesis: 0.05).
    pub reach_tolerance_m: f32,
    /// Vertices within this of the robot in x and in y are ignored, metres (thesis: 0.2).
    pub ignore_radius_m: f32,
    /// How far beyond the dilated obstacle a vertex is placed, metres (this project: 0.25, the half
    /// width and a few cells; see the module docs).
    pub vertex_clearance_m: f32,
    /// Work one step may spend on the expensive parts, [`budget`] units (cells or pixels visited);
    /// `u64::MAX` runs every computation to its end in one step. Default
    /// [`DEFAULT_STEP_BUDGET`]. A budget of 0 still runs one granule per step.
    pub step_budget: u64,
}

/// Default [`ThesisConfig::step_budget`], units: about 2 ms of work on the development machine
/// (a 2020s x86 core), so a controller cycle with a step in it stays far below the 20 ms a cycle
/// may take; a slower robot PC (the thesis's Atom D510) takes a few times longer per unit.
pub const DEFAULT_STEP_BUDGET: u64 = 400_000;

impl Default for ThesisConfig {
    fn default() -> Self {
        Self {
            dilation_m: 0.35,
            half_width_m: 0.195,
            duplicate_radius_m: 0.2,
            reach_tolerance_m: 0.05,
            ignore_radius_m: 0.2,
            vertex_clearance_m: 0.25,
            step_budget: DEFAULT_STEP_BUDGET,
        }
    }
}

/// Visible vertices kept per `newmiddle` (further ones, in `find` order, are dropped).
pub const MAX_VERTICES: usize = 128;
/// Points of the driven polyline kept for the way back.
pub const MAX_TRAIL: usize = 64;
/// Cells a skeleton end may lie inside the obstacle's boundary and still be a vertex.
const VERTEX_BOUNDARY_CELLS: i32 = 2;
/// Skeleton pixels followed back from an end to estimate its branch's direction.
const BRANCH_TRACE: usize = 8;

const PHASE_IDLE: u8 = 0;
const PHASE_SEEKING: u8 = 1;
const PHASE_RETURNING: u8 = 2;
const PHASE_ARRIVED: u8 = 3;
const PHASE_BACK: u8 = 4;

/// `newmiddle` stages (the search is idle at `NM_IDLE`).
const NM_IDLE: u8 = 0;
const NM_LABEL: u8 = 1;
const NM_CROP: u8 = 2;
const NM_THIN: u8 = 3;
const NM_ENDS: u8 = 4;
const NM_VERTICES: u8 = 5;
/// Work charged for one vertex: its branch trace and its three lane lines across the grid, units.
const VERTEX_UNITS: u64 = 3 * (GRID_W as u64 + GRID_H as u64) / 2;

/// A vertex candidate: its skeleton end (grid cell) and the waypoint derived from it.
#[derive(Debug, Clone, Copy, Default)]
struct Vertex {
    col: i32,
    row: i32,
    waypoint: Point2,
}

/// Where a sliced `newmiddle` and the step loop around it stand between steps (see the module
/// docs). All-zero bytes are the idle state.
#[derive(Debug, Clone, Copy, Default)]
struct Search {
    /// One of the `NM_*` stages; `NM_IDLE` when no search is under way.
    stage: u8,
    /// The robot's position when the search began, metres (the frozen pose).
    robot: Point2,
    /// The step loop's pass the search was started from.
    pass: u32,
    /// The blocking component's box, grid cells.
    bbox: skeleton::BBox,
    /// Next grid row of the crop.
    crop_row: usize,
    /// Next image column of the branch-end scan.
    end_col: i32,
    /// Branch ends found (at most [`MAX_VERTICES`]).
    n_ends: usize,
    /// Next branch end to turn into a vertex.
    next_end: usize,
    /// Visible vertices kept.
    n_visible: usize,
    /// True if grid changes arrived while the search held the dilated map frozen.
    missed_changes: bool,
}

/// The thesis's planner; `DEPTH` is the tree's depth (thesis: 4).
pub struct ThesisPlanner<const DEPTH: usize = 4> {
    config: ThesisConfig,
    initialised: bool,
    dilation: Dilation,
    component: Component,
    image: Image,
    tree: Tree<DEPTH>,
    phase: u8,
    start: Point2,
    goal: Point2,
    /// True while the target is the goal, false while it is the node under the tree's pointer.
    to_goal: bool,
    impossible: bool,
    trail: [Point2; MAX_TRAIL],
    trail_len: u8,
    vertices: [Vertex; MAX_VERTICES],
    /// Branch ends of the current `newmiddle`'s skeleton, image pixels.
    ends: [(i32, i32); MAX_VERTICES],
    thinning: Thinning,
    search: Search,
    newmiddle_calls: u32,
}

impl ThesisPlanner {
    /// A ready planner with the thesis's depth-4 tree. About 3.2 MB built on the stack: where the
    /// stack is small build it zeroed in place and call [`Self::init`] instead.
    pub fn new(config: ThesisConfig) -> Self {
        Self::with_depth(config)
    }
}

impl<const DEPTH: usize> ThesisPlanner<DEPTH> {
    /// A ready planner with a `DEPTH`-level tree (same size caveat as [`ThesisPlanner::new`]).
    pub fn with_depth(config: ThesisConfig) -> Self {
        let mut p = Self {
            config,
            initialised: false,
            dilation: Dilation::EMPTY,
            component: Component::EMPTY,
            image: Image::EMPTY,
            tree: Tree::new(),
            phase: PHASE_IDLE,
            start: Point2::default(),
            goal: Point2::default(),
            to_goal: false,
            impossible: false,
            trail: [Point2::new(0.0, 0.0); MAX_TRAIL],
            trail_len: 0,
            vertices: [Vertex {
                col: 0,
                row: 0,
                waypoint: Point2::new(0.0, 0.0),
            }; MAX_VERTICES],
            ends: [(0, 0); MAX_VERTICES],
            thinning: Thinning::EMPTY,
            search: Search::default(),
            newmiddle_calls: 0,
        };
        p.init(config);
        p
    }

    /// A ready planner built directly on the heap (no 3 MB stack value), for hosts.
    #[cfg(any(test, feature = "std"))]
    #[allow(unsafe_code)]
    pub fn boxed(config: ThesisConfig) -> std::boxed::Box<Self> {
        let layout = std::alloc::Layout::new::<Self>();
        // SAFETY: the layout is the non-zero-sized `Self`'s own. Every field is an integer, float,
        // bool, `Point2` (two floats) or an array or struct of those, for which all-zero bytes are
        // a valid value, so the zeroed allocation is a valid `Self` that the Box may own.
        let mut p = unsafe {
            let ptr = std::alloc::alloc_zeroed(layout).cast::<Self>();
            if ptr.is_null() {
                std::alloc::handle_alloc_error(layout);
            }
            std::boxed::Box::from_raw(ptr)
        };
        p.init(config);
        p
    }

    /// Makes a zero-initialised (or any) value ready: sets `config`, forgets any mission and forces
    /// a rebuild of the dilated map on the next step.
    pub fn init(&mut self, config: ThesisConfig) {
        self.config = config;
        self.initialised = true;
        self.dilation.invalidate();
        self.tree = Tree::new();
        self.phase = PHASE_IDLE;
        self.to_goal = false;
        self.impossible = false;
        self.trail_len = 0;
        self.newmiddle_calls = 0;
        self.search = Search::default();
    }

    /// The parameters in use.
    pub fn config(&self) -> &ThesisConfig {
        &self.config
    }

    /// The backtracking tree (nodes, statuses, pointer, depth used).
    pub fn tree(&self) -> &Tree<DEPTH> {
        &self.tree
    }

    /// The dilated map as last updated.
    pub fn dilation(&self) -> &Dilation {
        &self.dilation
    }

    /// How many times `newmiddle` ran in this mission.
    pub fn newmiddle_calls(&self) -> u32 {
        self.newmiddle_calls
    }

    /// The current target, metres: the goal, the node under the pointer, or (returning) the next
    /// point of the way back; `None` before a mission or after its end.
    pub fn target(&self) -> Option<Point2> {
        match self.phase {
            PHASE_SEEKING if self.to_goal => Some(self.goal),
            PHASE_SEEKING => self.tree.current().map(|n| n.position),
            PHASE_RETURNING => self.trail_last(),
            _ => None,
        }
    }

    fn reached(&self, p: Point2, target: Point2) -> bool {
        let tol = self.config.reach_tolerance_m;
        libm::fabsf(p.x - target.x) < tol && libm::fabsf(p.y - target.y) < tol
    }

    fn trail_last(&self) -> Option<Point2> {
        let n = self.trail_len as usize;
        n.checked_sub(1).and_then(|i| self.trail.get(i)).copied()
    }

    /// Appends a point of the driven polyline, cutting the loop back to an earlier point near it.
    fn trail_push(&mut self, p: Point2) {
        let near = 2.0 * self.config.reach_tolerance_m;
        let n = (self.trail_len as usize).min(MAX_TRAIL);
        if let Some(i) = self
            .trail
            .get(..n)
            .and_then(|t| t.iter().position(|q| q.distance(p) < near))
        {
            self.trail_len = (i + 1) as u8;
            return;
        }
        if n < MAX_TRAIL {
            if let Some(s) = self.trail.get_mut(n) {
                *s = p;
                self.trail_len += 1;
            }
        } else if let Some(s) = self.trail.get_mut(MAX_TRAIL - 1) {
            // Full: the last leg goes straight to the newest point.
            *s = p;
        }
    }

    fn lane(&self, grid: &OccupancyGrid, a: Point2, b: Point2) -> Option<(i32, i32)> {
        lane::configuration_lane(grid, &self.dilation, a, b, self.config.half_width_m)
    }

    /// The main switch on a collision for the node under the pointer, but for `newmiddle`: true if
    /// the node is unchecked (above the deepest level), so `newmiddle` must compute its children;
    /// otherwise the tree has been updated.
    fn on_collision(&mut self) -> bool {
        let (level, _) = self.tree.pointer();
        let status = self.tree.current().map_or(IMPOSSIBLE, |n| n.status);
        if level >= DEPTH {
            self.tree.set_status(IMPOSSIBLE);
            self.tree.remove();
            return false;
        }
        match status {
            UNCHECKED => return true,
            TWO_LEFT | ONE_LEFT => {
                if !self.tree.descend() {
                    self.tree.set_status(IMPOSSIBLE);
                    self.tree.remove();
                }
            }
            _ => self.tree.remove(),
        }
        false
    }

    /// `ins_tree` with `newmiddle`'s waypoints, or the node ruled out when there are none.
    fn insert_vertices(&mut self, (first, second): (Option<Point2>, Option<Point2>)) {
        match first {
            Some(p1) => {
                self.tree.insert(p1, second, self.config.duplicate_radius_m);
            }
            None => {
                // No visible vertex: nothing to try from here.
                self.tree.set_status(IMPOSSIBLE);
                self.tree.remove();
            }
        }
    }

    /// `newmiddle` run to its end at once: the waypoints to insert, explored-first first (see the
    /// module docs).
    #[cfg(test)]
    fn newmiddle(
        &mut self,
        grid: &OccupancyGrid,
        robot: Point2,
        blocker: (i32, i32),
    ) -> (Option<Point2>, Option<Point2>) {
        self.newmiddle_start(robot, blocker, 0);
        let found = self.newmiddle_run(grid, &mut Budget::unlimited());
        self.search = Search::default();
        found.unwrap_or((None, None))
    }

    /// Starts a `newmiddle` for the route from `robot` blocked at `blocker`, begun in the step
    /// loop's pass `pass`.
    fn newmiddle_start(&mut self, robot: Point2, blocker: (i32, i32), pass: u32) {
        self.newmiddle_calls = self.newmiddle_calls.saturating_add(1);
        self.search = Search {
            stage: NM_LABEL,
            robot,
            pass,
            ..Search::default()
        };
        if !self.component.label_start(&self.dilation, blocker) {
            // Nothing dilated there: no vertices.
            self.search.stage = NM_VERTICES;
        }
    }

    /// Runs the `newmiddle` under way on within `budget`: its waypoints once done, `None` while
    /// work is left for another step.
    #[allow(clippy::type_complexity)]
    fn newmiddle_run(
        &mut self,
        grid: &OccupancyGrid,
        budget: &mut Budget,
    ) -> Option<(Option<Point2>, Option<Point2>)> {
        loop {
            match self.search.stage {
                NM_LABEL => {
                    let b = self.component.label_run(&self.dilation, budget)?;
                    self.search.bbox = b;
                    if self.component.crop_start(&mut self.image) {
                        self.search.crop_row = b.row0;
                        self.search.stage = NM_CROP;
                    } else {
                        self.search.stage = NM_VERTICES;
                    }
                }
                NM_CROP => {
                    if !self
                        .component
                        .crop_rows(&mut self.image, &mut self.search.crop_row, budget)
                    {
                        return None;
                    }
                    self.thinning.start(&self.image);
                    self.search.stage = NM_THIN;
                }
                NM_THIN => {
                    self.thinning.run(&mut self.image, budget)?;
                    self.search.end_col = 0;
                    self.search.n_ends = 0;
                    self.search.stage = NM_ENDS;
                }
                NM_ENDS => {
                    let ends = &mut self.ends;
                    let n = &mut self.search.n_ends;
                    let col = &mut self.search.end_col;
                    let done = skeleton::endpoints_from(&self.image, col, budget, |x, y| {
                        if let Some(e) = ends.get_mut(*n) {
                            *e = (x, y);
                            *n += 1;
                        }
                    });
                    if !done {
                        return None;
                    }
                    self.search.next_end = 0;
                    self.search.n_visible = 0;
                    self.search.stage = NM_VERTICES;
                }
                NM_VERTICES => {
                    while self.search.next_end < self.search.n_ends {
                        if budget.is_spent() {
                            return None;
                        }
                        budget.spend(VERTEX_UNITS);
                        let i = self.search.next_end;
                        self.search.next_end += 1;
                        self.consider_end(grid, i);
                    }
                    return Some(self.pick_vertices());
                }
                _ => return Some((None, None)),
            }
        }
    }

    /// Keeps branch end `i` as a visible vertex if it is one (`newmiddle`'s filter).
    fn consider_end(&mut self, grid: &OccupancyGrid, i: usize) {
        let Some(&(x, y)) = self.ends.get(i) else {
            return;
        };
        let (b, robot) = (self.search.bbox, self.search.robot);
        let (col, row) = (b.col0 as i32 + x - 1, b.row0 as i32 + y - 1);
        let Some(wp) = self.vertex_waypoint(grid, x, y, col, row) else {
            return;
        };
        let ignore = self.config.ignore_radius_m;
        if libm::fabsf(wp.x - robot.x) <= ignore && libm::fabsf(wp.y - robot.y) <= ignore {
            return;
        }
        if self.lane(grid, robot, wp).is_some() {
            return;
        }
        if let Some(v) = self.vertices.get_mut(self.search.n_visible) {
            *v = Vertex {
                col,
                row,
                waypoint: wp,
            };
            self.search.n_visible += 1;
        }
    }

    /// The extreme visible vertices, explored-first first (see the module docs).
    fn pick_vertices(&self) -> (Option<Point2>, Option<Point2>) {
        let robot = self.search.robot;
        let visible = self.vertices.get(..self.search.n_visible).unwrap_or(&[]);
        match visible {
            [] => (None, None),
            [only] => (Some(only.waypoint), None),
            [head, rest @ ..] => {
                let along_x =
                    libm::fabsf(self.goal.x - robot.x) > libm::fabsf(self.goal.y - robot.y);
                // First occurrence wins ties, as MATLAB's max/min over `find` order.
                let pick = |better: &dyn Fn(&Vertex, &Vertex) -> bool| {
                    let mut best = *head;
                    for v in rest {
                        if better(v, &best) {
                            best = *v;
                        }
                    }
                    best.waypoint
                };
                if along_x {
                    // Topmost (smallest row) first, then bottommost.
                    (
                        Some(pick(&|a, b| a.row < b.row)),
                        Some(pick(&|a, b| a.row > b.row)),
                    )
                } else {
                    // Rightmost (largest column) first, then leftmost.
                    (
                        Some(pick(&|a, b| a.col > b.col)),
                        Some(pick(&|a, b| a.col < b.col)),
                    )
                }
            }
        }
    }

    /// Ends the search: its frozen dilated map is rebuilt on the next step if changes were missed.
    fn end_search(&mut self) {
        if self.search.missed_changes {
            self.dilation.invalidate();
        }
        self.search = Search::default();
    }

    /// True while a computation is part-way (see [`Planner::busy`]).
    pub fn is_busy(&self) -> bool {
        self.search.stage != NM_IDLE || (self.phase == PHASE_SEEKING && !self.dilation.is_synced())
    }

    /// The waypoint for the skeleton end at image (`x`, `y`) = grid (`col`, `row`), or `None` if it
    /// is not a vertex (a spur inside the obstacle) or no free point lies beyond it on the grid.
    fn vertex_waypoint(
        &self,
        grid: &OccupancyGrid,
        x: i32,
        y: i32,
        col: i32,
        row: i32,
    ) -> Option<Point2> {
        let k = VERTEX_BOUNDARY_CELLS;
        let touches =
            (-k..=k).any(|dr| (-k..=k).any(|dc| !self.component.contains(col + dc, row + dr)));
        if !touches {
            return None;
        }
        // Follow the branch back from its end to get its outward direction.
        let (mut px, mut py) = (x, y);
        let (mut prev_x, mut prev_y) = (x, y);
        for _ in 0..BRANCH_TRACE {
            let mut next = None;
            let mut count = 0;
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (px + dx, py + dy);
                    if (dx, dy) == (0, 0) || (nx, ny) == (prev_x, prev_y) || (nx, ny) == (x, y) {
                        continue;
                    }
                    if self.image.get(nx, ny) {
                        count += 1;
                        next = Some((nx, ny));
                    }
                }
            }
            match next {
                Some((nx, ny)) if count <= 2 => {
                    prev_x = px;
                    prev_y = py;
                    px = nx;
                    py = ny;
                }
                _ => break,
            }
        }
        // Image y grows south, world y north.
        let dir = Point2::new((x - px) as f32, (py - y) as f32);
        let len = dir.norm();
        if len < 0.5 {
            return None;
        }
        let u = dir * (1.0 / len);
        let res = grid.resolution_m();
        let end_cell = crate::map::Cell::new(u16::try_from(col).ok()?, u16::try_from(row).ok()?);
        let mut q = grid.cell_centre(end_cell);
        let max_steps = 4 * self.dilation.radius_cells() + 8;
        let mut outside = false;
        for _ in 0..max_steps {
            let (c, r) = grid.cell_coords(q);
            if !self.dilation.is_dilated(c, r) {
                outside = true;
                break;
            }
            q = q + u * res;
        }
        if !outside {
            return None;
        }
        let dominant = libm::fmaxf(libm::fabsf(u.x), libm::fabsf(u.y));
        let q = q + u * (self.config.vertex_clearance_m / dominant);
        grid.cell_at(q).map(|_| q)
    }

    /// [`Planner::step`] on the occupancy grid alone (the only map this planner reads).
    pub fn step_grid(&mut self, grid: &OccupancyGrid, pose: &Pose2) -> Decision {
        if !self.initialised {
            return Decision::Hold;
        }
        let mut budget = Budget::new(self.config.step_budget);
        if self.search.stage != NM_IDLE {
            // The search reads the dilated map as it was when it began.
            if !grid.changes().is_empty() || grid.changes_overflowed() {
                self.search.missed_changes = true;
            }
        } else {
            let synced = self
                .dilation
                .update_within(grid, self.config.dilation_m, &mut budget);
            if !synced && self.phase == PHASE_SEEKING {
                return Decision::Hold;
            }
        }
        let robot = pose.position;
        match self.phase {
            PHASE_SEEKING => self.step_seeking(grid, robot, &mut budget),
            PHASE_RETURNING => self.step_returning(robot),
            PHASE_ARRIVED => Decision::Arrived,
            PHASE_BACK => Decision::BackAtStart,
            _ => Decision::Hold,
        }
    }

    fn begin_return(&mut self, robot: Point2) {
        self.impossible = true;
        self.phase = PHASE_RETURNING;
        self.trail_push(robot);
    }

    fn step_returning(&mut self, robot: Point2) -> Decision {
        while let Some(t) = self.trail_last() {
            if self.reached(robot, t) {
                self.trail_len -= 1;
            } else {
                return Decision::Drive {
                    target: t,
                    returning: true,
                };
            }
        }
        self.phase = PHASE_BACK;
        Decision::BackAtStart
    }

    fn step_seeking(
        &mut self,
        grid: &OccupancyGrid,
        robot: Point2,
        budget: &mut Budget,
    ) -> Decision {
        let d = if self.search.stage != NM_IDLE {
            // Resume the search, from the pose and pass it began with.
            let Some(found) = self.newmiddle_run(grid, budget) else {
                return Decision::Hold;
            };
            let (robot, pass) = (self.search.robot, self.search.pass);
            self.end_search();
            self.insert_vertices(found);
            match self.after_collision(robot) {
                Some(d) => d,
                None => self.search_loop(grid, robot, pass + 1, budget),
            }
        } else {
            if self.reached(robot, self.goal) {
                self.phase = PHASE_ARRIVED;
                return Decision::Arrived;
            }
            if !self.to_goal {
                if let Some(node) = self.tree.current() {
                    if self.reached(robot, node.position) {
                        // At an intermediate point: try the direct route to the goal first.
                        self.trail_push(robot);
                        self.to_goal = true;
                    }
                }
            }
            self.search_loop(grid, robot, 0, budget)
        };
        match d {
            // Decided on a map that changed while a search held it frozen: the route is checked
            // again on the current one (once the dilated map has caught up) before it is driven.
            Decision::Drive {
                returning: false, ..
            } if !self.dilation.is_synced() => Decision::Hold,
            d => d,
        }
    }

    /// The step loop from pass `first_pass` on: checks the route to the target and, while it is
    /// blocked, runs the main switch (starting a `newmiddle`, which may hold the step).
    fn search_loop(
        &mut self,
        grid: &OccupancyGrid,
        robot: Point2,
        first_pass: u32,
        budget: &mut Budget,
    ) -> Decision {
        // Every pass either returns or changes the tree, which can only change so often.
        let passes = 4 * (1u32 << DEPTH) + 4;
        for pass in first_pass..passes {
            let target = if self.to_goal {
                Some(self.goal)
            } else {
                self.tree
                    .current()
                    .filter(|n| n.has_position)
                    .map(|n| n.position)
            };
            let blocker = match target {
                Some(t) => match self.lane(grid, robot, t) {
                    None => {
                        return Decision::Drive {
                            target: t,
                            returning: false,
                        }
                    }
                    Some(cell) => Some(cell),
                },
                None => None,
            };
            match blocker {
                Some(cell) => {
                    if self.on_collision() {
                        self.newmiddle_start(robot, cell, pass);
                        let Some(found) = self.newmiddle_run(grid, budget) else {
                            // Thinking: stand still until a later step has finished it.
                            return Decision::Hold;
                        };
                        self.end_search();
                        self.insert_vertices(found);
                    }
                }
                None => {
                    // The pointer is on an empty slot: nothing to drive to from there.
                    self.tree.set_status(IMPOSSIBLE);
                    self.tree.remove();
                }
            }
            if let Some(d) = self.after_collision(robot) {
                return d;
            }
        }
        Decision::Hold
    }

    /// The end of a step-loop pass that changed the target: the driven path's corner, and the
    /// way back once the root is impossible.
    fn after_collision(&mut self, robot: Point2) -> Option<Decision> {
        if self.to_goal {
            self.to_goal = false;
        }
        // The robot turns here towards a new target: remember the corner of its path.
        if self.trail_last().is_none_or(|t| !self.reached(robot, t)) {
            self.trail_push(robot);
        }
        if self.tree.is_impossible() {
            self.begin_return(robot);
            return Some(self.step_returning(robot));
        }
        None
    }
}

/// For the deployed map sizes only (see the module docs).
impl<const DEPTH: usize> Planner for ThesisPlanner<DEPTH> {
    fn name(&self) -> &'static str {
        "thesis"
    }

    fn begin(&mut self, start: Point2, goal: Point2) {
        self.start = start;
        self.goal = goal;
        self.tree.reset(start);
        self.phase = PHASE_SEEKING;
        self.to_goal = false;
        self.impossible = false;
        self.trail_len = 0;
        self.newmiddle_calls = 0;
        self.search = Search::default();
        self.trail_push(start);
        // The grid may have been reset between missions: rebuild rather than trust the counters.
        self.dilation.invalidate();
    }

    fn step(&mut self, maps: &MapView<'_>, pose: &Pose2) -> Decision {
        self.step_grid(maps.grid, pose)
    }

    fn busy(&self) -> bool {
        self.is_busy()
    }

    fn impossible_declared(&self) -> bool {
        self.impossible
    }

    fn markers(&self, f: &mut dyn FnMut(Marker)) {
        self.tree.for_each(|_, _, n| {
            if n.has_position {
                let kind = if n.status == IMPOSSIBLE {
                    MarkerKind::DeadNode
                } else {
                    MarkerKind::TreeNode
                };
                f(Marker {
                    position: n.position,
                    kind,
                });
            }
        });
        if let Some(t) = self.target() {
            f(Marker {
                position: t,
                kind: MarkerKind::Waypoint,
            });
        }
    }
}

#[cfg(test)]
mod tests;
