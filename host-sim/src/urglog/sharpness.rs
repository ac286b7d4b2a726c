//! Figures of merit for a map with no ground truth: how thin its walls are and whether the same
//! wall lands in the same place when the robot sees it again.
//!
//! **Wall thickness.** For every occupied cell, the occupied cells whose centres lie within
//! [`WALL_WINDOW_M`] (15 cm) of its centre are taken as a local patch of wall, with each cell as a
//! uniform square of side `s` (the cell size). The patch's covariance has eigenvalues
//! λ_max ≥ λ_min; λ_min is the variance across the wall's principal direction. A band of width
//! `w` filled uniformly has variance w²/12 across it, so the thickness is
//! `w = sqrt(12·λ_min + s²)` (the `s²` is each square's own spread: a wall one cell thick
//! measures exactly `s`). This is exact for a wall smeared evenly across a band (many copies
//! drifting apart, as odometry draws a wall seen over and over); two distinct thin copies a
//! distance `d` apart measure `sqrt(3·d² + s²)` (17.4 cm for `d` = 10 cm at 2 cm cells). Bands
//! wider than the window (30 cm across) are underestimated. Cells with fewer than
//! [`MIN_PATCH_CELLS`] occupied cells in their window (specks, not walls) are not measured. The
//! figure is the mean over measured cells (the median too); corners count like any other cell,
//! so a perfect map of a room with corners still measures a little over `s`.
//!
//! **Consistency.** The scans of the log's first half of lines and those of its second half are
//! mapped into two separate grids (from the same poses as the whole map). Of the second half's
//! occupied cells that the first half also observed (not unknown there), the fraction that have
//! a first-half occupied cell within [`CONSISTENCY_TOLERANCE_M`] (3 cm, centre to centre) is the
//! consistency: 1 when revisited walls land where they were, lower as drift moves them.

use rota_firmware::map::OccupancyGrid;

/// Radius of the patch of wall around a cell, metres.
pub const WALL_WINDOW_M: f64 = 0.15;
/// Fewest occupied cells a patch needs to be measured (the cell itself included).
pub const MIN_PATCH_CELLS: usize = 5;
/// Distance within which a second-half wall cell counts as matching the first half, metres.
pub const CONSISTENCY_TOLERANCE_M: f64 = 0.03;

/// The figures of one map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sharpness {
    /// Occupied cells of the whole map.
    pub occupied_cells: u32,
    /// Cell edge, metres.
    pub cell_m: f64,
    /// Wall thickness statistics.
    pub walls: WallThickness,
    /// The first-half / second-half agreement.
    pub consistency: Consistency,
}

/// Wall thickness across the local principal direction (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallThickness {
    /// Mean thickness, metres (0 if no cell was measured).
    pub mean_m: f64,
    /// Median thickness, metres (0 if no cell was measured).
    pub median_m: f64,
    /// Occupied cells measured (with at least [`MIN_PATCH_CELLS`] in their window).
    pub cells_measured: u32,
}

/// Agreement of the two halves' maps (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Consistency {
    /// Fraction (0..=1) of the compared second-half cells with a first-half wall within the
    /// tolerance; `None` if no cell could be compared.
    pub fraction: Option<f64>,
    /// Second-half occupied cells compared (those the first half observed).
    pub cells_compared: u32,
}

/// All figures of a map, given its whole-log grid and its two halves' grids.
pub fn measure<const W: usize, const H: usize>(
    grid: &OccupancyGrid<W, H>,
    first_half: &OccupancyGrid<W, H>,
    second_half: &OccupancyGrid<W, H>,
) -> Sharpness {
    Sharpness {
        occupied_cells: grid.occupied_count(),
        cell_m: f64::from(grid.resolution_m()),
        walls: wall_thickness(grid),
        consistency: consistency(first_half, second_half, CONSISTENCY_TOLERANCE_M),
    }
}

/// Occupancy as a flat bitmap, row-major.
fn bitmap<const W: usize, const H: usize>(grid: &OccupancyGrid<W, H>) -> Vec<bool> {
    let mut occ = vec![false; W * H];
    for c in grid.occupied_cells() {
        occ[c.row as usize * W + c.col as usize] = true;
    }
    occ
}

/// Cell offsets (columns, rows) within `radius_m` of a cell's centre, for cells of `cell_m`.
fn disc_offsets(radius_m: f64, cell_m: f64) -> Vec<(i32, i32)> {
    let r = (radius_m / cell_m + 1e-9).floor() as i32;
    let r2 = (radius_m / cell_m).powi(2) + 1e-9;
    let mut v = Vec::new();
    for dr in -r..=r {
        for dc in -r..=r {
            if f64::from(dc * dc + dr * dr) <= r2 {
                v.push((dc, dr));
            }
        }
    }
    v
}

/// Wall thickness of `grid` (see the module docs).
pub fn wall_thickness<const W: usize, const H: usize>(grid: &OccupancyGrid<W, H>) -> WallThickness {
    let s = f64::from(grid.resolution_m());
    let occ = bitmap(grid);
    let offsets = disc_offsets(WALL_WINDOW_M, s);
    let mut widths = Vec::new();
    for cell in grid.occupied_cells() {
        let (c0, r0) = (i32::from(cell.col), i32::from(cell.row));
        let (mut n, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0usize, 0.0, 0.0, 0.0, 0.0, 0.0);
        for &(dc, dr) in &offsets {
            let (c, r) = (c0 + dc, r0 + dr);
            if c < 0 || r < 0 || c as usize >= W || r as usize >= H {
                continue;
            }
            if occ[r as usize * W + c as usize] {
                let (x, y) = (f64::from(dc) * s, f64::from(dr) * s);
                n += 1;
                sx += x;
                sy += y;
                sxx += x * x;
                syy += y * y;
                sxy += x * y;
            }
        }
        if n < MIN_PATCH_CELLS {
            continue;
        }
        let k = n as f64;
        let (mx, my) = (sx / k, sy / k);
        let (a, b, d) = (sxx / k - mx * mx, sxy / k - mx * my, syy / k - my * my);
        let lambda_min = 0.5 * (a + d) - (0.25 * (a - d).powi(2) + b * b).sqrt();
        widths.push((12.0 * lambda_min.max(0.0) + s * s).sqrt());
    }
    if widths.is_empty() {
        return WallThickness {
            mean_m: 0.0,
            median_m: 0.0,
            cells_measured: 0,
        };
    }
    let mean_m = widths.iter().sum::<f64>() / widths.len() as f64;
    widths.sort_by(f64::total_cmp);
    let m = widths.len();
    let median_m = if m % 2 == 1 {
        widths[m / 2]
    } else {
        0.5 * (widths[m / 2 - 1] + widths[m / 2])
    };
    WallThickness {
        mean_m,
        median_m,
        cells_measured: m as u32,
    }
}

/// Consistency of `second` with `first` at `tolerance_m` (see the module docs).
pub fn consistency<const W: usize, const H: usize>(
    first: &OccupancyGrid<W, H>,
    second: &OccupancyGrid<W, H>,
    tolerance_m: f64,
) -> Consistency {
    let occ = bitmap(first);
    let offsets = disc_offsets(tolerance_m, f64::from(first.resolution_m()));
    let (mut compared, mut matched) = (0u32, 0u32);
    for cell in second.occupied_cells() {
        if first.is_unknown(cell) {
            continue;
        }
        compared += 1;
        let (c0, r0) = (i32::from(cell.col), i32::from(cell.row));
        let hit = offsets.iter().any(|&(dc, dr)| {
            let (c, r) = (c0 + dc, r0 + dr);
            c >= 0
                && r >= 0
                && (c as usize) < W
                && (r as usize) < H
                && occ[r as usize * W + c as usize]
        });
        if hit {
            matched += 1;
        }
    }
    Consistency {
        fraction: (compared > 0).then(|| f64::from(matched) / f64::from(compared)),
        cells_compared: compared,
    }
}
