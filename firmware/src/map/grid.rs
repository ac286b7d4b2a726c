//! Fine occupancy grid with hit/miss evidence (thesis 4.2.3, extended).
//!
//! The thesis marks a cell occupied when a laser return falls in it and never clears it. Rota keeps
//! two saturating counters per cell instead, *hits* (a return ended in the cell, 0..=7) and *misses*
//! (a beam crossed it, 0..=15), halved when they saturate (both on a hit, the misses alone on a
//! miss), plus the cell's state, with hysteresis:
//! - a cell becomes occupied when `4·hits > misses`;
//! - an occupied cell becomes free only when `misses > 8·hits`.
//!
//! An occupied cell next to an occupied cell hit more than once is never cleared by misses: it is
//! part of a structure (the end of a thin wall seen edge-on by one beam), and the beams that cross
//! it graze the structure by quantisation. Only lone returns in open space are seen through.
//!
//! So a cell hit twice stays occupied however many beams graze it (beams that skim a wall's surface
//! cross cells that neighbouring beams hit: both are true, and the thesis keeps the hit), while a
//! single spurious return that later beams see straight through fades away. A cell no beam has
//! touched is *unknown*, distinct from *free*.
//!
//! Range noise spreads a surface's returns over a band: ±3σ is ±12 cm for a wall seen from 4 m,
//! and the evidence rule keeps the whole band (each cell in it is hit now and then). So each cell
//! also keeps a *surface estimate*, a truncated signed distance along the beams in the manner of
//! KinectFusion's TSDF: every return tells each cell along its beam within its range error
//! (3σ short of it, up to [`SURFACE_BEHIND_MAX_M`] beyond) how far beyond the cell it ended, and
//! the cell keeps the mean weighted by 1/σ². The noise averages out, so the mean crosses zero on
//! the surface however far it was seen from. A cell counts as **occupied** only if its evidence
//! says so *and* its surface estimate puts the surface within a cell of it: the band's near half
//! (which narrows doorways and hides goals beside walls) and its far half (inside the obstacle, or
//! beyond a thin wall) are left out. The estimates are kept apart by the direction the beams were
//! heading (east, north, west, south), and a cell on the surface as seen from any one of them
//! counts: a thin wall's faces are seen by beams heading opposite ways, so one face's returns
//! cannot argue the other face away.
//!
//! The scan matcher reads the evidence itself ([`OccupancyGrid::evidence_hits_at`]): it finds
//! the band's middle on its own, and a map sharpened by poses it corrected would feed its own
//! errors back (tried: heading p95 0.92° → 1.69°).
//!
//! Cell indices: `col` grows east, `row` grows south (row 0 is the northern edge), as the thesis's
//! `(−y·100 + 501, x·100 + 501)` does; the centre cell `(W/2, H/2)` is centred on the grid's centre.

use crate::drivers::urg::STEP_RAD;
use crate::geometry::{is_self_hit, Point2, Pose2, ScanRay};

/// A cell of the grid: column (east) and row (south), 0-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Cell {
    /// Column index, growing east.
    pub col: u16,
    /// Row index, growing south.
    pub row: u16,
}

impl Cell {
    /// The cell at `col`, `row`.
    pub const fn new(col: u16, row: u16) -> Self {
        Self { col, row }
    }
}

/// A cell whose occupancy flipped during the last scan integration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellChange {
    /// The cell.
    pub cell: Cell,
    /// True if it became occupied, false if it became free.
    pub occupied: bool,
}

/// Where the grid lies in the world: its centre and cell size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridGeometry {
    /// World position of the centre of the centre cell, metres.
    pub centre: Point2,
    /// Edge length of one cell, metres (thesis: 0.01).
    pub resolution_m: f32,
}

impl Default for GridGeometry {
    /// The thesis's map: 1 cm cells centred on the world origin.
    fn default() -> Self {
        Self {
            centre: Point2::new(0.0, 0.0),
            resolution_m: 0.01,
        }
    }
}

const OCCUPIED_BIT: u8 = 0x80;
const HIT_SHIFT: u8 = 4;
const HIT_MAX: u8 = 0x07;
const MISS_MAX: u8 = 0x0F;
/// A free cell with no hits and the most misses: one more miss changes nothing.
const SATURATED_FREE: u8 = MISS_MAX;
/// Cells closest to a return that a beam does not mark as seen-free (quantisation guard).
const FREE_GUARD_CELLS: i32 = 2;
/// Range σs short of a return within which cells are not marked free.
const GUARD_SIGMAS: f32 = 2.0;

/// Longest change log kept between two [`OccupancyGrid::clear_changes`] calls; past it
/// [`OccupancyGrid::changes_overflowed`] is set and consumers rebuild from the whole grid.
pub const MAX_CHANGES: usize = 8192;

/// Occupancy grid of `W` x `H` cells with a run-time geometry.
///
/// About `13·W·H` bytes (a byte of evidence and twelve of surface estimates per cell); the
/// default 1001 x 1001 is 13 MB, so on a microcontroller it lives in a
/// `static` and on a host in a `Box` (all-zero bytes are a valid, empty grid: see
/// [`OccupancyGrid::reset`]).
pub struct OccupancyGrid<const W: usize = 1001, const H: usize = 1001> {
    cells: [[u8; W]; H],
    surface: [[Surface; W]; H],
    geometry: GridGeometry,
    changes: heapless::Vec<CellChange, MAX_CHANGES>,
    overflowed: bool,
    occupied_count: u32,
    scans: u32,
}

impl<const W: usize, const H: usize> OccupancyGrid<W, H> {
    /// Grid width in cells.
    pub const WIDTH: usize = W;
    /// Grid height in cells.
    pub const HEIGHT: usize = H;

    /// An empty (all unknown) grid. Large: build it in place ([`Self::reset`]) where the stack is small.
    pub fn new(geometry: GridGeometry) -> Self {
        Self {
            cells: [[0; W]; H],
            surface: [[Surface::UNSEEN; W]; H],
            geometry,
            changes: heapless::Vec::new(),
            overflowed: false,
            occupied_count: 0,
            scans: 0,
        }
    }

    /// Forgets everything and sets a new geometry. Works on a zero-initialised value too.
    pub fn reset(&mut self, geometry: GridGeometry) {
        for row in self.cells.iter_mut() {
            row.fill(0);
        }
        for row in self.surface.iter_mut() {
            row.fill(Surface::UNSEEN);
        }
        self.geometry = geometry;
        self.changes.clear();
        self.overflowed = false;
        self.occupied_count = 0;
        self.scans = 0;
    }

    /// Where the grid lies in the world.
    pub fn geometry(&self) -> GridGeometry {
        self.geometry
    }

    /// Edge length of a cell, metres.
    pub fn resolution_m(&self) -> f32 {
        self.geometry.resolution_m
    }

    /// The cell containing world point `p` (metres), or `None` off the grid.
    pub fn cell_at(&self, p: Point2) -> Option<Cell> {
        let (c, r) = self.cell_coords(p);
        if c >= 0 && r >= 0 && (c as usize) < W && (r as usize) < H {
            Some(Cell::new(c as u16, r as u16))
        } else {
            None
        }
    }

    /// Signed cell coordinates of `p`, possibly off the grid. Saturating: a point too far for
    /// an `i32` (a GP9 fix of 1e30 m, a pose run away) maps to `i32::MAX`/`i32::MIN`, off the
    /// grid, never to a wrapped coordinate (NaN maps to the grid's centre row or column: the
    /// callers refuse non-finite points before).
    pub fn cell_coords(&self, p: Point2) -> (i32, i32) {
        let g = &self.geometry;
        let c = (libm::floorf((p.x - g.centre.x) / g.resolution_m + 0.5) as i32)
            .saturating_add((W / 2) as i32);
        let r = (libm::floorf((g.centre.y - p.y) / g.resolution_m + 0.5) as i32)
            .saturating_add((H / 2) as i32);
        (c, r)
    }

    /// The part of the segment `a`→`b` (world frame, metres) that lies on the grid, or `None` if
    /// none does (or an end is not finite). Walks along a segment are bounded by the grid's size
    /// this way, never by the magnitude of an input.
    pub fn clip_segment(&self, a: Point2, b: Point2) -> Option<(Point2, Point2)> {
        let finite = |p: Point2| p.x.is_finite() && p.y.is_finite();
        if !(finite(a) && finite(b)) {
            return None;
        }
        let g = &self.geometry;
        let half_w = (W / 2) as f32 * g.resolution_m + 0.5 * g.resolution_m;
        let half_h = (H / 2) as f32 * g.resolution_m + 0.5 * g.resolution_m;
        // Just inside the outer cells' edges, so clipped ends still fall on the grid.
        let shrink = 1e-3 * g.resolution_m;
        let (x0, x1) = (g.centre.x - half_w + shrink, g.centre.x + half_w - shrink);
        let (y0, y1) = (g.centre.y - half_h + shrink, g.centre.y + half_h - shrink);
        // Liang–Barsky, in f64 so an input of 1e30 m does not lose the grid to rounding.
        let (ax, ay) = (f64::from(a.x), f64::from(a.y));
        let (dx, dy) = (f64::from(b.x) - ax, f64::from(b.y) - ay);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (p, q) in [
            (-dx, ax - f64::from(x0)),
            (dx, f64::from(x1) - ax),
            (-dy, ay - f64::from(y0)),
            (dy, f64::from(y1) - ay),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        if t0 > t1 {
            return None;
        }
        // For absurd inputs (1e20 m) the interpolation loses metres to rounding: clamp, so the
        // ends are on the grid whatever happened.
        let at = |t: f64| {
            Point2::new(
                ((ax + dx * t) as f32).clamp(x0, x1),
                ((ay + dy * t) as f32).clamp(y0, y1),
            )
        };
        Some((at(t0), at(t1)))
    }

    /// World position of the centre of `cell`, metres.
    pub fn cell_centre(&self, cell: Cell) -> Point2 {
        let g = &self.geometry;
        Point2::new(
            g.centre.x + (cell.col as f32 - (W / 2) as f32) * g.resolution_m,
            g.centre.y - (cell.row as f32 - (H / 2) as f32) * g.resolution_m,
        )
    }

    /// True if `cell` holds an obstacle: its evidence says occupied and the surface estimate does
    /// not put it in front of the surface (see the module docs).
    pub fn is_occupied(&self, cell: Cell) -> bool {
        self.is_occupied_at(i32::from(cell.col), i32::from(cell.row))
    }

    /// True if no beam has touched `cell` (or it is off the grid).
    pub fn is_unknown(&self, cell: Cell) -> bool {
        self.cells
            .get(cell.row as usize)
            .and_then(|r| r.get(cell.col as usize))
            .is_none_or(|&v| v == 0)
    }

    /// True if signed coordinates (`col`, `row`) are an occupied cell ([`Self::is_occupied`]);
    /// off-grid is not occupied.
    pub fn is_occupied_at(&self, col: i32, row: i32) -> bool {
        col >= 0
            && row >= 0
            && self
                .surface
                .get(row as usize)
                .and_then(|r| r.get(col as usize))
                .is_some_and(|s| s.shown())
    }

    /// True if the hit/miss evidence alone says (`col`, `row`) is occupied, whatever the surface
    /// estimate says; off-grid is not. This is the band of every return near a surface, which
    /// the scan matcher reads: its middle is the surface.
    pub fn is_evidence_at(&self, col: i32, row: i32) -> bool {
        self.evidence_hits_at(col, row) > 0
    }

    /// Hit evidence of an occupied cell ([`Self::is_occupied_at`]), 0 for any other.
    pub fn occupied_hits_at(&self, col: i32, row: i32) -> u8 {
        if self.is_occupied_at(col, row) {
            self.evidence_hits_at(col, row)
        } else {
            0
        }
    }

    /// Hit evidence of the cell at signed coordinates (`col`, `row`) if its evidence says occupied
    /// ([`Self::is_evidence_at`]): 1..=7, more for a cell returns keep landing in; 0 for a cell
    /// that is not occupied by evidence or is off the grid.
    pub fn evidence_hits_at(&self, col: i32, row: i32) -> u8 {
        if col < 0 || row < 0 {
            return 0;
        }
        self.cells
            .get(row as usize)
            .and_then(|r| r.get(col as usize))
            .filter(|&&v| occupied(v))
            .map_or(0, |&v| ((v >> HIT_SHIFT) & HIT_MAX).max(1))
    }

    /// The surface estimates around world point `p` (metres) for beams heading along unit vector
    /// `along` (world frame), bilinearly interpolated between the four cells whose centres
    /// surround `p`: how far beyond `p` along such a beam the surface lies (metres; negative:
    /// `p` is past it) and that distance's gradient (world frame, per metre). `None` unless all
    /// four cells have an estimate for that direction of at least `min_weight` (4 is one return
    /// from within 1 m, 1 one from 2 m or farther), and unless they lie on one plane (not at a corner). Within a few
    /// centimetres of a surface only: farther, the estimates are cut off by the windows of the
    /// returns that made them.
    pub fn surface_near(&self, p: Point2, along: Point2, min_weight: u8) -> Option<(f32, Point2)> {
        let g = &self.geometry;
        let u = (p.x - g.centre.x) / g.resolution_m + (W / 2) as f32;
        let v = (g.centre.y - p.y) / g.resolution_m + (H / 2) as f32;
        if !(u >= 0.0 && v >= 0.0 && u < (W - 1) as f32 && v < (H - 1) as f32) {
            return None;
        }
        let (c0, r0) = (libm::floorf(u) as usize, libm::floorf(v) as usize);
        let (fu, fv) = (u - c0 as f32, v - r0 as f32);
        let k = Surface::direction(along);
        let at = |c: usize, r: usize| -> Option<f32> {
            let s = self.surface[r][c];
            (s.weight(k) >= min_weight.max(1))
                .then(|| f32::from(s.offset[k]) / SURFACE_UNITS_PER_CELL)
        };
        let (d00, d10) = (at(c0, r0)?, at(c0 + 1, r0)?);
        let (d01, d11) = (at(c0, r0 + 1)?, at(c0 + 1, r0 + 1)?);
        // Four cells on one straight surface vary linearly; a corner, or two surfaces, do not.
        if libm::fabsf(d00 + d11 - d10 - d01) > SURFACE_MAX_TWIST {
            return None;
        }
        let d = (1.0 - fu) * (1.0 - fv) * d00
            + fu * (1.0 - fv) * d10
            + (1.0 - fu) * fv * d01
            + fu * fv * d11;
        let du = (1.0 - fv) * (d10 - d00) + fv * (d11 - d01);
        let dv = (1.0 - fu) * (d01 - d00) + fu * (d11 - d10);
        // Cells to metres; rows grow south, against y.
        Some((d * g.resolution_m, Point2::new(du, -dv)))
    }

    /// Number of occupied cells.
    pub fn occupied_count(&self) -> u32 {
        self.occupied_count
    }

    /// Cells whose occupancy flipped since the last [`Self::clear_changes`].
    pub fn changes(&self) -> &[CellChange] {
        &self.changes
    }

    /// True if more cells changed than the log holds; consumers must then rebuild from the grid.
    pub fn changes_overflowed(&self) -> bool {
        self.overflowed
    }

    /// Empties the change log (after every consumer has read it).
    pub fn clear_changes(&mut self) {
        self.changes.clear();
        self.overflowed = false;
    }

    /// Iterates over every occupied cell (for rebuilding derived maps and for pictures).
    pub fn occupied_cells(&self) -> impl Iterator<Item = Cell> + '_ {
        self.surface.iter().enumerate().flat_map(|(r, row)| {
            row.iter()
                .enumerate()
                .filter(|(_, s)| s.shown())
                .map(move |(c, _)| Cell::new(c as u16, r as u16))
        })
    }

    /// Adds one scan: every ray goes through the thesis's chain (robot pose · sensor mount · point),
    /// self-hits and points off the grid are dropped, crossed cells get a miss and the end cell a hit,
    /// and the cells within the return's range error along its beam fold it into their surface
    /// estimates (module docs).
    ///
    /// `sensor_pose` is the scanner's pose in the world (robot pose composed with the mount);
    /// `free_range_m` bounds how far a ray with no return is taken as seen-free.
    pub fn integrate_scan(
        &mut self,
        sensor_pose: &Pose2,
        rays: impl Iterator<Item = ScanRay>,
        free_range_m: f32,
    ) {
        let (sc, sr) = self.cell_coords(sensor_pose.position);
        // Seen-free marking is the bulk of the work and only evidence, so each beam marks free
        // cells on every other scan (odd beams on odd scans, even beams on even ones). Near the
        // scanner neighbouring beams cross the same cells: of the beams marking this scan, beam
        // `j` starts only where the beams with more trailing zero bits in their index leave gaps
        // wider than a cell (every 8th from the start, every 4th from 1/(16·step) cells, ...).
        let skip_cells = |j: usize| -> i32 {
            let k = (j.trailing_zeros()).min(3);
            if k >= 3 {
                0
            } else {
                (1.0 / (2.0 * STEP_RAD * (1u32 << (k + 1)) as f32)) as i32
            }
        };
        let parity = (self.scans & 1) as usize;
        self.scans = self.scans.wrapping_add(1);
        for ray in rays {
            let i = usize::from(ray.beam);
            let reach = if i & 1 == parity { i32::MAX } else { 0 };
            let (range, hit) = match ray.range_m {
                Some(r) => (r, true),
                None => (free_range_m, false),
            };
            let local = Point2::new(
                range * libm::cosf(ray.bearing_rad),
                range * libm::sinf(ray.bearing_rad),
            );
            if hit && is_self_hit(local) {
                continue;
            }
            let end = sensor_pose.transform(local);
            let (ec, er) = self.cell_coords(end);
            // A return's true surface may lie anywhere within its range error: the cells that
            // close to the end are not marked free, so noisy returns on both sides of a surface
            // keep their evidence alike (a one-sided clearing would bias the surface away from
            // the sensor) and a long return cannot erase the surface it went past.
            let guard = if hit {
                let sigma_m = crate::drivers::urg::range_sigma_m(range);
                FREE_GUARD_CELLS
                    .max(libm::ceilf(GUARD_SIGMAS * sigma_m / self.geometry.resolution_m) as i32)
            } else {
                0
            };
            self.trace_free(sc, sr, ec, er, skip_cells(i >> 1), reach, guard);
            if hit && ec >= 0 && er >= 0 && (ec as usize) < W && (er as usize) < H {
                self.update(ec as usize, er as usize, true);
            }
            if hit && range > 0.0 {
                let along = (end - sensor_pose.position) * (1.0 / range);
                self.observe_surface(sensor_pose.position, along, range);
            }
        }
    }

    /// Marks cells on the line from (c0, r0) to (c1, r1) as missed, from `skip` cells after the
    /// start up to `reach` cells, stopping `guard` cells short of the end, and only on the grid.
    #[allow(clippy::too_many_arguments)]
    fn trace_free(
        &mut self,
        c0: i32,
        r0: i32,
        c1: i32,
        r1: i32,
        skip: i32,
        reach: i32,
        guard: i32,
    ) {
        let on_grid = |c: i32, r: i32| c >= 0 && r >= 0 && (c as usize) < W && (r as usize) < H;
        let started_on_grid = on_grid(c0, r0);
        let dc = (c1 - c0).abs();
        let dr = -(r1 - r0).abs();
        let sc = if c0 < c1 { 1 } else { -1 };
        let sr = if r0 < r1 { 1 } else { -1 };
        let steps = (dc.max(-dr) - guard).min(reach);
        if started_on_grid && on_grid(c1, r1) {
            // Both ends on the grid: every cell between is too (the grid is a box), so walk the
            // flat index without per-cell bounds tests; this loop is most of a scan's work.
            let cells = self.cells.as_flattened();
            let (mut idx, mut err) = (r0 as usize * W + c0 as usize, dc + dr);
            let (step_c, step_r) = (sc as isize, sr as isize * W as isize);
            let mut to_update: heapless::Vec<u32, 1024> = heapless::Vec::new();
            for i in 0..steps.max(0) {
                if i >= skip && cells.get(idx) != Some(&SATURATED_FREE) {
                    let _ = to_update.push(idx as u32);
                }
                let e2 = 2 * err;
                if e2 >= dr {
                    err += dr;
                    idx = idx.wrapping_add_signed(step_c);
                }
                if e2 <= dc {
                    err += dc;
                    idx = idx.wrapping_add_signed(step_r);
                }
            }
            for &k in to_update.iter() {
                let k = k as usize;
                self.update(k % W, k / W, false);
            }
            return;
        }
        let (mut c, mut r, mut err) = (c0, r0, dc + dr);
        for i in 0..steps.max(0) {
            if on_grid(c, r) {
                let idx = r as usize * W + c as usize;
                // A cell seen free to saturation learns nothing from one more miss.
                if i >= skip && self.cells.as_flattened().get(idx) != Some(&SATURATED_FREE) {
                    self.update(c as usize, r as usize, false);
                }
            } else if started_on_grid {
                // A ray that starts on the grid and leaves it never comes back.
                return;
            }
            let e2 = 2 * err;
            if e2 >= dr {
                err += dr;
                c += sc;
            }
            if e2 <= dc {
                err += dc;
                r += sr;
            }
        }
    }

    fn update(&mut self, col: usize, row: usize, hit: bool) {
        let Some(&old) = self.cells.get(row).and_then(|r| r.get(col)) else {
            return;
        };
        let before = occupied(old);
        let (mut hits, mut misses) = ((old >> HIT_SHIFT) & HIT_MAX, old & MISS_MAX);
        if hit {
            if hits == HIT_MAX {
                hits = hits.div_ceil(2);
                misses = misses.div_ceil(2);
            }
            hits += 1;
        } else {
            if misses == MISS_MAX {
                if hits == 0 {
                    return;
                }
                // Only the misses age: a cell hit twice stays occupied however many beams graze
                // it (8·2 > 15), while one lone hit is still seen through.
                misses = misses.div_ceil(2);
            }
            misses += 1;
        }
        let after = if before {
            // A lone return in open space is seen through; one beside other occupied cells is
            // the end or the side of a structure (a 5 cm wall seen edge-on by one beam), which
            // beams grazing past it cross by quantisation, not because it is not there.
            misses <= 8 * hits || self.has_occupied_neighbour(col, row)
        } else {
            hits > 0 && 4 * hits > misses
        };
        let Some(v) = self.cells.get_mut(row).and_then(|r| r.get_mut(col)) else {
            return;
        };
        *v = if after { OCCUPIED_BIT } else { 0 } | (hits << HIT_SHIFT) | misses;
        if before != after {
            self.refresh(col, row);
        }
    }

    /// Folds one return into the surface estimates of the cells along its beam within its range
    /// error of the return: each learns, as a running mean weighted by the return's 1/σ², how far
    /// beyond (positive) or short of (negative) its centre the surface lies along the beam.
    ///
    /// `origin` is the scanner (world, metres), `along` the beam's unit direction, `range_m` the
    /// measured range (metres). At most [`MAX_SURFACE_CELLS`] cells, whatever the range.
    fn observe_surface(&mut self, origin: Point2, along: Point2, range_m: f32) {
        if !(range_m.is_finite() && range_m > 0.0) || self.cell_at(origin).is_none() {
            return;
        }
        let res = self.geometry.resolution_m;
        let sigma_m = crate::drivers::urg::range_sigma_m(range_m);
        let reach = (SURFACE_SIGMAS * sigma_m).max(2.0 * res);
        let (front, behind) = (reach, reach.min(SURFACE_BEHIND_MAX_M.max(2.0 * res)));
        let precision = SURFACE_SIGMA_REF_M / sigma_m;
        let weight = libm::roundf(SURFACE_WEIGHT_SCALE * precision * precision)
            .clamp(1.0, SURFACE_WEIGHT_SCALE) as u8;
        let direction = Surface::direction(along);
        // Every cell the beam's line crosses within the window, found by stepping from one cell
        // edge to the next (Amanatides and Woo): the cells depend on the line alone, not on where
        // this return's window happens to start, so each cell hears from every return whose
        // window covers it, whatever its error (a line rasterised from the window's ends would
        // pick, near each of its steps, only the returns of some errors).
        let g = self.geometry;
        let start = origin + along * (range_m - front);
        let (fc, fr) = (
            (start.x - g.centre.x) / res + 0.5 + (W / 2) as f32,
            (g.centre.y - start.y) / res + 0.5 + (H / 2) as f32,
        );
        let (dc, dr) = (along.x, -along.y);
        let length = (front + behind) / res;
        let (mut c, mut r) = (libm::floorf(fc) as i32, libm::floorf(fr) as i32);
        let first_edge = |f: f32, cell: i32, d: f32| -> (f32, f32) {
            if d > 0.0 {
                ((cell as f32 + 1.0 - f) / d, 1.0 / d)
            } else if d < 0.0 {
                ((f - cell as f32) / -d, -1.0 / d)
            } else {
                (f32::INFINITY, f32::INFINITY)
            }
        };
        let (mut next_c, step_c) = first_edge(fc, c, dc);
        let (mut next_r, step_r) = first_edge(fr, r, dr);
        for _ in 0..MAX_SURFACE_CELLS {
            if c >= 0 && r >= 0 && (c as usize) < W && (r as usize) < H {
                let (col, row) = (c as usize, r as usize);
                let centre = self.cell_centre(Cell::new(col as u16, row as u16));
                let beyond_m = (range_m - (centre - origin).dot(along)).clamp(-behind, front);
                self.surface[row][col].observe(
                    direction,
                    beyond_m / res * SURFACE_UNITS_PER_CELL,
                    weight,
                );
                self.refresh(col, row);
            }
            if next_c.min(next_r) > length {
                break;
            }
            if next_c < next_r {
                next_c += step_c;
                c += if dc > 0.0 { 1 } else { -1 };
            } else {
                next_r += step_r;
                r += if dr > 0.0 { 1 } else { -1 };
            }
        }
    }

    /// Recomputes whether the cell at (`col`, `row`) counts as occupied from its evidence and its
    /// surface estimate, counting and logging a flip.
    fn refresh(&mut self, col: usize, row: usize) {
        let (Some(&v), Some(&surface)) = (
            self.cells.get(row).and_then(|r| r.get(col)),
            self.surface.get(row).and_then(|r| r.get(col)),
        ) else {
            return;
        };
        let now = occupied(v) && !surface.off_surface();
        if now == surface.shown() {
            return;
        }
        self.surface[row][col].set_shown(now);
        if now {
            self.occupied_count += 1;
        } else {
            self.occupied_count = self.occupied_count.saturating_sub(1);
        }
        let change = CellChange {
            cell: Cell::new(col as u16, row as u16),
            occupied: now,
        };
        if self.changes.push(change).is_err() {
            self.overflowed = true;
        }
    }
}

impl<const W: usize, const H: usize> OccupancyGrid<W, H> {
    /// True if one of the 8 cells around (`col`, `row`) is occupied and was hit more than once:
    /// a confirmed structure. (Two lone noisy returns side by side do not protect each other, so
    /// the band of noise around a surface still clears.)
    fn has_occupied_neighbour(&self, col: usize, row: usize) -> bool {
        let (c, r) = (col as i32, row as i32);
        (-1..=1).any(|dr| {
            (-1..=1).any(|dc| (dc, dr) != (0, 0) && self.evidence_hits_at(c + dc, r + dr) >= 2)
        })
    }
}

fn occupied(v: u8) -> bool {
    v & OCCUPIED_BIT != 0
}

/// Range σs either side of a return over which it informs the surface estimates.
const SURFACE_SIGMAS: f32 = 3.0;
/// Farthest beyond a return that it informs the surface estimates, metres. Beyond a wall's near
/// face its returns would teach the far face that the surface lies before it; kept apart by
/// direction, only beams grazing both faces at more than 45° share an estimate, and those cross
/// a 5 cm wall over more than 7 cm. Shorter than 3σ of a far return, it biases the estimate at
/// the surface by +0.4 cm at 4 m (the mean of a Gaussian cut at −1.75σ).
pub const SURFACE_BEHIND_MAX_M: f32 = 0.07;
/// Most cells one return informs (bounds the work whatever the range).
const MAX_SURFACE_CELLS: usize = 64;
/// Range σ whose return carries the full weight [`SURFACE_WEIGHT_SCALE`], metres (the URG's
/// below 1 m); a return with σ weighs (σ_ref/σ)² of it, at least 1.
const SURFACE_SIGMA_REF_M: f32 = 0.01;
/// Weight of the most precise return in a surface estimate.
const SURFACE_WEIGHT_SCALE: f32 = 4.0;
/// Largest total weight of a surface estimate: past it the estimate is a running mean over
/// about the last 32 precise returns (127 from 2 m or farther), so it follows a pose that was
/// corrected.
const SURFACE_WEIGHT_MAX: u8 = 0x7F;
/// Fixed-point units of a surface offset per cell edge: fine enough that a far return moving a
/// mean of total weight [`SURFACE_WEIGHT_MAX`] by 1/128 of its offset is not rounded away.
const SURFACE_UNITS_PER_CELL: f32 = 256.0;
/// Largest departure of four neighbouring surface estimates from one plane for
/// [`OccupancyGrid::surface_near`] to interpolate them, cells.
const SURFACE_MAX_TWIST: f32 = 0.5;
/// Farthest from a cell's centre, along the beams, that a surface estimate may lie and the cell
/// still be on the surface, in surface units (one cell).
const SURFACE_ON: i16 = 256;

/// Directions a surface estimate is kept apart for: a beam heading east, north, west or south
/// (±45°). The two faces of a thin wall are seen by beams heading opposite ways, so each face's
/// estimate is learnt only from its own side's returns, and the far side's returns (which put the
/// surface at the near face, inside the wall) cannot argue it away.
const SURFACE_DIRECTIONS: usize = 4;

/// A cell's surface estimates, one per beam direction ([`SURFACE_DIRECTIONS`]): for the returns
/// whose beams heading that way ended within their range error of the cell, the weighted mean of
/// how far beyond the cell's centre along the beam the return was, in 1/256 cell (positive: the
/// surface lies beyond the cell, seen from the scanner), and its total weight; and whether the
/// cell currently counts as occupied. All zero: nothing seen, not occupied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Surface {
    offset: [i16; SURFACE_DIRECTIONS],
    /// Total weights (7 bits); bit 7 of the first is the cell's occupied flag.
    weight: [u8; SURFACE_DIRECTIONS],
}

impl Surface {
    const SHOWN_BIT: u8 = 0x80;
    const UNSEEN: Self = Self {
        offset: [0; SURFACE_DIRECTIONS],
        weight: [0; SURFACE_DIRECTIONS],
    };

    /// The estimate a beam heading along unit vector `along` (world frame) informs.
    fn direction(along: Point2) -> usize {
        if libm::fabsf(along.x) >= libm::fabsf(along.y) {
            if along.x >= 0.0 {
                0
            } else {
                2
            }
        } else if along.y >= 0.0 {
            1
        } else {
            3
        }
    }

    fn weight(self, k: usize) -> u8 {
        self.weight[k] & !Self::SHOWN_BIT
    }

    fn shown(self) -> bool {
        self.weight[0] & Self::SHOWN_BIT != 0
    }

    fn set_shown(&mut self, shown: bool) {
        self.weight[0] =
            (self.weight[0] & !Self::SHOWN_BIT) | if shown { Self::SHOWN_BIT } else { 0 };
    }

    /// True if every direction that saw returns near this cell puts the surface more than a cell
    /// beyond it (the near half of the band of noisy returns) or short of it (the far half).
    fn off_surface(self) -> bool {
        let mut seen = false;
        for k in 0..SURFACE_DIRECTIONS {
            if self.weight(k) > 0 {
                if (-SURFACE_ON..=SURFACE_ON).contains(&self.offset[k]) {
                    return false;
                }
                seen = true;
            }
        }
        seen
    }

    /// Folds one return `beyond` (surface units) with weight `weight` into direction `k`.
    fn observe(&mut self, k: usize, beyond: f32, weight: u8) {
        let total = self.weight(k);
        let mean = f32::from(self.offset[k]);
        let mean =
            mean + (beyond - mean) * f32::from(weight) / (f32::from(total) + f32::from(weight));
        self.offset[k] = libm::roundf(mean).clamp(-32767.0, 32767.0) as i16;
        let total = total.saturating_add(weight).min(SURFACE_WEIGHT_MAX);
        self.weight[k] = (self.weight[k] & Self::SHOWN_BIT) | total;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type Small = OccupancyGrid<101, 101>;

    fn grid() -> Small {
        Small::new(GridGeometry {
            centre: Point2::new(0.0, 0.0),
            resolution_m: 0.05,
        })
    }

    #[test]
    fn cell_indexing_matches_thesis_convention() {
        let g = grid();
        assert_eq!(g.cell_at(Point2::new(0.0, 0.0)), Some(Cell::new(50, 50)));
        // North is up: a point north of the centre has a smaller row.
        assert_eq!(g.cell_at(Point2::new(0.0, 1.0)), Some(Cell::new(50, 30)));
        assert_eq!(g.cell_at(Point2::new(1.0, 0.0)), Some(Cell::new(70, 50)));
        assert_eq!(g.cell_at(Point2::new(10.0, 0.0)), None);
        let c = Cell::new(12, 77);
        assert_eq!(g.cell_at(g.cell_centre(c)), Some(c));
    }

    /// Fuzz regression (controller target, 2026-12-16): a GP9 fix of about 1e30 m reached
    /// `cell_at` from `Controller::poll` and overflowed `cell_coords`'s add (a panic with
    /// overflow checks, a wrapped coordinate without).
    #[test]
    fn far_points_saturate_off_the_grid() {
        let g = grid();
        for (p, want) in [
            (Point2::new(1e30, 0.0), (i32::MAX, 50)),
            (Point2::new(-1e30, 0.0), (i32::MIN + 50, 50)),
            (Point2::new(0.0, -1e30), (50, i32::MAX)),
            (Point2::new(f32::MAX, f32::MAX), (i32::MAX, i32::MIN + 50)),
            (Point2::new(f32::INFINITY, 0.0), (i32::MAX, 50)),
        ] {
            assert_eq!(g.cell_coords(p), want, "{p:?}");
            assert_eq!(g.cell_at(p), None, "{p:?}");
        }
        // The largest coordinate that does not saturate still maps exactly.
        let far = (i32::MAX - 50) as f32 * 0.05;
        assert!(g.cell_coords(Point2::new(far, 0.0)).0 > i32::MAX - 200);
    }

    #[test]
    fn a_return_marks_its_cell_and_clears_the_way() {
        let mut g = grid();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let rays = [ScanRay {
            beam: 0,
            bearing_rad: 0.0,
            range_m: Some(1.0),
        }];
        g.integrate_scan(
            &pose,
            crate::geometry::consecutive_beams(rays.into_iter()),
            4.0,
        );
        let hit = g.cell_at(Point2::new(1.0, 0.0)).unwrap();
        assert!(g.is_occupied(hit));
        assert_eq!(g.changes().len(), 1);
        let before = g.cell_at(Point2::new(0.5, 0.0)).unwrap();
        assert!(!g.is_occupied(before) && !g.is_unknown(before));
        assert!(g.is_unknown(g.cell_at(Point2::new(0.0, 1.0)).unwrap()));
    }

    #[test]
    fn alternate_beam_marking_follows_the_beam_index_not_the_position() {
        // Beams 0 and 16 of a scan whose beams between were error codes (dropped): both are
        // even, so on the grid's first (even) scan both mark free cells (from the scanner on:
        // every 8th marking beam starts at once). Counting positions instead would have skipped
        // beam 16 as "odd".
        let mut g = grid();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let ray = |beam: u16, bearing_rad: f32| ScanRay {
            beam,
            bearing_rad,
            range_m: Some(2.0),
        };
        g.integrate_scan(&pose, [ray(0, 0.5), ray(16, -0.5)].into_iter(), 4.0);
        for bearing in [0.5f32, -0.5] {
            let p = Point2::new(libm::cosf(bearing), libm::sinf(bearing));
            let cell = g.cell_at(p).unwrap();
            assert!(!g.is_unknown(cell), "beam at {bearing} rad marked nothing");
        }
        // On the grid's second (odd) scan, odd beam 17 marks and even beam 32 does not, although
        // they come first and second.
        let mut g = grid();
        g.integrate_scan(&pose, core::iter::empty(), 4.0);
        g.integrate_scan(&pose, [ray(17, -0.5), ray(32, 0.5)].into_iter(), 4.0);
        let at = |b: f32| {
            g.cell_at(Point2::new(libm::cosf(b), libm::sinf(b)))
                .unwrap()
        };
        assert!(g.is_unknown(at(0.5)));
        assert!(!g.is_unknown(at(-0.5)));
    }

    #[test]
    fn grazing_beams_do_not_erase_a_true_hit_but_see_through_noise() {
        let mut g = grid();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let target = g.cell_at(Point2::new(1.0, 0.0)).unwrap();
        g.integrate_scan(
            &pose,
            crate::geometry::consecutive_beams(
                [ScanRay {
                    beam: 0,
                    bearing_rad: 0.0,
                    range_m: Some(1.0),
                }]
                .into_iter(),
            ),
            4.0,
        );
        // Eight misses through the cell: a hit cell stays occupied (8 ≤ 8·1).
        for _ in 0..8 {
            // The same beam twice: each scan, one of the pair marks free cells.
            let beam = ScanRay {
                beam: 0,
                bearing_rad: 0.0,
                range_m: Some(2.0),
            };
            g.integrate_scan(
                &pose,
                crate::geometry::consecutive_beams([beam, beam].into_iter()),
                4.0,
            );
        }
        assert!(g.is_occupied(target));
        // One more and the single hit is judged noise.
        for _ in 0..1 {
            // The same beam twice: each scan, one of the pair marks free cells.
            let beam = ScanRay {
                beam: 0,
                bearing_rad: 0.0,
                range_m: Some(2.0),
            };
            g.integrate_scan(
                &pose,
                crate::geometry::consecutive_beams([beam, beam].into_iter()),
                4.0,
            );
        }
        assert!(!g.is_occupied(target));
        assert!(g.changes().iter().any(|c| c.cell == target && !c.occupied));
    }

    #[test]
    fn the_end_of_a_thin_wall_is_not_seen_through() {
        let mut g = grid();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        // A wall along the x axis from 1.0 m to 2.0 m, seen once: one hit per cell.
        let wall: heapless::Vec<ScanRay, 32> = (0..21)
            .map(|k| ScanRay {
                beam: 0,
                bearing_rad: 0.0,
                range_m: Some(1.0 + 0.05 * k as f32),
            })
            .collect();
        for ray in wall.iter() {
            g.integrate_scan(
                &pose,
                crate::geometry::consecutive_beams([*ray, *ray].into_iter()),
                4.0,
            );
        }
        let end = g.cell_at(Point2::new(1.0, 0.0)).unwrap();
        assert!(g.is_occupied(end));
        // Beams that graze past the end into the open many times over.
        for _ in 0..30 {
            let beam = ScanRay {
                beam: 0,
                bearing_rad: 0.0,
                range_m: Some(3.0),
            };
            g.integrate_scan(
                &pose,
                crate::geometry::consecutive_beams([beam, beam].into_iter()),
                4.0,
            );
        }
        assert!(g.is_occupied(end), "the wall's end was erased");
    }

    use crate::test_support::Gauss;

    /// One scan from `sensor` of a wall along x = `wall_x` (metres), seen over ±0.2 rad, each range
    /// with a Gaussian error of the URG's σ at its range, cut at 3σ as the datasheet bound.
    fn noisy_wall_scan(g: &mut Fine, sensor: Pose2, wall_x: f32, noise: &mut Gauss) {
        let rays: heapless::Vec<ScanRay, 128> = (-32..=32)
            .map(|k| {
                let bearing_rad = k as f32 * STEP_RAD;
                let range = (wall_x - sensor.position.x) / libm::cosf(sensor.theta + bearing_rad);
                ScanRay {
                    beam: (k + 32) as u16,
                    bearing_rad,
                    range_m: Some(range + noise.range_error_m(range)),
                }
            })
            .collect();
        g.integrate_scan(&sensor, rays.into_iter(), 4.0);
    }

    type Fine = OccupancyGrid<601, 101>;

    fn fine() -> Box<Fine> {
        let mut g = crate::test_support::boxed_zeroed::<Fine>();
        g.reset(GridGeometry {
            centre: Point2::new(3.0, 0.0),
            resolution_m: 0.01,
        });
        g
    }

    /// True if the beam `k` of [`noisy_wall_scan`] from `sensor` has an occupied cell within a
    /// cell of where it meets the wall x = `wall_x` (metres), along the beam.
    fn beam_meets_occupied(g: &Fine, sensor: Pose2, k: i32, wall_x: f32) -> bool {
        let heading = sensor.theta + k as f32 * STEP_RAD;
        let along = Point2::new(libm::cosf(heading), libm::sinf(heading));
        let range = (wall_x - sensor.position.x) / along.x;
        [-0.01f32, 0.0, 0.01].iter().any(|d| {
            g.cell_at(sensor.position + along * (range + d))
                .is_some_and(|c| g.is_occupied(c))
        })
    }

    /// Every occupied cell's distance east of the nearest of `faces` (x, metres), and the number
    /// of cells the evidence alone holds.
    fn occupied_offsets(g: &Fine, faces: &[f32]) -> (std::vec::Vec<f32>, usize) {
        let mut evidence = 0;
        let mut offsets = std::vec::Vec::new();
        for row in 0..101 {
            for col in 0..601 {
                evidence += usize::from(g.is_evidence_at(col, row));
                if g.is_occupied_at(col, row) {
                    let x = g.cell_centre(Cell::new(col as u16, row as u16)).x;
                    let d = faces.iter().map(|f| x - f).fold(f32::MAX, |a, b| {
                        if b.abs() < a.abs() {
                            b
                        } else {
                            a
                        }
                    });
                    offsets.push(d);
                }
            }
        }
        (offsets, evidence)
    }

    #[test]
    fn a_wall_seen_from_far_through_range_noise_is_mapped_as_one_line() {
        // 3.5 m away: σ 3.5 cm, so the returns spread over ±10 cm.
        let mut g = fine();
        let mut noise = Gauss(7);
        let sensor = Pose2::new(0.0, 0.0, 0.0);
        for _ in 0..60 {
            noisy_wall_scan(&mut g, sensor, 3.5, &mut noise);
        }
        let (offsets, evidence) = occupied_offsets(&g, &[3.5]);
        for d in &offsets {
            assert!(d.abs() <= 0.025, "occupied {d:+.3} m off the wall");
        }
        // The evidence keeps the noise's band (the matcher reads it) ...
        assert!(
            evidence >= 3 * offsets.len(),
            "{evidence} evidence cells, {} occupied",
            offsets.len()
        );
        // ... and every beam finds the wall's line where it meets the wall (beams past ±22 meet
        // it off this 1 m tall grid).
        for k in -22..=22 {
            assert!(beam_meets_occupied(&g, sensor, k, 3.5), "beam {k}");
        }
    }

    #[test]
    fn surface_estimates_say_how_far_a_wall_is_along_the_beam() {
        // 1.5 m away (σ 1.5 cm) the beams are under a cell apart: every cell near the wall has
        // estimates.
        let mut g = fine();
        let mut noise = Gauss(3);
        let sensor = Pose2::new(2.0, 0.0, 0.0);
        for _ in 0..40 {
            noisy_wall_scan(&mut g, sensor, 3.5, &mut noise);
        }
        // Sub-cell precision, and the distance falls by about a metre per metre eastwards. (Each
        // estimate is a mean of noisy returns, ±3 mm here, so neighbouring cells' differ by that
        // much: over one 1 cm cell the gradient tilts by up to 0.4.)
        for (x, y) in [(3.492f32, 0.005f32), (3.497, -0.012), (3.506, 0.031)] {
            let (beyond, gradient) = g
                .surface_near(Point2::new(x, y), Point2::new(1.0, 0.0), 4)
                .expect("estimates near the wall");
            assert!((beyond - (3.5 - x)).abs() < 0.005, "at {x}: {beyond}");
            assert!(
                (gradient.x + 1.0).abs() < 0.3 && gradient.y.abs() < 0.5,
                "{gradient:?}"
            );
        }
        // For beams heading west nothing was seen; far from the wall nothing either.
        assert!(g
            .surface_near(Point2::new(3.5, 0.0), Point2::new(-1.0, 0.0), 1)
            .is_none());
        assert!(g
            .surface_near(Point2::new(3.0, 0.0), Point2::new(1.0, 0.0), 1)
            .is_none());
    }

    #[test]
    fn a_thin_wall_seen_from_both_sides_keeps_both_faces() {
        // A 5 cm wall, x = 3.0..3.05 m, seen through noise from 2 m on either side in turn: each
        // side's returns, carried beyond its face, put the far face inside the wall.
        let mut g = fine();
        let mut noise = Gauss(11);
        let west = Pose2::new(1.0, 0.0, 0.0);
        let east = Pose2::new(5.05, 0.0, core::f32::consts::PI);
        for _ in 0..40 {
            noisy_wall_scan(&mut g, west, 3.0, &mut noise);
            noisy_wall_scan(&mut g, east, 3.05, &mut noise);
        }
        for k in -32..=32 {
            assert!(beam_meets_occupied(&g, west, k, 3.0), "west face, beam {k}");
            assert!(
                beam_meets_occupied(&g, east, k, 3.05),
                "east face, beam {k}"
            );
        }
        let (offsets, _) = occupied_offsets(&g, &[3.0, 3.05]);
        for d in &offsets {
            assert!(d.abs() <= 0.025, "occupied {d:+.3} m off a face");
        }
    }

    #[test]
    fn segments_are_clipped_to_the_grid_whatever_their_length() {
        let g = grid();
        // The 101-cell grid of 5 cm spans ±2.525 m.
        let (a, b) = g
            .clip_segment(Point2::new(-1e4, 0.5), Point2::new(1e4, 0.5))
            .unwrap();
        assert!(
            (a.x + 2.525).abs() < 1e-3 && (b.x - 2.525).abs() < 1e-3,
            "{a:?} {b:?}"
        );
        assert!((a.y - 0.5).abs() < 1e-3 && (b.y - 0.5).abs() < 1e-3);
        // At 1e20 m no float locates the line to the metre: whatever is found lies on the grid.
        for (a, b) in [
            (Point2::new(-1e20, 1e20), Point2::new(1e20, -1e20)),
            (Point2::new(-1e20, 0.0), Point2::new(1e20, 0.0)),
            (Point2::new(0.0, 0.0), Point2::new(f32::MAX, f32::MAX)),
        ] {
            if let Some((a, b)) = g.clip_segment(a, b) {
                assert!(
                    g.cell_at(a).is_some() && g.cell_at(b).is_some(),
                    "{a:?} {b:?}"
                );
            }
        }
        // Inside stays as it is; wholly outside or not finite is nothing.
        let inside = (Point2::new(-1.0, 0.5), Point2::new(1.0, -0.5));
        assert_eq!(g.clip_segment(inside.0, inside.1), Some(inside));
        assert_eq!(
            g.clip_segment(Point2::new(3.0, 3.0), Point2::new(1e20, 3.0)),
            None
        );
        assert_eq!(
            g.clip_segment(Point2::new(f32::NAN, 0.0), Point2::new(0.0, 0.0)),
            None
        );
    }

    #[test]
    fn self_hits_and_off_grid_points_are_dropped() {
        let mut g = grid();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let rays = [
            // 3 cm behind the lens, beside it: the robot's own body.
            ScanRay {
                beam: 0,
                bearing_rad: 1.9,
                range_m: Some(0.1),
            },
            ScanRay {
                beam: 0,
                bearing_rad: 0.0,
                range_m: Some(30.0),
            },
        ];
        g.integrate_scan(
            &pose,
            crate::geometry::consecutive_beams(rays.into_iter()),
            4.0,
        );
        assert_eq!(g.occupied_count(), 0);
    }
}
