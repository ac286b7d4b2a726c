//! Coarse clearance grid: for each planning cell, the exact distance from its centre to the nearest
//! occupied fine cell, up to a cap.
//!
//! A planning cell covers `K` x `K` fine cells (`K` = [`CELL_FACTOR`]). It keeps a bit mask of which of
//! its fine cells are occupied and its clearance. Both are kept from the fine grid's change log: a
//! newly occupied fine cell lowers the clearance of the planning cells within the cap around it (a
//! `min`, so the cost is bounded per change and never a whole-grid pass); a cell that became free
//! makes the planning cells whose clearance it may have set recompute from their neighbours' masks.
//!
//! Unknown space has no occupied cells, so it counts as free: the default planner's optimism.

use super::grid::{CellChange, OccupancyGrid};
use crate::geometry::Point2;

/// Fine cells per planning cell edge.
pub const CELL_FACTOR: usize = 4;

/// Clearance of cells with no obstacle within reach, and the cap of every stored distance, metres.
pub const MAX_CLEARANCE_M: f32 = 0.6;

/// Clearance grid of `W` x `H` planning cells (default 251 x 251: a 1001-cell grid / 4, rounded up).
///
/// About `6·W·H` bytes (380 kB by default). All-zero bytes are a valid value that
/// [`ClearanceGrid::reset`] turns into an empty grid.
pub struct ClearanceGrid<const W: usize = 251, const H: usize = 251> {
    masks: [[u16; W]; H],
    /// Clearance in fine-cell units × 16 (fixed point), capped.
    dist: [[u16; W]; H],
    fine_res_m: f32,
    /// World position of the centre of fine cell (0, 0), metres.
    fine_origin: Point2,
    cap: u16,
}

const FIX: f32 = 16.0;

impl<const W: usize, const H: usize> ClearanceGrid<W, H> {
    /// An empty grid (all cells at the cap). Large: prefer [`Self::reset`] on existing storage.
    pub fn new() -> Self {
        let mut g = Self {
            masks: [[0; W]; H],
            dist: [[0; W]; H],
            fine_res_m: 0.01,
            fine_origin: Point2::new(0.0, 0.0),
            cap: 0,
        };
        g.fill_cap(0.01);
        g
    }

    /// Clears the grid and aligns it with `grid` (which must fit: `W·K ≥ GW`, `H·K ≥ GH`), then
    /// adds every obstacle `grid` already holds.
    pub fn reset<const GW: usize, const GH: usize>(&mut self, grid: &OccupancyGrid<GW, GH>) {
        debug_assert!(W * CELL_FACTOR >= GW && H * CELL_FACTOR >= GH);
        let res = grid.resolution_m();
        self.fine_res_m = res;
        self.fine_origin = grid.cell_centre(super::Cell::new(0, 0));
        for row in self.masks.iter_mut() {
            row.fill(0);
        }
        self.fill_cap(res);
        for cell in grid.occupied_cells() {
            self.add(cell.col as i32, cell.row as i32);
        }
    }

    fn fill_cap(&mut self, res: f32) {
        let cap = (MAX_CLEARANCE_M / res * FIX).min(u16::MAX as f32) as u16;
        self.cap = cap;
        for row in self.dist.iter_mut() {
            row.fill(cap);
        }
    }

    /// Brings the grid up to date with the fine grid's change log (or rebuilds if it overflowed).
    pub fn apply_changes<const GW: usize, const GH: usize>(
        &mut self,
        grid: &OccupancyGrid<GW, GH>,
    ) {
        if grid.changes_overflowed() || grid.resolution_m() != self.fine_res_m {
            self.reset(grid);
            return;
        }
        let mut any_removed = false;
        for &CellChange { cell, occupied } in grid.changes() {
            if occupied {
                self.add(cell.col as i32, cell.row as i32);
            } else {
                self.clear_mask_bit(cell.col as i32, cell.row as i32);
                any_removed = true;
            }
        }
        if any_removed {
            for &CellChange { cell, occupied } in grid.changes() {
                if !occupied {
                    self.recompute_around(cell.col as i32, cell.row as i32);
                }
            }
        }
    }

    /// Planning cell edge, metres.
    pub fn cell_size_m(&self) -> f32 {
        self.fine_res_m * CELL_FACTOR as f32
    }

    /// Width and height in planning cells.
    pub const fn dims(&self) -> (usize, usize) {
        (W, H)
    }

    /// Planning cell containing world point `p`, or `None` off the grid.
    pub fn cell_at(&self, p: Point2) -> Option<(usize, usize)> {
        let fx = libm::floorf((p.x - self.fine_origin.x) / self.fine_res_m + 0.5) as i32;
        let fy = libm::floorf((self.fine_origin.y - p.y) / self.fine_res_m + 0.5) as i32;
        if fx < 0 || fy < 0 {
            return None;
        }
        let (c, r) = (fx as usize / CELL_FACTOR, fy as usize / CELL_FACTOR);
        (c < W && r < H).then_some((c, r))
    }

    /// World position of the centre of planning cell (`col`, `row`), metres.
    pub fn cell_centre(&self, col: usize, row: usize) -> Point2 {
        let half = (CELL_FACTOR as f32 - 1.0) / 2.0;
        Point2::new(
            self.fine_origin.x + (col as f32 * CELL_FACTOR as f32 + half) * self.fine_res_m,
            self.fine_origin.y - (row as f32 * CELL_FACTOR as f32 + half) * self.fine_res_m,
        )
    }

    /// Clearance of planning cell (`col`, `row`), metres, capped at [`MAX_CLEARANCE_M`]; 0 off the grid.
    pub fn clearance(&self, col: usize, row: usize) -> f32 {
        self.dist
            .get(row)
            .and_then(|r| r.get(col))
            .map_or(0.0, |&d| d as f32 / FIX * self.fine_res_m)
    }

    /// Clearance at world point `p` (its planning cell's), metres; 0 off the grid.
    pub fn clearance_at(&self, p: Point2) -> f32 {
        self.cell_at(p).map_or(0.0, |(c, r)| self.clearance(c, r))
    }

    /// Smallest clearance along the segment `a`→`b` (sampled every half planning cell), metres.
    /// Off the grid the clearance is 0, so a segment leaving it answers 0 at once: the work is
    /// bounded by the grid's size, never by the segment's length.
    pub fn segment_clearance(&self, a: Point2, b: Point2) -> f32 {
        if self.cell_at(a).is_none() || self.cell_at(b).is_none() {
            return 0.0;
        }
        let len = a.distance(b);
        let step = self.cell_size_m() * 0.5;
        let n = (len / step) as usize + 1;
        let mut min = f32::MAX;
        for i in 0..=n {
            let t = i as f32 / n as f32;
            min = min.min(self.clearance_at(a + (b - a) * t));
        }
        min
    }

    /// Distance from world point `p` to the nearest occupied fine cell's centre, metres, up to
    /// `cap_m` (returned when none is nearer): exact, where [`Self::clearance_at`] answers for
    /// `p`'s planning cell's centre. Off the grid: 0.
    pub fn point_clearance(&self, p: Point2, cap_m: f32) -> f32 {
        if self.cell_at(p).is_none() {
            return 0.0;
        }
        let mut best = cap_m * cap_m;
        self.for_each_obstacle_near(p, cap_m, |q| {
            let d2 = (q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y);
            if d2 < best {
                best = d2;
            }
        });
        libm::sqrtf(best)
    }

    /// Calls `f` with the world position (metres) of every occupied fine cell whose planning cell
    /// lies within `radius_m` of `centre` (a square window; the caller filters by distance). Cheap:
    /// empty planning cells are skipped by their mask.
    pub fn for_each_obstacle_near(&self, centre: Point2, radius_m: f32, mut f: impl FnMut(Point2)) {
        let fx = libm::floorf((centre.x - self.fine_origin.x) / self.fine_res_m + 0.5) as i32;
        let fy = libm::floorf((self.fine_origin.y - centre.y) / self.fine_res_m + 0.5) as i32;
        let (c, r) = (
            fx.div_euclid(CELL_FACTOR as i32),
            fy.div_euclid(CELL_FACTOR as i32),
        );
        let k = (radius_m / self.cell_size_m()) as i32 + 1;
        let (origin, res) = (self.fine_origin, self.fine_res_m);
        self.for_each_occupied_fine_cell(c, r, k, |fc, fr| {
            f(Point2::new(
                origin.x + fc as f32 * res,
                origin.y - fr as f32 * res,
            ))
        });
    }

    /// Calls `f` with the fine-grid coordinates of every occupied fine cell in the planning cells
    /// within `k` cells (a square) of planning cell (`c`, `r`), skipping empty masks.
    fn for_each_occupied_fine_cell(&self, c: i32, r: i32, k: i32, mut f: impl FnMut(i32, i32)) {
        for pr in (r - k).max(0)..=(r + k).min(H as i32 - 1) {
            for pc in (c - k).max(0)..=(c + k).min(W as i32 - 1) {
                let m = self.masks[pr as usize][pc as usize];
                if m == 0 {
                    continue;
                }
                for bit in 0..(CELL_FACTOR * CELL_FACTOR) as i32 {
                    if m & (1 << bit) != 0 {
                        f(
                            pc * CELL_FACTOR as i32 + bit % CELL_FACTOR as i32,
                            pr * CELL_FACTOR as i32 + bit / CELL_FACTOR as i32,
                        );
                    }
                }
            }
        }
    }

    /// Edge length of the fine cells the masks record, metres.
    pub fn fine_resolution_m(&self) -> f32 {
        self.fine_res_m
    }

    fn add(&mut self, fc: i32, fr: i32) {
        let (c, r) = (fc / CELL_FACTOR as i32, fr / CELL_FACTOR as i32);
        if let Some(m) = self
            .masks
            .get_mut(r as usize)
            .and_then(|row| row.get_mut(c as usize))
        {
            *m |= 1 << ((fr % CELL_FACTOR as i32) * CELL_FACTOR as i32 + fc % CELL_FACTOR as i32);
        }
        let reach = self.reach_cells();
        let (r0, r1) = ((r - reach).max(0), (r + reach).min(H as i32 - 1));
        let (c0, c1) = ((c - reach).max(0), (c + reach).min(W as i32 - 1));
        let half = (CELL_FACTOR as f32 - 1.0) / 2.0;
        for pr in r0..=r1 {
            let dy = (pr * CELL_FACTOR as i32) as f32 + half - fr as f32;
            let Some(row) = self.dist.get_mut(pr as usize) else {
                continue;
            };
            for pc in c0..=c1 {
                let dx = (pc * CELL_FACTOR as i32) as f32 + half - fc as f32;
                let d = fixed_clearance(dx, dy);
                if let Some(v) = row.get_mut(pc as usize) {
                    if d < *v {
                        *v = d;
                    }
                }
            }
        }
    }

    fn clear_mask_bit(&mut self, fc: i32, fr: i32) {
        let (c, r) = (fc / CELL_FACTOR as i32, fr / CELL_FACTOR as i32);
        if let Some(m) = self
            .masks
            .get_mut(r as usize)
            .and_then(|row| row.get_mut(c as usize))
        {
            *m &=
                !(1 << ((fr % CELL_FACTOR as i32) * CELL_FACTOR as i32 + fc % CELL_FACTOR as i32));
        }
    }

    /// Recomputes the clearance of the planning cells within reach of fine cell (fc, fr) whose
    /// clearance that cell may have set: those whose stored value equals their distance to it.
    /// Every other cell's nearest obstacle is elsewhere and still there.
    fn recompute_around(&mut self, fc: i32, fr: i32) {
        let (c, r) = (fc / CELL_FACTOR as i32, fr / CELL_FACTOR as i32);
        let reach = self.reach_cells();
        let half = (CELL_FACTOR as f32 - 1.0) / 2.0;
        for pr in (r - reach).max(0)..=(r + reach).min(H as i32 - 1) {
            let dy = (pr * CELL_FACTOR as i32) as f32 + half - fr as f32;
            for pc in (c - reach).max(0)..=(c + reach).min(W as i32 - 1) {
                let dx = (pc * CELL_FACTOR as i32) as f32 + half - fc as f32;
                let via_removed = fixed_clearance(dx, dy);
                let stored = self.dist[pr as usize][pc as usize];
                if stored < via_removed || stored >= self.cap {
                    continue;
                }
                let d = self.compute(pc, pr, reach);
                self.dist[pr as usize][pc as usize] = d;
            }
        }
    }

    fn compute(&self, pc: i32, pr: i32, reach: i32) -> u16 {
        let half = (CELL_FACTOR as f32 - 1.0) / 2.0;
        let (cx, cy) = (
            (pc * CELL_FACTOR as i32) as f32 + half,
            (pr * CELL_FACTOR as i32) as f32 + half,
        );
        let mut best = self.cap;
        self.for_each_occupied_fine_cell(pc, pr, reach, |fx, fy| {
            best = best.min(fixed_clearance(cx - fx as f32, cy - fy as f32));
        });
        best
    }

    fn reach_cells(&self) -> i32 {
        (self.cap as f32 / FIX / CELL_FACTOR as f32) as i32 + 1
    }
}

impl<const W: usize, const H: usize> Default for ClearanceGrid<W, H> {
    fn default() -> Self {
        Self::new()
    }
}

/// Distance from a point to the nearest point of a fine cell whose centre is (dx, dy) fine cells
/// away, in fixed point: the centre distance less half a cell's diagonal, so the figure never
/// overstates the room there is.
fn fixed_clearance(dx: f32, dy: f32) -> u16 {
    let d = libm::sqrtf(dx * dx + dy * dy) - core::f32::consts::FRAC_1_SQRT_2;
    (d.max(0.0) * FIX) as u16
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose2;
    use crate::geometry::ScanRay;
    use crate::map::GridGeometry;

    type Fine = OccupancyGrid<201, 201>;
    type Coarse = ClearanceGrid<51, 51>;

    fn scan_wall(grid: &mut Fine) {
        // A wall 1 m east of the sensor, seen by a fan of rays.
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let rays = (-20..=20).map(|i| {
            let b = i as f32 * 0.02;
            ScanRay {
                beam: 0,
                bearing_rad: b,
                range_m: Some(1.0 / libm::cosf(b)),
            }
        });
        grid.integrate_scan(&pose, crate::geometry::consecutive_beams(rays), 4.0);
    }

    #[test]
    fn clearance_matches_brute_force_and_updates_incrementally() {
        let mut grid = Box::new(Fine::new(GridGeometry::default()));
        let mut cl = Box::new(Coarse::new());
        cl.reset(&grid);
        scan_wall(&mut grid);
        cl.apply_changes(&grid);
        let occupied: Vec<Point2> = grid.occupied_cells().map(|c| grid.cell_centre(c)).collect();
        assert!(!occupied.is_empty());
        let mut checked = 0;
        for r in 0..51 {
            for c in 0..51 {
                let p = cl.cell_centre(c, r);
                let brute = occupied
                    .iter()
                    .map(|o| o.distance(p) - 0.01 * core::f32::consts::FRAC_1_SQRT_2)
                    .fold(MAX_CLEARANCE_M, f32::min)
                    .max(0.0);
                let got = cl.clearance(c, r);
                assert!(
                    (got - brute).abs() < 0.002,
                    "cell {c},{r}: {got} vs {brute}"
                );
                checked += 1;
            }
        }
        assert_eq!(checked, 51 * 51);
        // The robot's position is 1 m from the wall.
        assert!(cl.clearance_at(Point2::new(0.0, 0.0)) >= MAX_CLEARANCE_M - 1e-3);
        assert!(cl.clearance_at(Point2::new(0.8, 0.0)) < 0.21);
    }

    #[test]
    fn removed_obstacles_raise_clearance_again() {
        let mut grid = Box::new(Fine::new(GridGeometry::default()));
        let mut cl = Box::new(Coarse::new());
        cl.reset(&grid);
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let one = [ScanRay {
            beam: 0,
            bearing_rad: 0.0,
            range_m: Some(0.5),
        }];
        grid.integrate_scan(&pose, one.into_iter(), 4.0);
        cl.apply_changes(&grid);
        grid.clear_changes();
        assert!(cl.clearance_at(Point2::new(0.5, 0.0)) < 0.02);
        // The same beam twice: each scan, one of the pair marks free cells.
        let beam = ScanRay {
            beam: 0,
            bearing_rad: 0.0,
            range_m: Some(1.5),
        };
        let through = [beam, beam];
        for _ in 0..10 {
            grid.integrate_scan(
                &pose,
                crate::geometry::consecutive_beams(through.into_iter()),
                4.0,
            );
            cl.apply_changes(&grid);
            grid.clear_changes();
        }
        assert!(cl.clearance_at(Point2::new(0.5, 0.0)) > 0.5);
        assert!(cl.clearance_at(Point2::new(1.5, 0.0)) < 0.02);
    }
}
