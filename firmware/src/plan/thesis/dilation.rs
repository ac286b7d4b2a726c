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
//! All-zero bytes are a valid state: "not synced", which forces a rebuild on the next update.

use crate::map::{Cell, OccupancyGrid};

/// Width of the planner's grid in cells (the default [`OccupancyGrid`], 1001).
pub const GRID_W: usize = OccupancyGrid::<1001, 1001>::WIDTH;
/// Height of the planner's grid in cells (the default [`OccupancyGrid`], 1001).
pub const GRID_H: usize = OccupancyGrid::<1001, 1001>::HEIGHT;
/// Largest dilation half-side, cells: `(2R+1)²` must fit the `u16` counters.
pub const MAX_RADIUS_CELLS: usize = 127;

/// Per-cell counters of occupied cells within the dilation square (about 2 MB).
pub struct Dilation {
    counts: [u16; GRID_W * GRID_H],
    radius: u16,
    occupied: u32,
    synced: bool,
}

impl Dilation {
    /// The empty (unsynced) state, equal to all-zero bytes.
    pub const EMPTY: Self = Self {
        counts: [0; GRID_W * GRID_H],
        radius: 0,
        occupied: 0,
        synced: false,
    };

    /// Half-side of the dilation square, cells.
    pub fn radius_cells(&self) -> usize {
        self.radius as usize
    }

    /// Forces a rebuild from the whole grid on the next [`Self::update`].
    pub fn invalidate(&mut self) {
        self.synced = false;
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
    /// change log, or rebuilds when out of sync. Call once per grid update (the log is not cleared here).
    pub fn update(&mut self, grid: &OccupancyGrid, dilation_m: f32) {
        let res = grid.resolution_m();
        let r = if res > 0.0 && dilation_m > 0.0 {
            libm::roundf(dilation_m / res) as usize
        } else {
            0
        };
        let r = r.min(MAX_RADIUS_CELLS) as u16;
        if !self.synced || r != self.radius || grid.changes_overflowed() {
            self.rebuild(grid, r);
            return;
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
            self.rebuild(grid, r);
        }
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

    /// Recomputes every counter from the grid: a horizontal then a vertical sliding box sum.
    fn rebuild(&mut self, grid: &OccupancyGrid, radius: u16) {
        let r = radius as i32;
        for row in 0..GRID_H {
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
        let mut column = [0u16; GRID_H];
        for col in 0..GRID_W {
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
        self.radius = radius;
        self.occupied = grid.occupied_count();
        self.synced = true;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geometry::Point2;
    use crate::map::GridGeometry;
    use std::boxed::Box;

    /// A boxed all-zero value of `T`.
    ///
    /// Only for types documented as valid when all-zero (here the grid and the planner, whose fields
    /// are integers, floats, bools and arrays of them).
    #[allow(unsafe_code)]
    pub(crate) fn boxed_zeroed<T>() -> Box<T> {
        let layout = std::alloc::Layout::new::<T>();
        assert!(layout.size() > 0);
        // SAFETY: non-zero-sized layout of T; callers only use types whose all-zero bit pattern
        // is a valid value, so the zeroed allocation is a valid T the Box may own.
        unsafe {
            let ptr = std::alloc::alloc_zeroed(layout).cast::<T>();
            if ptr.is_null() {
                std::alloc::handle_alloc_error(layout);
            }
            Box::from_raw(ptr)
        }
    }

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
}
