//! A* over the clearance grid's planning cells, 8-connected, with a cost that prefers clearance.
//!
//! A cell is passable when its clearance is at least the pass radius (half the body's width plus
//! margin): the robot centre may be there with its long axis along the direction of travel. Step
//! cost is the step's length times `1 + w·((r_pref − d)/(r_pref − r_pass))²` for clearance
//! `d < r_pref`, so routes keep away from obstacles when that costs little length.

use crate::map::ClearanceGrid;
use core::task::Poll;
use heapless::binary_heap::{BinaryHeap, Min};

/// Capacity of the open list. Lazy deletion can push a cell more than once; past this the search
/// reports [`SearchError::OpenListFull`] rather than a false "no route".
pub const OPEN_CAPACITY: usize = 1 << 17;

/// Why a search found no route.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SearchError {
    /// Every cell reachable from the start was searched: no route exists in this map.
    NoRoute,
    /// The start or goal lies off the grid.
    OffGrid,
    /// The open list overflowed; the search is inconclusive.
    OpenListFull,
    /// More discs to avoid than a search holds ([`MAX_AVOID`]).
    TooManyAvoided,
}

impl core::fmt::Display for SearchError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            SearchError::NoRoute => "no route exists in the map",
            SearchError::OffGrid => "the start or goal lies off the grid",
            SearchError::OpenListFull => "the search's open list overflowed",
            SearchError::TooManyAvoided => "more spots to avoid than a search holds",
        })
    }
}

impl core::error::Error for SearchError {}

/// Cost parameters of a search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchCost {
    /// Smallest clearance a passable cell has, metres.
    pub pass_radius_m: f32,
    /// Clearance from which no penalty applies, metres.
    pub preferred_radius_m: f32,
    /// Penalty weight `w` (dimensionless).
    pub weight: f32,
    /// Around the start, within this distance, cells need only the start's own clearance, so a
    /// robot that ended up closer to an obstacle than the pass radius can still leave, metres.
    pub escape_radius_m: f32,
}

const UNSEEN: f32 = f32::INFINITY;
const NO_PARENT: u8 = 0xFF;
/// The search's moves: column and row steps to the 8 neighbours and their lengths in cells.
pub const NEIGHBOURS: [(i32, i32, f32); 8] = [
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 1, core::f32::consts::SQRT_2),
    (1, -1, core::f32::consts::SQRT_2),
    (-1, 1, core::f32::consts::SQRT_2),
    (-1, -1, core::f32::consts::SQRT_2),
];

/// Most discs a search avoids ([`AStar::begin`]'s `avoid`; more are refused).
pub const MAX_AVOID: usize = 16;

/// What a search is looking for, fixed when it begins.
#[derive(Debug, Clone)]
struct Job {
    start: (usize, usize),
    goal: (usize, usize),
    cost: SearchCost,
    avoid: heapless::Vec<((usize, usize), f32), MAX_AVOID>,
    /// Escape disc radius, planning cells.
    escape_cells: f32,
    /// Clearance of the start cell when the search began, metres.
    start_clearance: f32,
}

impl Job {
    fn avoided(&self, c: usize, r: usize) -> bool {
        self.avoid.iter().any(|&((ac, ar), radius_cells)| {
            let (dc, dr) = (c as f32 - ac as f32, r as f32 - ar as f32);
            dc * dc + dr * dr <= radius_cells * radius_cells
        })
    }

    fn passable<const W: usize, const H: usize>(
        &self,
        grid: &ClearanceGrid<W, H>,
        c: usize,
        r: usize,
    ) -> bool {
        if self.avoided(c, r) {
            return false;
        }
        let d = grid.clearance(c, r);
        if d >= self.cost.pass_radius_m {
            return true;
        }
        let (dc, dr) = (
            c as f32 - self.start.0 as f32,
            r as f32 - self.start.1 as f32,
        );
        dc * dc + dr * dr <= self.escape_cells * self.escape_cells
            && d >= self.start_clearance * 0.9
    }

    fn heuristic(&self, c: usize, r: usize) -> f32 {
        let dx = (c as f32 - self.goal.0 as f32).abs();
        let dy = (r as f32 - self.goal.1 as f32).abs();
        dx.max(dy) + (core::f32::consts::SQRT_2 - 1.0) * dx.min(dy)
    }
}

/// Search state for a `W` x `H` clearance grid: g-costs, parents, the open list and the search
/// under way (about `5·W·H + 8·OPEN_CAPACITY` bytes). All-zero bytes are a valid, idle value.
///
/// A search is begun ([`Self::begin`]) and then run ([`Self::resume`]) with a budget of expanded
/// cells, again until it answers: at once with an unlimited budget, or in slices so that no call
/// takes long however much of the grid a search has to flood. The grid is read
/// afresh in every slice: a slice after the map changed searches the new map from where the
/// search had got to.
pub struct AStar<const W: usize, const H: usize> {
    g: [[f32; W]; H],
    parent: [[u8; W]; H],
    open: BinaryHeap<(u32, u32), Min, OPEN_CAPACITY>,
    job: Option<Job>,
    /// Number of cells expanded by the last (or current) search so far.
    pub expanded: u32,
}

impl<const W: usize, const H: usize> AStar<W, H> {
    /// Idle search state.
    pub fn new() -> Self {
        Self {
            g: [[UNSEEN; W]; H],
            parent: [[NO_PARENT; W]; H],
            open: BinaryHeap::new(),
            job: None,
            expanded: 0,
        }
    }

    /// Starts a search from `start` to `goal` (planning cells `(col, row)`), avoiding the discs in
    /// `avoid` (centre cell, radius in cells), forgetting any other, without expanding a cell yet
    /// ([`Self::resume`] does the work). Fails at once for a start or goal off the grid, or more
    /// than [`MAX_AVOID`] discs to avoid (refused rather than some of them ignored).
    pub fn begin(
        &mut self,
        grid: &ClearanceGrid<W, H>,
        start: (usize, usize),
        goal: (usize, usize),
        cost: &SearchCost,
        avoid: &[((usize, usize), f32)],
    ) -> Result<(), SearchError> {
        self.job = None;
        self.open.clear();
        self.expanded = 0;
        if start.0 >= W || start.1 >= H || goal.0 >= W || goal.1 >= H {
            return Err(SearchError::OffGrid);
        }
        let avoid = heapless::Vec::from_slice(avoid).map_err(|()| SearchError::TooManyAvoided)?;
        for row in self.g.iter_mut() {
            row.fill(UNSEEN);
        }
        let job = Job {
            start,
            goal,
            cost: *cost,
            avoid,
            escape_cells: cost.escape_radius_m / grid.cell_size_m(),
            start_clearance: grid.clearance(start.0, start.1),
        };
        self.g[start.1][start.0] = 0.0;
        self.parent[start.1][start.0] = NO_PARENT;
        self.open
            .push((
                job.heuristic(start.0, start.1).to_bits(),
                (start.1 * W + start.0) as u32,
            ))
            .map_err(|_| SearchError::OpenListFull)?;
        self.job = Some(job);
        Ok(())
    }

    /// Goes on with the search under way for at most `budget` expanded cells. `Pending` if that
    /// was not enough; otherwise its answer, and the search is over: `Ok` with the cells of the
    /// route, start first, written into `path` (a route longer than `path` holds keeps its first
    /// cells and the goal is dropped from it: the caller re-plans on the way), or why there is
    /// none. Without a search under way: `NoRoute`.
    pub fn resume<const N: usize>(
        &mut self,
        grid: &ClearanceGrid<W, H>,
        budget: u32,
        path: &mut heapless::Vec<(u16, u16), N>,
    ) -> Poll<Result<(), SearchError>> {
        let Some(job) = self.job.take() else {
            return Poll::Ready(Err(SearchError::NoRoute));
        };
        let answer = self.expand(grid, &job, budget, path);
        if answer.is_pending() {
            self.job = Some(job);
        }
        answer
    }

    fn expand<const N: usize>(
        &mut self,
        grid: &ClearanceGrid<W, H>,
        job: &Job,
        budget: u32,
        path: &mut heapless::Vec<(u16, u16), N>,
    ) -> Poll<Result<(), SearchError>> {
        // A goal the robot cannot stand on is never matched, but the search still floods every
        // cell reachable from the start, so the caller can pick the nearest one instead.
        let goal_ok = job.passable(grid, job.goal.0, job.goal.1);
        let idx = |c: usize, r: usize| (r * W + c) as u32;
        let span = (job.cost.preferred_radius_m - job.cost.pass_radius_m).max(1e-3);
        let mut spent = 0u32;
        while let Some(&(f_bits, i)) = self.open.peek() {
            let (c, r) = (i as usize % W, i as usize / W);
            let g = self.g[r][c];
            // Stale entry: a cheaper one for this cell was already expanded.
            if f32::from_bits(f_bits) > g + job.heuristic(c, r) + 1e-3 {
                self.open.pop();
                continue;
            }
            if spent >= budget {
                return Poll::Pending;
            }
            self.open.pop();
            spent += 1;
            self.expanded += 1;
            if goal_ok && (c, r) == job.goal {
                path.clear();
                self.trace(job.goal, path);
                return Poll::Ready(Ok(()));
            }
            for (k, &(dc, dr, len)) in NEIGHBOURS.iter().enumerate() {
                let (nc, nr) = (c as i32 + dc, r as i32 + dr);
                if nc < 0 || nr < 0 || nc as usize >= W || nr as usize >= H {
                    continue;
                }
                let (nc, nr) = (nc as usize, nr as usize);
                if !job.passable(grid, nc, nr) {
                    continue;
                }
                // No corner cutting: a diagonal step needs both side cells passable.
                if dc != 0 && dr != 0 && (!job.passable(grid, nc, r) || !job.passable(grid, c, nr))
                {
                    continue;
                }
                let d = grid.clearance(nc, nr);
                let shortfall = ((job.cost.preferred_radius_m - d) / span).max(0.0);
                let step = len * (1.0 + job.cost.weight * shortfall * shortfall);
                let ng = g + step;
                if ng < self.g[nr][nc] {
                    self.g[nr][nc] = ng;
                    self.parent[nr][nc] = k as u8;
                    if self
                        .open
                        .push(((ng + job.heuristic(nc, nr)).to_bits(), idx(nc, nr)))
                        .is_err()
                    {
                        return Poll::Ready(Err(SearchError::OpenListFull));
                    }
                }
            }
        }
        Poll::Ready(Err(SearchError::NoRoute))
    }

    /// After a search that found no route: the cell reached by it that lies nearest to `target`
    /// within `radius_cells`, if any.
    pub fn nearest_reached(
        &self,
        target: (usize, usize),
        radius_cells: f32,
    ) -> Option<(usize, usize)> {
        let k = radius_cells as i32 + 1;
        let (tc, tr) = (target.0 as i32, target.1 as i32);
        let mut best: Option<((usize, usize), i32)> = None;
        for r in (tr - k).max(0)..=(tr + k).min(H as i32 - 1) {
            for c in (tc - k).max(0)..=(tc + k).min(W as i32 - 1) {
                let d2 = (c - tc) * (c - tc) + (r - tr) * (r - tr);
                if (d2 as f32) > radius_cells * radius_cells
                    || !self.g[r as usize][c as usize].is_finite()
                {
                    continue;
                }
                if best.is_none_or(|(_, b)| d2 < b) {
                    best = Some(((c as usize, r as usize), d2));
                }
            }
        }
        best.map(|(cell, _)| cell)
    }

    /// The route the last search found to `cell` (one it reached), start first.
    pub fn route_to<const N: usize>(
        &self,
        cell: (usize, usize),
        path: &mut heapless::Vec<(u16, u16), N>,
    ) {
        path.clear();
        self.trace(cell, path);
    }

    fn trace<const N: usize>(&self, goal: (usize, usize), path: &mut heapless::Vec<(u16, u16), N>) {
        // Walk back from the goal, then reverse; a route longer than `path` keeps its start end.
        let mut len = 0usize;
        self.walk_back(goal, |_| len += 1);
        let skip = len.saturating_sub(N);
        let mut k = 0usize;
        self.walk_back(goal, |(c, r)| {
            if k >= skip {
                let _ = path.push((c as u16, r as u16));
            }
            k += 1;
        });
        path.reverse();
    }

    /// Calls `f` with each cell from `goal` back along the parents to the start (at most `W·H`
    /// cells, so a corrupted parent chain cannot loop forever).
    fn walk_back(&self, goal: (usize, usize), mut f: impl FnMut((usize, usize))) {
        let (mut c, mut r) = goal;
        for _ in 0..W * H {
            f((c, r));
            let p = self.parent[r][c];
            if p == NO_PARENT {
                return;
            }
            let (dc, dr, _) = NEIGHBOURS[p as usize];
            c = (c as i32 - dc) as usize;
            r = (r as i32 - dr) as usize;
        }
    }
}

impl<const W: usize, const H: usize> Default for AStar<W, H> {
    fn default() -> Self {
        Self::new()
    }
}
