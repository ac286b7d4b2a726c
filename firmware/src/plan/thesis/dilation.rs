//! The thesis's dilated map (4.2.3, `bwmorph(maps,'dilate',35)`), kept incrementally.
//!
//! MATLAB's `dilate` uses a 3x3 square mask, so 35 passes grow every occupied cell into a square of
//! half-side 35 cells (0.35 m at 1 cm). We keep that square shape (not a disc), with the half-side in
//! cells computed from the grid's run-time resolution: `round(dilation_m / resolution_m)`.
//!
//! Each cell holds a counter of the occupied grid cells within that square around it; a cell is
//! dilated-occupied when its counter is non-zero. A change in the grid's change log adds or removes
//! one from the `(2R+1)²` counters around it, so the map follows the grid's hit/miss evidence both
//! ways. When the log overflowed (or our count of occupied cells disagrees with the grid's), the
//! counters are rebuilt from the whole grid with a separable box sum.
//!
//! A rebuild touches every cell twice, so it runs in slices ([`Dilation::update_within`]): a row of
//! the horizontal pass or a column of the vertical pass at a time, within a work budget. Grid
//! changes that arrive while it runs are folded into the part already built (a horizontal sum of
//! a done row, or the final counts of a done column), so the finished counters equal a rebuild
//! from the grid as it is then.
//!
//! All-zero bytes are a valid state: "not synced", which forces a rebuild on the next update.

use super::budget::Budget;
use crate::map::{Cell, OccupancyGrid};

/// Width of the planner's grid in cells (the default [`OccupancyGrid`], 1001).
pub const GRID_W: usize = OccupancyGrid::<1001, 1001>::WIDTH;
/// Height of the planner's grid in cells (the default [`OccupancyGrid`], 1001).
pub const GRID_H: usize = OccupancyGrid::<1001, 1001>::HEIGHT;
/// Largest dilation half-side, cells: `(2R+1)²` must fit the `u16` counters.
pub const MAX_RADIUS_CELLS: usize = 127;

/// Rebuild stage: none running.
const REBUILD_NONE: u8 = 0;
/// Rebuild stage: horizontal box sums, row by row.
const REBUILD_ROWS: u8 = 1;
/// Rebuild stage: vertical box sums, column by column.
const REBUILD_COLS: u8 = 2;

/// Per-cell counters of occupied cells within the dilation square (about 2 MB).
pub struct Dilation {
    counts: [u16; GRID_W * GRID_H],
    radius: u16,
    occupied: u32,
    synced: bool,
    /// Stage of a rebuild in progress (`REBUILD_*`).
    stage: u8,
    /// Next row (horizontal stage) or column (vertical stage) of the rebuild.
    next: usize,
}

impl Dilation {
    /// The empty (unsynced) state, equal to all-zero bytes.
    pub const EMPTY: Self = Self {
        counts: [0; GRID_W * GRID_H],
        radius: 0,
        occupied: 0,
        synced: false,
        stage: REBUILD_NONE,
        next: 0,
    };

    /// Half-side of the dilation square, cells.
    pub fn radius_cells(&self) -> usize {
        self.radius as usize
    }

    /// Forces a rebuild from the whole grid on the next [`Self::update`]. The counters stay
    /// readable as they are until that rebuild starts.
    pub fn invalidate(&mut self) {
        self.synced = false;
        self.stage = REBUILD_NONE;
    }

    /// True if the counters match the grid as of the last update (no rebuild pending or running).
    pub fn is_synced(&self) -> bool {
        self.synced
    }

    /// True if the cell at signed coordinates (`col`, `row`) lies in the dilated map; off-grid is free.
    pub fn is_dilated(&self, col: i32, row: i32) -> bool {
        if col < 0 || row < 0 || col as usize >= GRID_W || row as usize >= GRID_H {
            return false;
        }
        self.counts
            .get(row as usize * GRID_W + col as usize)
            .is_some_and(|&n| n > 0)
    }

    /// Number of occupied grid cells within the square around (`col`, `row`); 0 off the grid.
    pub fn count_at(&self, col: i32, row: i32) -> u16 {
        if col < 0 || row < 0 || col as usize >= GRID_W || row as usize >= GRID_H {
            return 0;
        }
        self.counts
            .get(row as usize * GRID_W + col as usize)
            .copied()
            .unwrap_or(0)
    }

    /// Brings the counters up to date with `grid` for a dilation of `dilation_m` metres: applies the
    /// change log, or rebuilds when out of sync. Call once per grid update (the log is not cleared
    /// here). The unsliced form of [`Self::update_within`].
    pub fn update(&mut self, grid: &OccupancyGrid, dilation_m: f32) {
        self.update_within(grid, dilation_m, &mut Budget::unlimited());
    }

    /// [`Self::update`] within `budget`: a rebuild costs a unit per cell and pass and may stop
    /// part-way (the counters are then unusable, and `false` is returned; call again, with every
    /// later change log, until it returns true). Applying the change log is not budgeted (a
    /// change costs `(2R+1)²` counters).
    pub fn update_within(
        &mut self,
        grid: &OccupancyGrid,
        dilation_m: f32,
        budget: &mut Budget,
    ) -> bool {
        let res = grid.resolution_m();
        let r = if res > 0.0 && dilation_m > 0.0 {
            libm::roundf(dilation_m / res) as usize
        } else {
            0
        };
        let r = r.min(MAX_RADIUS_CELLS) as u16;
        if self.stage != REBUILD_NONE {
            if r != self.radius || grid.changes_overflowed() || !self.fold_changes(grid) {
                self.stage = REBUILD_NONE;
            } else {
                return self.rebuild_run(grid, budget);
            }
        }
        if !self.synced || r != self.radius || grid.changes_overflowed() {
            self.rebuild_start(r);
            return self.rebuild_run(grid, budget);
        }
        let mut consistent = true;
        for ch in grid.changes() {
            consistent &= self.apply(ch.cell, ch.occupied);
            if ch.occupied {
                self.occupied = self.occupied.wrapping_add(1);
            } else {
                self.occupied = self.occupied.wrapping_sub(1);
            }
        }
        if !consistent || self.occupied != grid.occupied_count() {
            // A missed or repeated log: the incremental counters cannot be trusted.
            self.rebuild_start(r);
            return self.rebuild_run(grid, budget);
        }
        true
    }

    /// Folds the grid's change log into a rebuild in progress: what is built already gets the
    /// change, what is still to be built will read it from the grid. False if a counter would
    /// underflow (the log and the counters disagree: the rebuild must start again).
    fn fold_changes(&mut self, grid: &OccupancyGrid) -> bool {
        let r = self.radius as usize;
        let mut ok = true;
        for ch in grid.changes() {
            let (c, rw) = (ch.cell.col as usize, ch.cell.row as usize);
            if c >= GRID_W || rw >= GRID_H {
                continue;
            }
            let (c0, c1) = (c.saturating_sub(r), (c + r).min(GRID_W - 1));
            let (r0, r1) = (rw.saturating_sub(r), (rw + r).min(GRID_H - 1));
            let mut bump = |n: &mut u16| {
                if ch.occupied {
                    *n = n.saturating_add(1);
                } else if *n == 0 {
                    ok = false;
                } else {
                    *n -= 1;
                }
            };
            if self.stage == REBUILD_ROWS {
                // Done rows hold their horizontal sums.
                if rw < self.next {
                    let base = rw * GRID_W;
                    if let Some(span) = self.counts.get_mut(base + c0..=base + c1) {
                        span.iter_mut().for_each(&mut bump);
                    }
                }
            } else {
                // Done columns hold final counts, the others still their rows' horizontal sums.
                for col in c0..=c1 {
                    if col < self.next {
                        for row in r0..=r1 {
                            if let Some(n) = self.counts.get_mut(row * GRID_W + col) {
                                bump(n);
                            }
                        }
                    } else if let Some(n) = self.counts.get_mut(rw * GRID_W + col) {
                        bump(n);
                    }
                }
            }
        }
        ok
    }

    /// Adds (`occupied`) or removes one occupied cell; false if a counter would underflow.
    fn apply(&mut self, cell: Cell, occupied: bool) -> bool {
        let r = self.radius as usize;
        let (c, rw) = (cell.col as usize, cell.row as usize);
        if c >= GRID_W || rw >= GRID_H {
            return true;
        }
        let (c0, c1) = (c.saturating_sub(r), (c + r).min(GRID_W - 1));
        let (r0, r1) = (rw.saturating_sub(r), (rw + r).min(GRID_H - 1));
        let mut ok = true;
        for row in r0..=r1 {
            let base = row * GRID_W;
            if let Some(span) = self.counts.get_mut(base + c0..=base + c1) {
                for n in span {
                    if occupied {
                        *n = n.saturating_add(1);
                    } else if *n == 0 {
                        ok = false;
                    } else {
                        *n -= 1;
                    }
                }
            }
        }
        ok
    }

    /// Starts recomputing every counter from the grid for a half-side of `radius` cells.
    fn rebuild_start(&mut self, radius: u16) {
        self.synced = false;
        self.radius = radius;
        self.stage = REBUILD_ROWS;
        self.next = 0;
    }

    /// Runs the rebuild on within `budget`: a horizontal then a vertical sliding box sum, a row or
    /// a column (1001 units) at a time. True once done.
    fn rebuild_run(&mut self, grid: &OccupancyGrid, budget: &mut Budget) -> bool {
        let r = self.radius as i32;
        while self.stage == REBUILD_ROWS && self.next < GRID_H {
            if budget.is_spent() {
                return false;
            }
            budget.spend(GRID_W as u64);
            let row = self.next;
            self.next += 1;
            let base = row * GRID_W;
            let occ = |c: i32| -> u16 { u16::from(grid.is_occupied_at(c, row as i32)) };
            let mut sum: u16 = (0..=r).map(occ).sum();
            for col in 0..GRID_W as i32 {
                if let Some(n) = self.counts.get_mut(base + col as usize) {
                    *n = sum;
                }
                sum = sum + occ(col + r + 1) - occ(col - r);
            }
        }
        if self.stage == REBUILD_ROWS {
            self.stage = REBUILD_COLS;
            self.next = 0;
        }
        let mut column = [0u16; GRID_H];
        while self.next < GRID_W {
            if budget.is_spent() {
                return false;
            }
            budget.spend(GRID_H as u64);
            let col = self.next;
            self.next += 1;
            for (row, v) in column.iter_mut().enumerate() {
                *v = self.counts.get(row * GRID_W + col).copied().unwrap_or(0);
            }
            let at = |i: i32| -> u16 {
                if i < 0 {
                    0
                } else {
                    column.get(i as usize).copied().unwrap_or(0)
                }
            };
            let mut sum: u16 = (0..=r).map(at).sum();
            for row in 0..GRID_H as i32 {
                if let Some(n) = self.counts.get_mut(row as usize * GRID_W + col) {
                    *n = sum;
                }
                sum = sum + at(row + r + 1) - at(row - r);
            }
        }
        self.stage = REBUILD_NONE;
        self.occupied = grid.occupied_count();
        self.synced = true;
        true
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geometry::Point2;
    use crate::map::GridGeometry;
    use std::boxed::Box;

    pub(crate) use crate::test_support::boxed_zeroed;

    pub(crate) fn empty_grid() -> Box<OccupancyGrid> {
        let mut g = boxed_zeroed::<OccupancyGrid>();
        g.reset(GridGeometry::default());
        g
    }

    /// Marks `cell` occupied through the grid's own evidence path (one hit from a nearby pose).
    pub(crate) fn hit(grid: &mut OccupancyGrid, p: Point2) {
        use crate::geometry::Pose2;
        use crate::geometry::ScanRay;
        // A ray of 3 cm ending on p, shot from just west of it: only p's cell gets a hit.
        let pose = Pose2::new(p.x - 0.03, p.y, 0.0);
        let ray = ScanRay {
            beam: 0,
            bearing_rad: 0.0,
            range_m: Some(0.03),
        };
        grid.integrate_scan(&pose, core::iter::once(ray), 4.0);
    }

    fn brute(grid: &OccupancyGrid, r: i32, col: i32, row: i32) -> u16 {
        let mut n = 0;
        for dr in -r..=r {
            for dc in -r..=r {
                n += u16::from(grid.is_occupied_at(col + dc, row + dr));
            }
        }
        n
    }

    #[test]
    fn incremental_dilation_matches_brute_force() {
        let mut grid = empty_grid();
        let mut d = boxed_zeroed::<Dilation>();
        let mut seed: u32 = 12345;
        let mut rnd = move || {
            seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (seed >> 8) & 0xFFFF
        };
        // First update rebuilds (all-zero = unsynced), later ones apply the change log.
        d.update(&grid, 0.05);
        assert_eq!(d.radius_cells(), 5);
        let mut pts = std::vec::Vec::new();
        for round in 0..6 {
            for _ in 0..40 {
                // Cluster near one corner and near the grid edge, so clipping is exercised.
                let x = -5.0 + (rnd() % 60) as f32 * 0.01;
                let y = 4.4 + (rnd() % 60) as f32 * 0.01;
                let p = Point2::new(x, y);
                hit(&mut grid, p);
                pts.push(p);
            }
            if round % 2 == 1 {
                // Erase some earlier hits with many misses straight through them.
                for p in pts.iter().take(10) {
                    use crate::geometry::Pose2;
                    use crate::geometry::ScanRay;
                    let pose = Pose2::new(p.x - 0.05, p.y, 0.0);
                    let ray = ScanRay {
                        beam: 0,
                        bearing_rad: 0.0,
                        range_m: Some(0.2),
                    };
                    for _ in 0..12 {
                        grid.integrate_scan(&pose, core::iter::once(ray), 4.0);
                    }
                }
            }
            assert!(!grid.changes().is_empty());
            d.update(&grid, 0.05);
            grid.clear_changes();
            for row in 930..1001 {
                for col in 0..80 {
                    assert_eq!(
                        d.count_at(col, row),
                        brute(&grid, 5, col, row),
                        "({col},{row})"
                    );
                }
            }
        }
        // Away from the cluster nothing is dilated.
        assert!(!d.is_dilated(500, 500));
    }

    #[test]
    fn rebuild_after_overflow_and_resolution_square() {
        let mut grid = empty_grid();
        let mut d = boxed_zeroed::<Dilation>();
        hit(&mut grid, Point2::new(0.0, 0.0));
        d.update(&grid, 0.35);
        grid.clear_changes();
        let c = grid.cell_at(Point2::new(0.0, 0.0)).unwrap();
        let (col, row) = (c.col as i32, c.row as i32);
        assert_eq!(d.radius_cells(), 35);
        // Square of half-side 35 cells: the corner is in, one beyond is out.
        assert!(d.is_dilated(col + 35, row - 35));
        assert!(!d.is_dilated(col + 36, row));
        assert!(!d.is_dilated(col, row + 36));
        // A log that missed a change (we skip an update) is caught by the count check.
        hit(&mut grid, Point2::new(1.0, 1.0));
        grid.clear_changes();
        hit(&mut grid, Point2::new(-1.0, -1.0));
        d.update(&grid, 0.35);
        let m = grid.cell_at(Point2::new(1.0, 1.0)).unwrap();
        assert!(d.is_dilated(m.col as i32, m.row as i32));
    }

    #[test]
    fn sliced_rebuild_folds_in_changes_that_arrive_meanwhile() {
        use crate::geometry::Pose2;
        use crate::geometry::ScanRay;
        let mut grid = empty_grid();
        let mut d = boxed_zeroed::<Dilation>();
        let mut seed: u32 = 99;
        let mut rnd = move || {
            seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (seed >> 8) & 0xFFFF
        };
        let mut pts = std::vec::Vec::new();
        for _ in 0..300 {
            let p = Point2::new(
                -4.9 + (rnd() % 980) as f32 * 0.01,
                -4.9 + (rnd() % 980) as f32 * 0.01,
            );
            hit(&mut grid, p);
            pts.push(p);
        }
        grid.clear_changes();
        // Three rows or columns a step: the rebuild takes hundreds of steps, and every few steps
        // a change arrives (new hits, and erased old ones) somewhere in the grid, before or after
        // the part already built.
        let mut steps = 0;
        loop {
            let done = d.update_within(&grid, 0.1, &mut Budget::new(3 * GRID_W as u64));
            grid.clear_changes();
            if done {
                break;
            }
            steps += 1;
            assert!(steps < 1000, "never done");
            if steps % 5 == 0 {
                let p = Point2::new(
                    -4.9 + (rnd() % 980) as f32 * 0.01,
                    -4.9 + (rnd() % 980) as f32 * 0.01,
                );
                hit(&mut grid, p);
                pts.push(p);
            }
            if steps % 7 == 0 {
                let q = pts[(rnd() as usize) % pts.len()];
                let pose = Pose2::new(q.x - 0.05, q.y, 0.0);
                let ray = ScanRay {
                    beam: 0,
                    bearing_rad: 0.0,
                    range_m: Some(0.2),
                };
                for _ in 0..12 {
                    grid.integrate_scan(&pose, core::iter::once(ray), 4.0);
                }
            }
        }
        assert!(steps > 600, "{steps}");
        assert!(d.is_synced());
        for row in (0..GRID_H as i32).step_by(7) {
            for col in 0..GRID_W as i32 {
                assert_eq!(
                    d.count_at(col, row),
                    brute(&grid, 10, col, row),
                    "({col},{row})"
                );
            }
        }
        // And the incremental path takes over from there.
        hit(&mut grid, Point2::new(0.0, 0.0));
        assert!(d.update_within(&grid, 0.1, &mut Budget::new(0)));
        let c = grid.cell_at(Point2::new(0.0, 0.0)).unwrap();
        assert_eq!(
            d.count_at(c.col as i32 + 10, c.row as i32),
            brute(&grid, 10, c.col as i32 + 10, c.row as i32)
        );
    }
}
