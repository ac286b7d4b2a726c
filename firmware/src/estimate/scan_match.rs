//! Scan-to-map matching: where must the robot be for this scan to lie on the map built so far?
//!
//! An iterative closest-line search (point-to-line ICP over the occupancy grid, solved by
//! Gauss–Newton, in the spirit of Hector SLAM's optimisation on the map itself rather than on a
//! second scan). For each scan return, projected from the current guess:
//! 0. where the grid's surface estimates (a truncated signed distance along the beams, one per
//!    beam direction: [`crate::map::grid`]) around the return are all there, agree on one plane
//!    and the return is at least [`MatchConfig::surface_min_range_m`] away, the line is their
//!    zero crossing: the noise of every return that built them averages out there, which the
//!    band of occupied cells below only approximates (7 x 5 m room mapped through noise: 0.8 cm
//!    against 2.9 cm; datasheet noise, 111 missions: `pose_error_m_max` median 0.077 → 0.040 m).
//!    Only the estimates of beams heading the way this one does are read, so the far face of a
//!    thin wall, seen from its other side, is never matched. Otherwise:
//! 1. the nearest occupied fine cell within [`MatchConfig::search_radius_m`] is found by a bounded
//!    window walk over the grid;
//! 2. the occupied cells within [`fit_cells`] of it are fitted with a line (centroid and
//!    principal direction). A wall smeared over several cells by range noise still has its centre
//!    line there, so the residual is the point's distance to that line along its normal, with
//!    sub-cell precision. Where the cells form no line (a post, a corner) the residual is the
//!    vector to the nearest cell. Only the surface the return can have hit counts: the band's
//!    middle is looked for within the return's own ±3σ and only in the band the nearest cell
//!    belongs to, and a line lying behind the return (seen from the scanner) by more than its
//!    3σ projected on the line's normal plus two cells is a surface hidden behind it (the far
//!    face of a thin wall, mapped from its other side) and is not associated. Without this a
//!    10 cm corridor wall pulled the pose 5 cm towards its middle each time the robot passed to
//!    its other side (`pose_error_m_max` 0.23–0.30 m in the generated corridors, 0.09–0.16 m
//!    with it, seeds 1–3);
//! 3. the 3 x 3 normal equations over all points (Huber-weighted, each return by its own range
//!    σ) give a pose step, only in the directions the scan constrains; after
//!    [`MatchConfig::iterations`] steps association is redone from the new pose, up to
//!    [`MatchConfig::association_rounds`] times.
//!
//! The result carries a covariance (residual variance times the inverse information), so a
//! corridor that only fixes the robot across its axis says so and the estimator keeps odometry
//! along it. A match with too few associated points, too few inliers or a step larger than the
//! search could justify is refused: a bad match must never move the pose.
//!
//! Work is bounded by the scan's size, the round count and the windows: at most
//! `STEPS / stride · rounds · ((2R+1)² + (2F+1)²)` cell reads, independent of the pose's magnitude (a pose
//! off the grid simply finds nothing).

use crate::geometry::ScanRay;
use crate::geometry::{Point2, Pose2};
use crate::map::OccupancyGrid;
use nalgebra::{Matrix2, Matrix3, Vector3};

/// Most points matched per scan.
const MAX_POINTS: usize = 400;
/// Largest half-size of the line-fit window, cells.
const MAX_FIT_CELLS: i32 = 16;
/// Largest half-length of the strip across a wall that finds its middle, cells.
const MAX_BAND_CELLS: i32 = 16;
/// Half-length of that strip in units of the return's own range σ.
const BAND_SIGMAS: f32 = 3.0;
/// How far behind a return, across the mapped line and in the return's range σ (projected on
/// the line's normal), the line may lie and still be the surface it hit (plus two cells).
const OCCLUDED_SIGMAS: f32 = 3.0;

/// Matching parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchConfig {
    /// Farthest a return may lie from the nearest mapped obstacle to be associated with it,
    /// metres. Bounds how far off the guess may be.
    pub search_radius_m: f32,
    /// Returns nearer than this to the sensor are not matched, metres.
    pub min_range_m: f32,
    /// Returns farther than this are not matched (their range error grows with range), metres.
    pub max_range_m: f32,
    /// Every `stride`-th beam is matched.
    pub stride: usize,
    /// Gauss–Newton iterations per association round.
    pub iterations: u8,
    /// Times the returns are associated with the map (from the pose found so far).
    pub association_rounds: u8,
    /// Residual beyond which a point's weight falls off (Huber), metres.
    pub huber_m: f32,
    /// Fewest associated points for a match.
    pub min_points: u16,
    /// Smallest share of the candidate returns that must be associated (0..1).
    pub min_inlier_share: f32,
    /// Largest correction a match may make, metres and radians.
    pub max_step_m: f32,
    /// Largest heading correction a match may make, radians.
    pub max_step_rad: f32,
    /// Floor of the per-point residual σ used for the covariance, metres (the map's own blur).
    pub min_sigma_m: f32,
    /// Half-size of the square of cells around the nearest occupied cell that the local line is
    /// fitted to, metres: wider than a wall's band of noisy returns, so the fit finds its middle.
    pub fit_radius_m: f32,
    /// Half-length of the strip across a wall in which the middle of its band of noisy returns is
    /// found, metres (about the URG's 3σ at 4 m; 0 keeps the fitted line).
    pub band_radius_m: f32,
    /// Smallest position variance a match may claim per axis, m².
    pub min_position_var_m2: f32,
    /// Smallest heading variance a match may claim, rad² (so the AHRS keeps a say).
    pub min_heading_var_rad2: f32,
    /// Least weight each of the four surface estimates around a return must have for the return
    /// to be matched to their zero crossing rather than to the occupied cells (4 is one return
    /// from within 1 m, 1 one from 2 m or farther); 0 never uses them.
    pub surface_min_weight: u8,
    /// Returns nearer than this are matched to the occupied cells, not to the surface estimates,
    /// metres: near the scanner one cell is crossed by beams over a wide fan of angles, and a
    /// distance along the beam averaged over them bends the estimates' gradient.
    pub surface_min_range_m: f32,
}

impl Default for MatchConfig {
    fn default() -> Self {
        Self {
            search_radius_m: 0.08,
            min_range_m: 0.1,
            max_range_m: 4.0,
            stride: 2,
            iterations: 1,
            association_rounds: 5,
            huber_m: 0.02,
            min_points: 40,
            min_inlier_share: 0.4,
            max_step_m: 0.15,
            max_step_rad: 0.05,
            min_sigma_m: 0.01,
            fit_radius_m: 0.03,
            band_radius_m: 0.1,
            min_position_var_m2: 0.003 * 0.003,
            // 0.57°: the AHRS (±1°, 3σ) keeps a say; at 0.17° runs of matches turned the
            // estimate by 0.1° a scan along the map's own heading errors (heading p95 1.05°,
            // 0.57° with this floor; pose p95 0.12 → 0.11 m).
            min_heading_var_rad2: 0.01 * 0.01,
            surface_min_weight: 4,
            surface_min_range_m: 1.0,
        }
    }
}

/// Why a match was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatchError {
    /// Fewer returns found a mapped obstacle than [`MatchConfig::min_points`] (an empty or
    /// unfamiliar map).
    TooFewPoints,
    /// Too small a share of the returns found a mapped obstacle.
    TooFewInliers,
    /// The normal equations were singular (nothing constrains the pose).
    Degenerate,
    /// The correction exceeded [`MatchConfig::max_step_m`] or [`MatchConfig::max_step_rad`].
    StepTooLarge,
}

impl core::fmt::Display for MatchError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::TooFewPoints => "too few returns near mapped obstacles",
            Self::TooFewInliers => "too small a share of returns near mapped obstacles",
            Self::Degenerate => "the scan does not constrain the pose",
            Self::StepTooLarge => "the correction is larger than the search allows",
        })
    }
}

impl core::error::Error for MatchError {}

/// A successful match.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchResult {
    /// The robot pose that puts the scan on the map, world frame (metres, radians).
    pub pose: Pose2,
    /// Its covariance over (x, y, θ): m², m·rad, rad².
    pub covariance: Matrix3<f32>,
    /// Returns associated with a mapped obstacle in the last iteration.
    pub points: u16,
    /// Root-mean-square residual of the associated returns, metres.
    pub rms_m: f32,
}

/// Matches scans against an occupancy grid (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanMatcher {
    config: MatchConfig,
}

impl ScanMatcher {
    /// A matcher with `config`.
    pub const fn new(config: MatchConfig) -> Self {
        Self { config }
    }

    /// The parameters.
    pub fn config(&self) -> &MatchConfig {
        &self.config
    }

    /// Finds the robot pose near `guess` at which `rays` (scanner frame; the scanner sits at
    /// `mount` in the robot frame) best fit `grid`.
    pub fn match_scan<const W: usize, const H: usize>(
        &self,
        grid: &OccupancyGrid<W, H>,
        guess: &Pose2,
        mount: &Pose2,
        rays: impl Iterator<Item = ScanRay>,
    ) -> Result<MatchResult, MatchError> {
        let c = &self.config;
        // Scan points in the robot frame.
        let mut points: heapless::Vec<(Point2, f32), MAX_POINTS> = heapless::Vec::new();
        for (i, ray) in rays.enumerate() {
            if i % c.stride.max(1) != 0 {
                continue;
            }
            let Some(r) = ray.range_m else { continue };
            if !(r >= c.min_range_m && r <= c.max_range_m) {
                continue;
            }
            let local = Point2::new(
                r * libm::cosf(ray.bearing_rad),
                r * libm::sinf(ray.bearing_rad),
            );
            // The URG's range error grows with range (±3 % beyond 1 m): far returns say less.
            let sigma = crate::drivers::urg::range_sigma_m(r).max(c.min_sigma_m);
            if points.push((mount.transform(local), sigma)).is_err() {
                break;
            }
        }
        if points.len() < usize::from(c.min_points) {
            return Err(MatchError::TooFewPoints);
        }
        let (pose, normal) = self.refine(grid, *guess, mount.position, &points)?;
        if (normal.points as f32) < c.min_inlier_share * points.len() as f32 {
            return Err(MatchError::TooFewInliers);
        }
        let moved = pose.position - guess.position;
        let turned = crate::geometry::wrap_angle(pose.theta - guess.theta);
        if !(moved.norm() <= c.max_step_m && turned.abs() <= c.max_step_rad) {
            return Err(MatchError::StepTooLarge);
        }
        let dof = (normal.rows as f32 - 3.0).max(1.0) / normal.rows.max(1) as f32;
        let rms = libm::sqrtf(normal.sq_sum / normal.rows.max(1) as f32);
        // Residual variance per unit weight (the weights already carry each return's σ); a
        // well-fitting scan is still no better than the map's cells allow.
        let per_unit = normal.weighted_sq_sum / (normal.weight_sum.max(1e-12) * dof);
        let sigma2 = per_unit.max(c.min_sigma_m * c.min_sigma_m);
        let mut covariance = covariance(&normal.h, sigma2).ok_or(MatchError::Degenerate)?;
        // However well the returns fit, the map they fit is no better than its cells and its
        // own errors: a match is never worth more than this.
        covariance[(0, 0)] = covariance[(0, 0)].max(c.min_position_var_m2);
        covariance[(1, 1)] = covariance[(1, 1)].max(c.min_position_var_m2);
        covariance[(2, 2)] = covariance[(2, 2)].max(c.min_heading_var_rad2);
        if !covariance.iter().all(|v| v.is_finite()) {
            return Err(MatchError::Degenerate);
        }
        Ok(MatchResult {
            pose,
            covariance,
            points: normal.points,
            rms_m: rms,
        })
    }

    /// Gauss–Newton from `start`: the refined pose and the last normal equations.
    fn refine<const W: usize, const H: usize>(
        &self,
        grid: &OccupancyGrid<W, H>,
        start: Pose2,
        sensor: Point2,
        points: &[(Point2, f32)],
    ) -> Result<(Pose2, Normal), MatchError> {
        let c = &self.config;
        let mut pose = start;
        let mut last = None;
        // Association (the expensive part: a window walk per return) is redone only a few times;
        // between, Gauss–Newton iterates on fixed lines, as the lines do not move with the pose.
        let mut assoc: heapless::Vec<Option<Association>, MAX_POINTS> = heapless::Vec::new();
        'rounds: for _ in 0..c.association_rounds.max(1) {
            self.associate_all(grid, &pose, sensor, points, &mut assoc);
            for iteration in 0..c.iterations.max(1) {
                let normal = normal_equations(c, &pose, points, &assoc);
                if normal.points < c.min_points {
                    return Err(MatchError::TooFewPoints);
                }
                let step = solve(&normal.h, &normal.g).ok_or(MatchError::Degenerate)?;
                pose = Pose2 {
                    position: pose.position + Point2::new(step.x, step.y),
                    theta: crate::geometry::wrap_angle(pose.theta + step.z),
                };
                let done = step.x.abs() < 1e-4 && step.y.abs() < 1e-4 && step.z.abs() < 1e-5;
                let first = last.is_none() || iteration == 0;
                last = Some(normal);
                if done {
                    // Converged: a step that small from fresh associations ends the search;
                    // otherwise associate again from here.
                    if first {
                        break 'rounds;
                    }
                    continue 'rounds;
                }
            }
        }
        last.map(|n| (pose, n)).ok_or(MatchError::TooFewPoints)
    }

    /// Associates every point with the map from `pose` (`None` where no obstacle is near);
    /// `sensor` is the scanner's position in the robot frame, metres.
    fn associate_all<const W: usize, const H: usize>(
        &self,
        grid: &OccupancyGrid<W, H>,
        pose: &Pose2,
        sensor: Point2,
        points: &[(Point2, f32)],
        out: &mut heapless::Vec<Option<Association>, MAX_POINTS>,
    ) {
        let c = &self.config;
        let res = grid.resolution_m();
        let radius_cells = libm::ceilf(c.search_radius_m / res) as i32;
        let fit_cells = (libm::ceilf(c.fit_radius_m / res) as i32).clamp(1, MAX_FIT_CELLS);
        out.clear();
        let origin = pose.transform(sensor);
        for &(local, sigma) in points {
            let p = pose.transform(local);
            // The strip that finds the middle of a surface's band spans this return's own
            // range error (a surface's returns scatter ±3σ about it), not more: a wider one
            // reaches the far face of a thin wall, which the sensor cannot see, and puts the
            // surface between the two faces (a 10 cm wall seen from both sides moved the pose
            // 5 cm towards its middle every time the robot passed it).
            if c.surface_min_weight > 0 {
                if let Some(line) = surface_line(grid, origin, p, sigma, c) {
                    let _ = out.push(Some(line));
                    continue;
                }
            }
            let band_m = (BAND_SIGMAS * sigma).min(c.band_radius_m);
            let band_cells = (libm::ceilf(band_m / res) as i32).clamp(0, MAX_BAND_CELLS);
            let _ = out.push(associate(
                grid,
                Beam {
                    origin,
                    end: p,
                    sigma_m: sigma,
                },
                radius_cells,
                c.search_radius_m,
                fit_cells,
                band_cells,
            ));
        }
    }
}

/// Sums the weighted normal equations of `points` against their associations from `pose`.
fn normal_equations(
    c: &MatchConfig,
    pose: &Pose2,
    points: &[(Point2, f32)],
    assoc: &[Option<Association>],
) -> Normal {
    let mut n = Normal::default();
    for (&(local, sigma), a) in points.iter().zip(assoc) {
        let Some(a) = a else { continue };
        let p = pose.transform(local);
        // d p / d θ: the point swings about the robot centre.
        let arm = p - pose.position;
        let dtheta = Point2::new(-arm.y, arm.x);
        // Residuals in units of the return's own σ, Huber beyond `huber_m` of it; the sums
        // are scaled back to metres by the smallest σ so the covariance stays in m², rad².
        let scale = c.min_sigma_m / sigma;
        let mut add_row = |e: f32, jx: f32, jy: f32, jt: f32| {
            let huber = c.huber_m.max(sigma);
            let w = if e.abs() <= huber {
                1.0
            } else {
                huber / e.abs()
            } * scale
                * scale;
            let j = Vector3::new(jx, jy, jt);
            n.h += j * j.transpose() * w;
            n.g += j * (w * e);
            n.sq_sum += e * e;
            n.weighted_sq_sum += w * e * e;
            n.weight_sum += w;
            n.rows += 1;
        };
        match *a {
            Association::Line { normal, offset } => {
                let e = normal.dot(p) - offset;
                add_row(e, normal.x, normal.y, normal.dot(dtheta));
            }
            Association::Point(q) => {
                let d = p - q;
                add_row(d.x, 1.0, 0.0, dtheta.x);
                add_row(d.y, 0.0, 1.0, dtheta.y);
            }
        }
        n.points += 1;
    }
    n
}

impl Default for ScanMatcher {
    fn default() -> Self {
        Self::new(MatchConfig::default())
    }
}

/// Sums of the Gauss–Newton normal equations `h · step = −g`.
#[derive(Default)]
struct Normal {
    h: Matrix3<f32>,
    g: Vector3<f32>,
    sq_sum: f32,
    weighted_sq_sum: f32,
    weight_sum: f32,
    rows: u32,
    points: u16,
}

/// Information below which a direction of the pose counts as unconstrained: about as much as a
/// handful of returns on a surface facing that way give (each contributes up to 1).
const MIN_INFORMATION: f32 = 1.0;
/// ... or below this share of the best-constrained direction's.
const MIN_INFORMATION_SHARE: f32 = 0.02;
/// Variance given to an unconstrained direction (m² or rad²): the filter keeps odometry there.
const UNCONSTRAINED_VARIANCE: f32 = 1.0;

/// The eigen-directions of the information `h` (unit vectors, in (x, y, θ)), each with its
/// information if the scan constrains it, or `None` if not: below [`MIN_INFORMATION`] or
/// [`MIN_INFORMATION_SHARE`] of the best-constrained one. `None` overall for an unusable `h`.
fn directions(h: &Matrix3<f32>) -> Option<[(Vector3<f32>, Option<f32>); 3]> {
    let eig = h.symmetric_eigen();
    let top = eig.eigenvalues.max();
    if !top.is_finite() || top <= 0.0 {
        return None;
    }
    Some(core::array::from_fn(|i| {
        let l = eig.eigenvalues[i];
        let constrained = l >= MIN_INFORMATION && l >= MIN_INFORMATION_SHARE * top;
        (
            eig.eigenvectors.column(i).into_owned(),
            constrained.then_some(l),
        )
    }))
}

/// Solves `h · x = −g` in the directions the scan constrains only (degeneracy-aware
/// Gauss–Newton): in a corridor the walls fix the robot across it and say nothing along it, and
/// a step along the axis from the residuals' noise would be a made-up correction.
fn solve(h: &Matrix3<f32>, g: &Vector3<f32>) -> Option<Vector3<f32>> {
    let mut x = Vector3::zeros();
    for (v, info) in directions(h)? {
        if let Some(l) = info {
            x -= v * (v.dot(g) / l);
        }
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// The covariance of the solution `sigma2 · h⁻¹` in the constrained directions, and
/// [`UNCONSTRAINED_VARIANCE`] in the others.
fn covariance(h: &Matrix3<f32>, sigma2: f32) -> Option<Matrix3<f32>> {
    let mut c = Matrix3::zeros();
    for (v, info) in directions(h)? {
        let var = info.map_or(UNCONSTRAINED_VARIANCE, |l| sigma2 / l);
        c += v * v.transpose() * var;
    }
    Some(c)
}

/// The surface the grid's surface estimates put near the return `p` seen from `origin` (world,
/// metres), as the line through the nearest point of their zero crossing, or `None` where they
/// say nothing clear (too little weight, no gradient, or farther than the return's range error
/// plus the search radius).
fn surface_line<const W: usize, const H: usize>(
    grid: &OccupancyGrid<W, H>,
    origin: Point2,
    p: Point2,
    sigma: f32,
    c: &MatchConfig,
) -> Option<Association> {
    let ray = p - origin;
    let len = ray.norm();
    if len.is_nan() || len < c.surface_min_range_m {
        return None;
    }
    let (beyond, gradient) = grid.surface_near(p, ray * (1.0 / len), c.surface_min_weight)?;
    let slope = gradient.norm();
    // Along the beam the distance falls by 1 per metre towards the surface (1/cos of the angle
    // where the beam meets it obliquely); much less is the flat of a cut-off window, much more a
    // beam grazing the surface, whose distance along it says little.
    if !(0.5..=3.0).contains(&slope) || beyond.abs() > BAND_SIGMAS * sigma + c.search_radius_m {
        return None;
    }
    // The distance decreases towards the surface: the normal points from p to it, and the
    // surface lies `beyond / slope` away across it.
    let normal = gradient * (-1.0 / slope);
    Some(Association::Line {
        normal,
        offset: normal.dot(p) + beyond / slope,
    })
}

/// What a point was associated with.
#[derive(Clone, Copy)]
enum Association {
    /// The local line `normal · p = offset` (unit normal).
    Line { normal: Point2, offset: f32 },
    /// The nearest occupied cell's centre (no line there).
    Point(Point2),
}

/// One return to associate: where the scanner was and where the return ended, world frame
/// (metres), and the return's range σ (metres).
#[derive(Clone, Copy)]
struct Beam {
    origin: Point2,
    end: Point2,
    sigma_m: f32,
}

/// The map feature nearest the return `beam.end`: the line through the occupied cells around the
/// nearest occupied cell within `radius_cells` (and `radius_m`), or that cell alone. `None` if
/// there is none, or if that line lies farther behind the return than the return's range error
/// allows: that is a surface the return's own surface hides (the far face of a thin wall, seen
/// from the other side), not the one it hit.
fn associate<const W: usize, const H: usize>(
    grid: &OccupancyGrid<W, H>,
    beam: Beam,
    radius_cells: i32,
    radius_m: f32,
    fit_cells: i32,
    band_cells: i32,
) -> Option<Association> {
    let p = beam.end;
    let (pc, pr) = grid.cell_coords(p);
    let res = grid.resolution_m();
    // Cell coordinates of a point off the grid may be huge: nothing to find there.
    let span = (W.max(H) as i32).saturating_add(radius_cells);
    if pc < -radius_cells || pr < -radius_cells || pc > span || pr > span {
        return None;
    }
    // Square rings outward from the point's cell; a cell on ring k is at least k cells away, so
    // once the best found is nearer than the next ring the search is over (usually after a ring
    // or two, not the whole window).
    let mut best: Option<(i32, i32, f32)> = None;
    for k in 0..=radius_cells {
        if best.is_some_and(|(_, _, b)| b < ((k * k) as f32)) {
            break;
        }
        let mut visit = |col: i32, r: i32| {
            if grid.is_evidence_at(col, r) {
                let (dc, dr) = ((col - pc) as f32, (r - pr) as f32);
                let d2 = dc * dc + dr * dr;
                if best.is_none_or(|(_, _, b)| d2 < b) {
                    best = Some((col, r, d2));
                }
            }
        };
        if k == 0 {
            visit(pc, pr);
            continue;
        }
        for i in -k..=k {
            visit(pc + i, pr - k);
            visit(pc + i, pr + k);
        }
        for i in -k + 1..k {
            visit(pc - k, pr + i);
            visit(pc + k, pr + i);
        }
    }
    let (bc, br, _) = best?;
    let centre_of = |col: i32, r: i32| {
        grid.cell_centre(crate::map::Cell::new(
            col.clamp(0, u16::MAX as i32) as u16,
            r.clamp(0, u16::MAX as i32) as u16,
        ))
    };
    let q = centre_of(bc, br);
    if q.distance(p) > radius_m + res {
        return None;
    }

    // Local line fit: centroid and scatter of the occupied cells around q, in cell units
    // relative to q (small numbers, no cancellation).
    let (mut n, mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0f32, 0.0, 0.0, 0.0, 0.0, 0.0);
    // Cells are weighted by their hits: under range noise a surface's returns scatter over a band
    // of cells, most of them in the cells on the surface, so the weighted centre line is the
    // surface rather than the middle of the band.
    let mut cells = 0;
    for r in br - fit_cells..=br + fit_cells {
        for col in bc - fit_cells..=bc + fit_cells {
            let hits = grid.evidence_hits_at(col, r);
            if hits == 0 {
                continue;
            }
            let w = f32::from(hits);
            // World axes: x east with the column, y north against the row.
            let (x, y) = ((col - bc) as f32, (br - r) as f32);
            cells += 1;
            n += w;
            sx += w * x;
            sy += w * y;
            sxx += w * x * x;
            sxy += w * x * y;
            syy += w * y * y;
        }
    }
    if cells < 3 {
        return Some(Association::Point(q));
    }
    let (mx, my) = (sx / n, sy / n);
    let cov = Matrix2::new(
        sxx / n - mx * mx,
        sxy / n - mx * my,
        sxy / n - mx * my,
        syy / n - my * my,
    );
    let eig = cov.symmetric_eigen();
    let (small, large) = if eig.eigenvalues[0] <= eig.eigenvalues[1] {
        (0, 1)
    } else {
        (1, 0)
    };
    // A line is much longer than it is thick; a blob is not.
    if eig.eigenvalues[large] <= 0.0 || eig.eigenvalues[small] > 0.25 * eig.eigenvalues[large] {
        return Some(Association::Point(q));
    }
    let v = eig.eigenvectors.column(small);
    let normal = Point2::new(v[0], v[1]);
    let len = normal.norm();
    if len.is_nan() || len <= 0.5 {
        return Some(Association::Point(q));
    }
    let normal = normal * (1.0 / len);
    let centroid = q + Point2::new(mx * res, my * res);
    // Range noise spreads a wall's returns over a band wider than the fit window, and the fit
    // then finds the edge of the band nearest the point rather than its middle (the match would
    // stick to wherever it started). So the line is moved to the hit-weighted middle of the band
    // along a short strip across the wall: `band_cells` either side along the normal, two cells
    // either side along the wall (corners and other walls stay out of it).
    let tangent = Point2::new(-normal.y, normal.x);
    // Hits per line of the strip, u = −band..=band cells along the normal.
    let mut strip = [0.0f32; 2 * MAX_BAND_CELLS as usize + 1];
    let band_cells = band_cells.clamp(0, MAX_BAND_CELLS);
    for u in -band_cells..=band_cells {
        for v in -2..=2 {
            let d = normal * u as f32 + tangent * v as f32;
            // Grid axes: the column grows east with x, the row grows south against y.
            let col = bc + libm::roundf(d.x) as i32;
            let row = br - libm::roundf(d.y) as i32;
            strip[(u + MAX_BAND_CELLS) as usize] += f32::from(grid.evidence_hits_at(col, row));
        }
    }
    // Only the band q belongs to: outward from q until two empty lines in a row. The other face
    // of a thin wall is a band of its own beyond a gap (its inside is never hit), and belongs to
    // a surface this return cannot see.
    let (mut sum_w, mut sum_u) = (0.0f32, 0.0f32);
    for dir in [1i32, -1] {
        let mut empty = 0;
        let first: i32 = if dir == 1 { 0 } else { -1 };
        let mut u = first;
        while u.abs() <= band_cells {
            let w = strip[(u + MAX_BAND_CELLS) as usize];
            if w > 0.0 {
                empty = 0;
                sum_w += w;
                sum_u += w * u as f32;
            } else {
                empty += 1;
                if empty >= 2 {
                    break;
                }
            }
            u += dir;
        }
    }
    let offset = if sum_w > 0.0 {
        normal.dot(q) + sum_u / sum_w * res
    } else {
        normal.dot(centroid)
    };
    // How far behind the return, across the line, the line lies (seen from the scanner): more
    // than the return's range error can put it there (its σ along the beam, projected on the
    // normal) plus two cells for the line's quantisation and the pose's own error means the
    // line is a surface behind the one the return hit, not that surface.
    let along = beam.end - beam.origin;
    let length = along.norm();
    if length > 0.0 {
        let facing = normal.dot(along) / length;
        // Signed so that positive is away from the scanner.
        let behind = (offset - normal.dot(p)) * if facing < 0.0 { -1.0 } else { 1.0 };
        let allowed = OCCLUDED_SIGMAS * beam.sigma_m * libm::fabsf(facing) + 2.0 * res;
        if behind > allowed {
            return None;
        }
    }
    Some(Association::Line { normal, offset })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::GridGeometry;
    use crate::test_support::Gauss;

    type Grid = OccupancyGrid<401, 401>;

    /// A box room 3 x 2 m with one pillar, as the grid would map it: every cell on its walls hit.
    fn room() -> Box<Grid> {
        let mut g = crate::test_support::boxed_zeroed::<Grid>();
        g.reset(GridGeometry {
            centre: Point2::new(0.0, 0.0),
            resolution_m: 0.01,
        });
        let sensor = Pose2::new(0.0, 0.0, 0.0);
        // Mark the walls by shooting a return at each wall cell twice.
        for _ in 0..2 {
            let rays = wall_points().map(|p| ScanRay {
                beam: 0,
                bearing_rad: p.angle(),
                range_m: Some(p.norm()),
            });
            g.integrate_scan(&sensor, crate::geometry::consecutive_beams(rays), 4.0);
        }
        g
    }

    fn wall_points() -> impl Iterator<Item = Point2> {
        let xs = (-150..=150).map(|i| i as f32 * 0.01);
        let ys = (-100..=100).map(|i| i as f32 * 0.01);
        xs.clone()
            .flat_map(|x| [Point2::new(x, 1.0), Point2::new(x, -1.0)])
            .chain(ys.flat_map(|y| [Point2::new(1.5, y), Point2::new(-1.5, y)]))
            .chain((0..40).map(|k| {
                let a = k as f32 * core::f32::consts::TAU / 40.0;
                Point2::new(0.6 + 0.08 * libm::cosf(a), 0.4 + 0.08 * libm::sinf(a))
            }))
    }

    /// What the scanner at `sensor` would measure of the room, beam by beam (682 beams).
    fn scan_from(sensor: Pose2) -> heapless::Vec<ScanRay, 682> {
        let mut rays = heapless::Vec::new();
        for i in 0..682 {
            let bearing = crate::drivers::urg::Scan::bearing_rad(i);
            let dir = Point2::new(1.0, 0.0).rotated(sensor.theta + bearing);
            // March along the beam to the first wall cell the exact geometry holds.
            let mut range = None;
            for k in 1..500 {
                let t = k as f32 * 0.005;
                let q = sensor.position + dir * t;
                let pillar = (q - Point2::new(0.6, 0.4)).norm() <= 0.08;
                if q.x.abs() >= 1.5 || q.y.abs() >= 1.0 || pillar {
                    range = Some(t);
                    break;
                }
            }
            let _ = rays.push(ScanRay {
                beam: 0,
                bearing_rad: bearing,
                range_m: range,
            });
        }
        rays
    }

    /// What the scanner at `sensor` measures of a box room `2·hx` x `2·hy` m centred on the
    /// origin, beam by beam (682 beams), each range with the URG's error.
    fn noisy_box_scan(
        sensor: Pose2,
        hx: f32,
        hy: f32,
        noise: &mut Gauss,
    ) -> heapless::Vec<ScanRay, 682> {
        (0..682)
            .map(|i| {
                let bearing = crate::drivers::urg::Scan::bearing_rad(i);
                let d = Point2::new(1.0, 0.0).rotated(sensor.theta + bearing);
                let p = sensor.position;
                let to = |wall: f32, from: f32, dir: f32| {
                    if dir.abs() < 1e-6 {
                        f32::INFINITY
                    } else {
                        ((if dir > 0.0 { wall } else { -wall }) - from) / dir
                    }
                };
                let range = to(hx, p.x, d.x).min(to(hy, p.y, d.y));
                ScanRay {
                    beam: i as u16,
                    bearing_rad: bearing,
                    range_m: Some(range + noise.range_error_m(range)),
                }
            })
            .collect()
    }

    /// A 7 x 5 m room mapped on 2 cm cells through range noise from ten poses, and the matcher's
    /// pose for a noisy scan from `truth` starting at `guess`, with `config`.
    fn match_in_noisy_room(config: MatchConfig, truth: Pose2, guess: Pose2) -> Pose2 {
        let mut g = crate::test_support::boxed_zeroed::<Grid>();
        g.reset(GridGeometry {
            centre: Point2::new(0.0, 0.0),
            resolution_m: 0.02,
        });
        let mut noise = Gauss(5);
        let mount = crate::geometry::URG_MOUNT;
        for k in 0..40 {
            let robot = Pose2::new(
                -1.5 + 0.075 * k as f32,
                -0.5 + 0.02 * k as f32,
                0.15 * k as f32,
            );
            let sensor = robot.compose(&mount);
            let rays = noisy_box_scan(sensor, 3.5, 2.5, &mut noise);
            g.integrate_scan(&sensor, rays.into_iter(), 5.6);
        }
        let rays = noisy_box_scan(truth.compose(&mount), 3.5, 2.5, &mut noise);
        ScanMatcher::new(config)
            .match_scan(&g, &guess, &mount, rays.into_iter())
            .expect("matches")
            .pose
    }

    #[test]
    fn a_room_mapped_through_noise_is_matched_to_its_surfaces_not_its_band() {
        let truth = Pose2::new(0.3, 0.2, 0.4);
        let guess = Pose2::new(0.33, 0.18, 0.41);
        let surfaces = match_in_noisy_room(MatchConfig::default(), truth, guess);
        let band = match_in_noisy_room(
            MatchConfig {
                surface_min_weight: 0,
                ..MatchConfig::default()
            },
            truth,
            guess,
        );
        let err = |p: Pose2| {
            (
                p.position.distance(truth.position),
                (p.theta - truth.theta).abs(),
            )
        };
        let ((ds, ts), (db, _)) = (err(surfaces), err(band));
        // The guess is 3.6 cm and 0.57° off; the walls' returns spread ±10 cm.
        assert!(ds < 0.012 && ts < 0.002, "surfaces: {ds} m, {ts} rad");
        // The cells of the band alone do worse (measured: 2.9 cm, 0.49°).
        assert!(db > 2.0 * ds, "band {db} m, surfaces {ds} m");
    }

    #[test]
    fn an_offset_guess_is_pulled_onto_the_map() {
        let grid = room();
        let truth = Pose2::new(-0.3, 0.1, 0.2);
        let mount = crate::geometry::URG_MOUNT;
        let rays = scan_from(truth.compose(&mount));
        let guess = Pose2::new(-0.35, 0.14, 0.23);
        let m = ScanMatcher::default()
            .match_scan(&grid, &guess, &mount, rays.iter().copied())
            .expect("matches");
        assert!(
            m.pose.position.distance(truth.position) < 0.01,
            "{:?}",
            m.pose
        );
        assert!((m.pose.theta - truth.theta).abs() < 0.005, "{:?}", m.pose);
        // The covariance is small and positive.
        assert!(m.covariance[(0, 0)] > 0.0 && m.covariance[(0, 0)] < 1e-3);
    }

    #[test]
    fn an_empty_map_or_a_far_guess_refuses() {
        let mut empty = crate::test_support::boxed_zeroed::<Grid>();
        empty.reset(GridGeometry::default());
        let mount = crate::geometry::URG_MOUNT;
        let rays = scan_from(Pose2::new(0.0, 0.0, 0.0).compose(&mount));
        let m = ScanMatcher::default();
        assert_eq!(
            m.match_scan(&empty, &Pose2::default(), &mount, rays.iter().copied()),
            Err(MatchError::TooFewPoints)
        );
        // A guess off the grid by 1e20 m finds nothing and costs a bounded walk.
        let grid = room();
        let far = Pose2::new(1e20, -1e20, 0.0);
        assert!(m
            .match_scan(&grid, &far, &mount, rays.iter().copied())
            .is_err());
    }

    #[test]
    fn a_corridor_is_uncertain_along_its_axis() {
        // Only the two long walls: x is unconstrained, y and θ are.
        let mut g = crate::test_support::boxed_zeroed::<Grid>();
        g.reset(GridGeometry {
            centre: Point2::new(0.0, 0.0),
            resolution_m: 0.01,
        });
        let walls = || {
            (-150..=150)
                .map(|i| i as f32 * 0.01)
                .flat_map(|x| [Point2::new(x, 0.6), Point2::new(x, -0.6)])
        };
        for _ in 0..2 {
            g.integrate_scan(
                &Pose2::default(),
                crate::geometry::consecutive_beams(walls().map(|p| ScanRay {
                    beam: 0,
                    bearing_rad: p.angle(),
                    range_m: Some(p.norm()),
                })),
                4.0,
            );
        }
        let rays: heapless::Vec<ScanRay, 700> = walls()
            .filter(|p| p.x > -1.2 && p.x < 1.2)
            .map(|p| {
                let q = p - Point2::new(0.0, 0.02);
                ScanRay {
                    beam: 0,
                    bearing_rad: q.angle(),
                    range_m: Some(q.norm()),
                }
            })
            .collect();
        let m = ScanMatcher::new(MatchConfig {
            stride: 1,
            ..Default::default()
        })
        .match_scan(
            &g,
            &Pose2::new(0.0, 0.0, 0.0),
            &Pose2::default(),
            rays.iter().copied(),
        )
        .expect("matches");
        assert!((m.pose.position.y - 0.02).abs() < 0.005, "{:?}", m.pose);
        assert!(m.covariance[(0, 0)] > 100.0 * m.covariance[(1, 1)]);
    }

    /// A 6 cm wall whose north face alone is mapped (the robot passed it on that side), a wall
    /// south of the robot and two end walls: what a scanner south of it sees is the south face.
    fn thin_wall_seen_from_the_other_side() -> (Box<Grid>, Pose2) {
        let mut g = crate::test_support::boxed_zeroed::<Grid>();
        g.reset(GridGeometry::default());
        let north_face = (-150..=150).map(|i| Point2::new(i as f32 * 0.01, 0.56));
        let south_wall = (-150..=150).map(|i| Point2::new(i as f32 * 0.01, -0.6));
        let ends = (-60..=50)
            .map(|i| i as f32 * 0.01)
            .flat_map(|y| [Point2::new(1.5, y), Point2::new(-1.5, y)]);
        let from_north = Pose2::new(0.0, 1.2, 0.0);
        for _ in 0..2 {
            g.integrate_scan(
                &from_north,
                crate::geometry::consecutive_beams(north_face.clone().map(|p| {
                    let d = p - from_north.position;
                    ScanRay {
                        beam: 0,
                        bearing_rad: d.angle(),
                        range_m: Some(d.norm()),
                    }
                })),
                4.0,
            );
            g.integrate_scan(
                &Pose2::default(),
                crate::geometry::consecutive_beams(south_wall.clone().chain(ends.clone()).map(
                    |p| ScanRay {
                        beam: 0,
                        bearing_rad: p.angle(),
                        range_m: Some(p.norm()),
                    },
                )),
                4.0,
            );
        }
        (g, Pose2::new(0.0, 0.0, 0.0))
    }

    #[test]
    fn the_far_face_of_a_thin_wall_does_not_pull_the_pose() {
        let (grid, truth) = thin_wall_seen_from_the_other_side();
        let mount = Pose2::default();
        // The scanner sees the wall's south face, 6 cm short of the mapped north face.
        let mut rays: heapless::Vec<ScanRay, 800> = heapless::Vec::new();
        for i in 0..720 {
            let a = i as f32 * core::f32::consts::TAU / 720.0;
            let d = Point2::new(libm::cosf(a), libm::sinf(a));
            let mut range = f32::INFINITY;
            if d.y > 1e-6 {
                range = range.min(0.5 / d.y);
            }
            if d.y < -1e-6 {
                range = range.min(0.6 / -d.y);
            }
            if d.x.abs() > 1e-6 {
                range = range.min(1.5 / d.x.abs());
            }
            let _ = rays.push(ScanRay {
                beam: 0,
                bearing_rad: a,
                range_m: Some(range),
            });
        }
        let m = ScanMatcher::new(MatchConfig {
            stride: 1,
            ..Default::default()
        })
        .match_scan(&grid, &truth, &mount, rays.iter().copied());
        // Matched on the walls it can see, or refused: never moved towards the hidden face.
        if let Ok(m) = m {
            assert!(
                m.pose.position.distance(truth.position) < 0.01,
                "{:?}",
                m.pose
            );
        }
    }

    #[test]
    fn a_wall_seen_only_at_a_glancing_angle_still_pulls_the_pose() {
        // One wall of a narrow corridor seen only far along it (incidence 73–79°), from a guess
        // 1.5 cm off across it, short of it: along the beams that is 5–8 cm, more than the returns' range
        // error allows, but across the wall it is well within it, so the returns are the near
        // face's, not a hidden one's.
        let mut g = crate::test_support::boxed_zeroed::<Grid>();
        g.reset(GridGeometry::default());
        let walls = || {
            (-150..=150)
                .map(|i| i as f32 * 0.01)
                .flat_map(|x| [Point2::new(x, 0.3), Point2::new(x, -0.3)])
        };
        for _ in 0..2 {
            g.integrate_scan(
                &Pose2::default(),
                crate::geometry::consecutive_beams(walls().map(|p| ScanRay {
                    beam: 0,
                    bearing_rad: p.angle(),
                    range_m: Some(p.norm()),
                })),
                4.0,
            );
        }
        let truth = Point2::new(0.0, 0.015);
        let rays: heapless::Vec<ScanRay, 700> = walls()
            .filter(|p| p.y > 0.0 && p.x.abs() > 1.0 && p.x.abs() < 1.5)
            .map(|p| {
                let q = p - truth;
                ScanRay {
                    beam: 0,
                    bearing_rad: q.angle(),
                    range_m: Some(q.norm()),
                }
            })
            .collect();
        let m = ScanMatcher::new(MatchConfig {
            stride: 1,
            ..Default::default()
        })
        .match_scan(
            &g,
            &Pose2::new(0.0, 0.0, 0.0),
            &Pose2::default(),
            rays.iter().copied(),
        )
        .expect("matches");
        assert!((m.pose.position.y - 0.015).abs() < 0.005, "{:?}", m.pose);
    }
}
