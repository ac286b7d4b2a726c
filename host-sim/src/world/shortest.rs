//! Known-map route lengths: what a planner that knew the whole world could do.
//!
//! - [`shortest_path_m`]: the length of the shortest collision-free path from start to goal for
//!   the robot's **inscribed circle** — a disc of radius [`ROBOT_RADIUS_M`] (the youBot's half
//!   width, 0.19 m, plus a 2 cm margin). The world is sampled on a [`SHORTEST_CELL_M`] (2 cm)
//!   grid whose cells are free when their centre is at least that radius from every obstacle;
//!   Lazy Theta* (any-angle A*: legs between cells in line of sight over free cells) finds the
//!   route, so the figure is close to the any-angle optimum rather than the 8-connected one
//!   (which is up to 8 % longer). The disc is narrower than the
//!   0.58 x 0.38 m rectangle in every direction but one, so this is a **lower bound** on what
//!   the real robot can drive (it ignores that the rectangle must turn in corners), up to the
//!   grid's 2 cm sampling.
//! - [`footprint_route_exists`]: whether the rectangular footprint itself (plus a margin) can
//!   get from start to goal: a breadth-first search of its configuration space on a 5 cm
//!   lattice with four headings (0°, 45°, 90°, 135°; the rectangle is symmetric under 180°),
//!   every move checked with [`World::swept_collision`]. Conservative: a route that needs finer
//!   positions or headings is missed.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};
use std::f64::consts::PI;

use super::{Pose, World};

/// Radius of the inscribed-circle robot, metres: half the youBot's 0.38 m width plus 2 cm.
pub const ROBOT_RADIUS_M: f64 = 0.19 + 0.02;
/// Grid cell of [`shortest_path_m`], metres.
pub const SHORTEST_CELL_M: f64 = 0.02;
/// How far (m) start or goal may be moved to the nearest free cell (their distance is added).
const SNAP_M: f64 = 0.25;
/// Lattice step of [`footprint_route_exists`], metres.
const FOOTPRINT_STEP_M: f64 = 0.05;
/// Headings of [`footprint_route_exists`] over 180°.
const HEADINGS: usize = 4;

/// Free cells of the world for a disc of some radius on a square grid.
#[derive(Debug, Clone)]
pub struct DiscGrid {
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    free: Vec<bool>,
}

impl DiscGrid {
    /// Samples `world` on cells of `cell_m` metres; a cell is free when its centre is at least
    /// `radius_m` metres from every obstacle and the bounds.
    pub fn new(world: &World, cell_m: f64, radius_m: f64) -> Self {
        let b = world.bounds();
        let nx = ((b[2] - b[0]) / cell_m).floor().max(1.0) as usize;
        let ny = ((b[3] - b[1]) / cell_m).floor().max(1.0) as usize;
        let mut free = vec![false; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                let x = b[0] + (i as f64 + 0.5) * cell_m;
                let y = b[1] + (j as f64 + 0.5) * cell_m;
                free[j * nx + i] = world.point_clearance(x, y, radius_m) >= radius_m;
            }
        }
        Self {
            x0: b[0],
            y0: b[1],
            cell: cell_m,
            nx,
            ny,
            free,
        }
    }

    /// Cells across and up.
    pub fn dims(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// True if cell (i, j) is free (false outside the grid).
    pub fn is_free(&self, i: i64, j: i64) -> bool {
        i >= 0
            && j >= 0
            && (i as usize) < self.nx
            && (j as usize) < self.ny
            && self.free[j as usize * self.nx + i as usize]
    }

    fn cell_of(&self, x: f64, y: f64) -> (i64, i64) {
        (
            ((x - self.x0) / self.cell).floor() as i64,
            ((y - self.y0) / self.cell).floor() as i64,
        )
    }

    fn centre(&self, i: i64, j: i64) -> (f64, f64) {
        (
            self.x0 + (i as f64 + 0.5) * self.cell,
            self.y0 + (j as f64 + 0.5) * self.cell,
        )
    }

    /// The free cell nearest to (x, y) within `reach` metres, and its centre's distance.
    fn snap(&self, x: f64, y: f64, reach: f64) -> Option<((i64, i64), f64)> {
        let (ci, cj) = self.cell_of(x, y);
        let r = (reach / self.cell).ceil() as i64;
        let mut best: Option<((i64, i64), f64)> = None;
        for j in cj - r..=cj + r {
            for i in ci - r..=ci + r {
                if !self.is_free(i, j) {
                    continue;
                }
                let (px, py) = self.centre(i, j);
                let d = (px - x).hypot(py - y);
                if d <= reach && best.is_none_or(|(_, bd)| d < bd) {
                    best = Some(((i, j), d));
                }
            }
        }
        best
    }

    /// True if every cell the segment between two cell centres passes through (sampled at a
    /// quarter cell) is free.
    fn line_of_sight(&self, a: (i64, i64), b: (i64, i64)) -> bool {
        let (dx, dy) = ((b.0 - a.0) as f64, (b.1 - a.1) as f64);
        let n = (dx.abs().max(dy.abs()) * 4.0).ceil().max(1.0) as i64;
        (0..=n).all(|k| {
            let t = k as f64 / n as f64;
            let x = a.0 as f64 + 0.5 + t * dx;
            let y = a.1 as f64 + 0.5 + t * dy;
            self.is_free(x.floor() as i64, y.floor() as i64)
        })
    }

    /// Shortest route between two points (m) over free cells: Lazy Theta* (an A* over the
    /// 8-connected grid whose nodes may take any earlier node in sight as parent, so the route's
    /// legs run at any angle). Its polyline of points (m), start and goal included, or `None`.
    /// Start and goal may lie up to 0.25 m from the nearest free cell centre.
    pub fn route(&self, from: (f64, f64), to: (f64, f64)) -> Option<Vec<(f64, f64)>> {
        self.route_snapped(from, to, SNAP_M)
    }

    /// [`Self::route`], but the goal may lie only `goal_snap_m` metres from the nearest free cell
    /// centre (the start still 0.25 m).
    pub fn route_snapped(
        &self,
        from: (f64, f64),
        to: (f64, f64),
        goal_snap_m: f64,
    ) -> Option<Vec<(f64, f64)>> {
        let (s, _) = self.snap(from.0, from.1, SNAP_M)?;
        let (g, _) = self.snap(to.0, to.1, goal_snap_m)?;
        let cells = self.theta_star(s, g)?;
        let mut pts = vec![from];
        pts.extend(cells.iter().map(|&(i, j)| self.centre(i, j)));
        pts.push(to);
        Some(pts)
    }

    fn theta_star(&self, s: (i64, i64), g: (i64, i64)) -> Option<Vec<(i64, i64)>> {
        let nx = self.nx;
        let idx = |c: (i64, i64)| c.1 as usize * nx + c.0 as usize;
        let at = |k: usize| ((k % nx) as i64, (k / nx) as i64);
        let dist = |a: (i64, i64), b: (i64, i64)| ((a.0 - b.0) as f64).hypot((a.1 - b.1) as f64);
        const NEIGHBOURS: [(i64, i64); 8] = [
            (1, 0),
            (-1, 0),
            (0, 1),
            (0, -1),
            (1, 1),
            (1, -1),
            (-1, 1),
            (-1, -1),
        ];
        let mut cost = vec![f64::INFINITY; nx * self.ny];
        let mut parent = vec![u32::MAX; nx * self.ny];
        let mut closed = vec![false; nx * self.ny];
        let mut open = BinaryHeap::new();
        cost[idx(s)] = 0.0;
        parent[idx(s)] = idx(s) as u32;
        open.push(Open(dist(s, g), s));
        while let Some(Open(_, c)) = open.pop() {
            let ci = idx(c);
            if closed[ci] {
                continue;
            }
            closed[ci] = true;
            // Lazy: the parent was assumed in sight when c was queued; check it now.
            let p = at(parent[ci] as usize);
            if p != c && !self.line_of_sight(p, c) {
                let mut best = (f64::INFINITY, u32::MAX);
                for (di, dj) in NEIGHBOURS {
                    let n = (c.0 + di, c.1 + dj);
                    if self.is_free(n.0, n.1) && closed[idx(n)] && idx(n) != ci {
                        let v = cost[idx(n)] + dist(n, c);
                        if v < best.0 {
                            best = (v, idx(n) as u32);
                        }
                    }
                }
                cost[ci] = best.0;
                parent[ci] = best.1;
            }
            if c == g {
                let mut path = vec![g];
                let mut k = ci;
                while parent[k] as usize != k {
                    k = parent[k] as usize;
                    path.push(at(k));
                }
                path.reverse();
                return Some(path);
            }
            let p = at(parent[ci] as usize);
            for (di, dj) in NEIGHBOURS {
                let n = (c.0 + di, c.1 + dj);
                if !self.is_free(n.0, n.1) || closed[idx(n)] {
                    continue;
                }
                // No corner cutting between two blocked cells.
                if di != 0
                    && dj != 0
                    && !(self.is_free(c.0 + di, c.1) && self.is_free(c.0, c.1 + dj))
                {
                    continue;
                }
                let nd = cost[idx(p)] + dist(p, n);
                if nd < cost[idx(n)] {
                    cost[idx(n)] = nd;
                    parent[idx(n)] = idx(p) as u32;
                    open.push(Open(nd + dist(n, g), n));
                }
            }
        }
        None
    }
}

/// A* queue entry, ordered so the smallest f comes first.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Open(f64, (i64, i64));

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0)
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Length (m) of a polyline of points (m).
pub fn polyline_length_m(pts: &[(f64, f64)]) -> f64 {
    pts.windows(2)
        .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
        .sum()
}

/// The shortest collision-free path (m) from `start` to `goal` (m) for the inscribed-circle
/// robot (module docs: a lower bound for the real footprint); `None` if there is none. Start
/// and goal closer than the radius to an obstacle are moved to the nearest free cell within
/// 0.25 m (the move counts in the length).
pub fn shortest_path_m(world: &World, start: (f64, f64), goal: (f64, f64)) -> Option<f64> {
    let grid = DiscGrid::new(world, SHORTEST_CELL_M, ROBOT_RADIUS_M);
    grid.route(start, goal).map(|p| polyline_length_m(&p))
}

/// True if the inscribed-circle robot of [`shortest_path_m`] (same `grid`: a [`DiscGrid`] of
/// `world` with [`SHORTEST_CELL_M`] cells and [`ROBOT_RADIUS_M`], start snapped as there) can get
/// from `start` (m) to stand with its centre within `tolerance_m` metres (plus half a cell) of
/// `goal` (m) — the planner's arrival tolerance: a goal closer to an obstacle than the disc can
/// stand is not reachable, even if [`shortest_path_m`], which snaps it 0.25 m, finds a path.
/// False if `goal` lies outside the world's bounds or inside an obstacle.
pub fn goal_reachable(
    world: &World,
    grid: &DiscGrid,
    start: (f64, f64),
    goal: (f64, f64),
    tolerance_m: f64,
) -> bool {
    let [x0, y0, x1, y1] = world.bounds();
    let inside = (x0..=x1).contains(&goal.0) && (y0..=y1).contains(&goal.1);
    inside
        && !world.is_blocked(goal.0, goal.1)
        && grid
            .route_snapped(start, goal, tolerance_m + 0.5 * grid.cell)
            .is_some()
}

/// True if the youBot's rectangular footprint, grown by `margin_m` on every side, can move from
/// `start` to within 5 cm (in x and y) of `goal` (module docs).
pub fn footprint_route_exists(world: &World, start: Pose, goal: (f64, f64), margin_m: f64) -> bool {
    let hl = 0.29 + margin_m;
    let hw = 0.19 + margin_m;
    let step = FOOTPRINT_STEP_M;
    let b = world.bounds();
    let i0 = ((b[0] - start.x) / step).floor() as i64;
    let i1 = ((b[2] - start.x) / step).ceil() as i64;
    let j0 = ((b[1] - start.y) / step).floor() as i64;
    let j1 = ((b[3] - start.y) / step).ceil() as i64;
    let nx = (i1 - i0 + 1) as usize;
    let ny = (j1 - j0 + 1) as usize;
    let idx =
        |i: i64, j: i64, k: usize| ((j - j0) as usize * nx + (i - i0) as usize) * HEADINGS + k;
    let pose = |i: i64, j: i64, k: usize| Pose {
        x: start.x + i as f64 * step,
        y: start.y + j as f64 * step,
        theta: k as f64 * PI / HEADINGS as f64,
    };
    let k0 = (start.theta.rem_euclid(PI) / (PI / HEADINGS as f64)).round() as usize % HEADINGS;
    if world.swept_collision(start, pose(0, 0, k0), hl, hw) {
        return false;
    }
    let mut clearance = vec![f64::NAN; nx * ny * HEADINGS];
    let mut seen = vec![false; nx * ny * HEADINGS];
    let mut queue = VecDeque::new();
    seen[idx(0, 0, k0)] = true;
    queue.push_back((0i64, 0i64, k0));
    let radius = hl.hypot(hw);
    let turn_travel = radius * PI / HEADINGS as f64;
    while let Some((i, j, k)) = queue.pop_front() {
        let p = pose(i, j, k);
        if (p.x - goal.0).abs() <= step && (p.y - goal.1).abs() <= step {
            return true;
        }
        let c = {
            let slot = &mut clearance[idx(i, j, k)];
            if slot.is_nan() {
                *slot = world.footprint_clearance(p, hl, hw);
            }
            *slot
        };
        let moves = [
            (i + 1, j, k, step),
            (i - 1, j, k, step),
            (i, j + 1, k, step),
            (i, j - 1, k, step),
            (i, j, (k + 1) % HEADINGS, turn_travel),
            (i, j, (k + HEADINGS - 1) % HEADINGS, turn_travel),
        ];
        for (ni, nj, nk, travel) in moves {
            if ni < i0 || ni > i1 || nj < j0 || nj > j1 || seen[idx(ni, nj, nk)] {
                continue;
            }
            let q = pose(ni, nj, nk);
            let mut from = p;
            if nk != k {
                // Turn the short way (45°).
                let d = (q.theta - p.theta).rem_euclid(PI);
                from.theta = q.theta - if d > PI / 2.0 { d - PI } else { d };
            }
            if c > travel || !world.swept_collision(from, q, hl, hw) {
                seen[idx(ni, nj, nk)] = true;
                queue.push_back((ni, nj, nk));
            }
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{WorldFormat, WorldOptions};

    fn scene(text: &str) -> World {
        World::parse(text, WorldFormat::Scene, &WorldOptions::default()).unwrap()
    }

    #[test]
    fn empty_world_shortest_path_is_the_straight_line() {
        let w = scene("bounds = [-5.0, -5.0, 5.0, 5.0]\n");
        let d = shortest_path_m(&w, (-3.0, -3.0), (3.0, 2.0)).unwrap();
        let want = 6f64.hypot(5.0);
        assert!((d - want).abs() < 0.03, "{d} vs {want}");
    }

    #[test]
    fn shortest_path_goes_round_a_wall_at_the_inflated_distance() {
        // A wall x in [-5, 3] at y = 0, 0.1 m thick: round its east end at (3, 0).
        let w = scene(
            "bounds = [-5.0, -5.0, 5.0, 5.0]\n[[wall]]\npoints = [[-5.0, 0.0], [3.0, 0.0]]\nthickness = 0.1\n",
        );
        let d = shortest_path_m(&w, (0.0, -2.0), (0.0, 2.0)).unwrap();
        // Tangent legs to the 0.21 m circles round the wall end's corners (3, -0.05) and
        // (3, 0.05), two 60° arcs and the 0.1 m between them: 7.686 m; the 2 cm grid adds ~1 %.
        assert!(d > 7.68 && d < 7.686 * 1.02, "{d}");
        // A gap of 0.4 m < 2 * 0.21 m does not let the disc through.
        let w = scene(
            "bounds = [-5.0, -5.0, 5.0, 5.0]\n[[wall]]\npoints = [[-5.0, 0.0], [0.0, 0.0]]\nthickness = 0.1\n\
             [[wall]]\npoints = [[0.4, 0.0], [5.0, 0.0]]\nthickness = 0.1\n",
        );
        assert_eq!(shortest_path_m(&w, (0.0, -2.0), (0.0, 2.0)), None);
        assert!(!footprint_route_exists(
            &w,
            Pose {
                x: 0.0,
                y: -2.0,
                theta: 0.0
            },
            (0.0, 2.0),
            0.02
        ));
    }

    #[test]
    fn goal_reachable_needs_a_route_and_room_to_stand_inside_the_bounds() {
        // A 1 x 1 m box at (-2, 0), the east part of the world behind a wall with no gap.
        let w = scene(
            "bounds = [-5.0, -5.0, 5.0, 5.0]\n[[box]]\ncentre = [-2.0, 0.0]\nsize = [1.0, 1.0]\n\
             [[wall]]\npoints = [[2.0, -5.0], [2.0, 5.0]]\nthickness = 0.1\n",
        );
        let grid = DiscGrid::new(&w, SHORTEST_CELL_M, ROBOT_RADIUS_M);
        let start = (0.0, -3.0);
        let tol = 0.05;
        let ok = |g: (f64, f64)| goal_reachable(&w, &grid, start, g, tol);
        assert!(ok((-2.0, 2.0)));
        // Room to stand: the disc's centre 0.21 m from the box's north face (y = 0.5) is within
        // the tolerance of a goal 0.18 m from it, not of one 0.10 m from it, though
        // shortest_path_m snaps both.
        assert!(ok((-2.0, 0.68)));
        assert!(!ok((-2.0, 0.60)));
        assert!(shortest_path_m(&w, start, (-2.0, 0.60)).is_some());
        // Inside the box, and outside the bounds, even within the 0.25 m snap of free cells.
        assert!(!ok((-2.0, 0.49)));
        assert!(!ok((-5.01, 0.0)));
        assert!(shortest_path_m(&w, start, (-5.01, 0.0)).is_some());
        // Behind the wall.
        assert!(!ok((3.5, 0.0)));
        // Agrees with shortest_path_m for goals with room around them.
        for g in [(-2.0, 2.0), (3.5, 0.0), (1.0, 4.0)] {
            assert_eq!(ok(g), shortest_path_m(&w, start, g).is_some(), "{g:?}");
        }
    }

    #[test]
    fn footprint_route_needs_room_for_the_rectangle() {
        // A 0.5 m door: the 0.38 m wide robot (+2 cm margin a side) passes square-on.
        let door = |gap: f64| {
            scene(&format!(
                "bounds = [-3.0, -3.0, 3.0, 3.0]\n[[wall]]\npoints = [[-3.0, 0.0], [0.0, 0.0]]\nthickness = 0.1\n\
                 [[wall]]\npoints = [[{gap}, 0.0], [3.0, 0.0]]\nthickness = 0.1\n"
            ))
        };
        let start = Pose {
            x: 0.25,
            y: -1.5,
            theta: PI / 2.0,
        };
        assert!(footprint_route_exists(
            &door(0.55),
            start,
            (0.25, 1.5),
            0.02
        ));
        assert!(!footprint_route_exists(&door(0.4), start, (0.2, 1.5), 0.02));
    }
}
