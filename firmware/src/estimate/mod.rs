//! Pose estimation: an extended Kalman filter over (x, y, θ).
//!
//! Sources, and how much each is trusted:
//! - **Wheel odometry** predicts. Its process noise grows with the distance and angle travelled
//!   (slip is proportional to motion), as a random walk: variance per metre, not per step, so the
//!   filter's σ grows like the square root of the distance, as slip-driven drift does.
//! - **Scan-to-map matching** ([`scan_match`]) is the main correction: a pose measurement with the
//!   matcher's own covariance. It keeps the map sharp, because every scan is inserted from the pose
//!   at which it fits what was mapped before.
//! - **GP9 heading** (an AHRS, ±1°): a strong heading measurement, refused only when farther off
//!   than the unit can err (a statistical gate would shut out the one absolute heading there is
//!   once the estimate had been turned by a bad match).
//! - **GP9 position** (GPS, 2.5 m CEP, wandering with a time constant of minutes): a weak one. Its
//!   error is strongly correlated in time, so treating 25 fixes a second as independent would let
//!   the GPS drag the pose, and the map with it, by its wander. Each fix's variance is therefore
//!   inflated by the number of fixes per correlation time (`2τ/Δt`), which is what a
//!   Gauss–Markov error of that time constant is worth; the GPS sets the global frame at start-up
//!   (the average of the first fixes) and bounds drift only over long stretches without matches.
//!
//! Nothing physically impossible is ever applied: a non-finite input, an odometry step faster than
//! the base can move, a fix farther from the estimate than the GPS can err, or any measurement
//! whose Mahalanobis distance exceeds its gate is rejected and counted ([`EstimatorStats`]).
//!
//! The covariance ([`Estimator::covariance`]) is the pose's uncertainty relative to the map. The
//! map's frame itself is offset from the true world by the GPS error of the start-up average,
//! which no local measurement can observe; the planners account for it by the goal's uncertainty.

pub mod scan_match;

use crate::drivers::gp9::{CEP_M, CEP_PER_SIGMA};
use crate::geometry::{wrap_angle, Point2, Pose2};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
pub use scan_match::{MatchConfig, MatchError, MatchResult, ScanMatcher};

/// The odometry calibrations [`EstimatorConfig::odometry_scale`] may give (dimensionless). Slip
/// loses travel, never much of it, so a factor far below 1 is a mistake, not a floor. Above 1
/// only a little: the raw-scan guard moves the returns it remembers out of view with the
/// uncalibrated odometry and allows it [`crate::nav::scan_guard::DRIFT_PER_M`] (3 % of the
/// distance) of error, which a calibration that stretched the odometry by more would outrun.
pub const ODOMETRY_SCALE_RANGE: (f32, f32) = (0.8, 1.03);

/// χ² gate for two degrees of freedom at 99.9 %.
const GATE_2DOF: f32 = 13.82;
/// χ² gate for three degrees of freedom at 99.9 %.
const GATE_3DOF: f32 = 16.27;
/// χ² gate for one degree of freedom at 99.9 %.
const GATE_1DOF: f32 = 10.83;
/// Variance below which a match's eigen-direction counts as measured (m², rad², mixed).
const MATCH_CONSTRAINED_VAR: f32 = 0.01;
/// Largest disagreement between a match's turn and the AHRS's, radians (3°, three times the
/// AHRS's σ).
const MATCH_AHRS_LIMIT_RAD: f32 = 0.052;
/// Widest the position variance is inflated to when matches keep being refused, m² (0.25 m σ).
const MAX_INFLATED_POSITION_VAR_M2: f32 = 0.25 * 0.25;
/// Impossible headings in a row, steady among themselves, after which the AHRS is believed over
/// the estimate (one second of fixes at 25 Hz).
const HEADING_LOCKOUT_FIXES: u16 = 25;
/// Largest spread of those headings' disagreement with the estimate, radians (2°).
const HEADING_LOCKOUT_SPREAD_RAD: f32 = 0.035;

/// An AHRS heading that stays within this of where it was while the wheels turned the robot by
/// more than [`FROZEN_TURN_RAD`] is frozen (a stuck register, a hung filter): a live AHRS
/// follows the turn, and its noise moves it by more than this between fixes anyway. Radians
/// (0.05°).
const FROZEN_STILL_RAD: f32 = 0.000_9;
/// See [`FROZEN_STILL_RAD`]: the turn, by the wheel odometry, radians (3°; odometry's turn error
/// is a few percent of that).
const FROZEN_TURN_RAD: f32 = 0.052;
/// Scan matches refused by the gate in a row after which the filter admits it is less sure
/// (inflates its covariance) rather than ignore the map for ever.
const MATCH_REJECTS_BEFORE_INFLATE: u16 = 5;

/// Filter parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    /// Fixes averaged into the initial pose.
    pub init_fixes: u16,
    /// A start-up fix farther than this from the running average restarts the average, metres
    /// (one wild fix may not set the frame).
    pub init_spread_m: f32,
    /// Odometry position variance per metre travelled, m²/m.
    pub odometry_var_per_m: f32,
    /// Odometry heading variance per metre travelled, rad²/m.
    pub odometry_heading_var_per_m: f32,
    /// Odometry heading variance per radian turned, rad²/rad.
    pub odometry_heading_var_per_rad: f32,
    /// The odometry's calibration: the factor the wheels' distance and turn are multiplied by
    /// (1 = their own figures). Wheels that slip cover less ground than their rims turn through,
    /// and that loss, unlike slip's random part, is a bias that builds up along every stretch the
    /// matcher cannot see along (a corridor's axis, open space); a robot measures the factor by
    /// driving a known distance on its floor. Dimensionless; outside [`ODOMETRY_SCALE_RANGE`] it
    /// is ignored and 1 is used (`rota` refuses such a configuration before it gets here).
    pub odometry_scale: f32,
    /// Fastest the base can really move, m/s: a faster odometry step is a corrupt reading.
    pub max_speed_m_s: f32,
    /// Fastest the base can really turn, rad/s.
    pub max_turn_rate_rad_s: f32,
    /// GP9 heading σ, radians.
    pub heading_sigma_rad: f32,
    /// A GP9 heading farther than this from the estimate is impossible and refused, radians
    /// (the unit's static error is ±5°).
    pub heading_max_error_rad: f32,
    /// GP9 position σ per axis, metres (2.5 m CEP / 1.1774).
    pub gps_sigma_m: f32,
    /// Correlation time of the GPS error, seconds.
    pub gps_correlation_s: f32,
    /// A fix farther than this from the estimate is impossible and rejected, metres.
    pub gps_max_error_m: f32,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            init_fixes: 10,
            init_spread_m: 15.0,
            odometry_var_per_m: 0.02 * 0.02,
            odometry_heading_var_per_m: 0.02 * 0.02,
            odometry_heading_var_per_rad: 0.03 * 0.03,
            odometry_scale: 1.0,
            max_speed_m_s: 2.0,
            max_turn_rate_rad_s: 4.0,
            heading_sigma_rad: 1.0f32.to_radians(),
            heading_max_error_rad: 10.0f32.to_radians(),
            gps_sigma_m: CEP_M / CEP_PER_SIGMA,
            gps_correlation_s: 120.0,
            gps_max_error_m: 6.0 * CEP_M / CEP_PER_SIGMA,
        }
    }
}

/// What the filter took and what it refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EstimatorStats {
    /// Scan matches applied.
    pub scan_matches: u32,
    /// Scan matches refused (by the matcher's own checks or by the gate).
    pub match_rejects: u32,
    /// GP9 position fixes refused (non-finite, impossible, or outside the gate).
    pub fix_rejects: u32,
    /// GP9 headings refused.
    pub heading_rejects: u32,
    /// Odometry steps refused (non-finite or faster than the base can move).
    pub odometry_rejects: u32,
}

/// The pose filter (see the module docs).
#[derive(Debug, Clone)]
pub struct Estimator {
    config: EstimatorConfig,
    x: Vector3<f32>,
    p: Matrix3<f32>,
    last_odometry: Option<(Pose2, crate::time::Instant)>,
    last_fix_at: Option<crate::time::Instant>,
    init_count: u16,
    init_sum: Point2,
    init_heading: Point2,
    /// Odometry rotation since the filter was created, until it is initialised, radians.
    init_odometry_turn: f32,
    match_rejects_in_a_row: u16,
    /// Impossible headings in a row: how many, and the least and most disagreement, radians.
    heading_refused: Option<(u16, f32, f32)>,
    /// Where the AHRS heading last moved: that heading and the wheel odometry's heading then,
    /// radians (for the frozen-AHRS check).
    ahrs_moved: Option<(f32, f32)>,
    /// How far the newest AHRS heading was from the estimate after it was taken, radians.
    ahrs_offset: Option<f32>,
    last_match: Option<MatchResult>,
    stats: EstimatorStats,
}

impl Estimator {
    /// A filter with no pose yet.
    pub const fn new(config: EstimatorConfig) -> Self {
        Self {
            config,
            x: Vector3::new(0.0, 0.0, 0.0),
            p: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            last_odometry: None,
            last_fix_at: None,
            init_count: 0,
            init_sum: Point2::new(0.0, 0.0),
            init_heading: Point2::new(0.0, 0.0),
            init_odometry_turn: 0.0,
            match_rejects_in_a_row: 0,
            heading_refused: None,
            ahrs_moved: None,
            ahrs_offset: None,
            last_match: None,
            stats: EstimatorStats {
                scan_matches: 0,
                match_rejects: 0,
                fix_rejects: 0,
                heading_rejects: 0,
                odometry_rejects: 0,
            },
        }
    }

    /// The estimate, once initialised: world frame, metres and radians.
    pub fn pose(&self) -> Option<Pose2> {
        self.initialised()
            .then(|| Pose2::new(self.x.x, self.x.y, self.x.z))
    }

    /// The estimate's covariance over (x, y, θ) relative to the map (m², m·rad, rad²), once
    /// initialised.
    pub fn covariance(&self) -> Option<Matrix3<f32>> {
        self.initialised().then_some(self.p)
    }

    /// The odometry calibration in use ([`EstimatorConfig::odometry_scale`], or 1 where that is
    /// out of range), dimensionless.
    pub fn odometry_scale(&self) -> f32 {
        let k = self.config.odometry_scale;
        let (lo, hi) = ODOMETRY_SCALE_RANGE;
        if (lo..=hi).contains(&k) {
            k
        } else {
            1.0
        }
    }

    /// True once enough fixes have been averaged.
    pub fn initialised(&self) -> bool {
        self.init_count >= self.config.init_fixes.max(1)
    }

    /// What was applied and refused so far.
    pub fn stats(&self) -> &EstimatorStats {
        &self.stats
    }

    /// Applies the motion between the previous odometry pose and `odometry` (both in the base's
    /// odometry frame, read at `now`) to the estimate. A step the base cannot physically make in
    /// the time since the previous one is refused (the baseline still moves on, so one corrupt
    /// reading costs one step, not the frame).
    pub fn predict(&mut self, now: crate::time::Instant, odometry: Pose2) {
        let finite = odometry.position.x.is_finite()
            && odometry.position.y.is_finite()
            && odometry.theta.is_finite();
        if !finite {
            self.stats.odometry_rejects = self.stats.odometry_rejects.saturating_add(1);
            return;
        }
        let Some((prev, at)) = self.last_odometry.replace((odometry, now)) else {
            return;
        };
        let rel = Pose2 {
            position: prev.inverse_transform(odometry.position),
            theta: wrap_angle(odometry.theta - prev.theta),
        };
        let dt = now.saturating_since(at).as_secs_f32();
        let (dist, turn) = (rel.position.norm(), rel.theta.abs());
        // Generous: a little slack for a reading that arrives late.
        let slack = dt + 0.02;
        if dist > self.config.max_speed_m_s * slack
            || turn > self.config.max_turn_rate_rad_s * slack
        {
            self.stats.odometry_rejects = self.stats.odometry_rejects.saturating_add(1);
            return;
        }
        if !self.initialised() {
            // The base may turn before the filter starts (the wheels move while commutation is
            // initialised): start-up headings are taken relative to the odometry's, so their
            // average is the heading at the end of the start-up, not in the middle of it.
            self.init_odometry_turn = wrap_angle(self.init_odometry_turn + rel.theta);
            return;
        }
        if dist == 0.0 && turn == 0.0 {
            return;
        }
        let theta = self.x.z;
        let (s, c) = (libm::sinf(theta), libm::cosf(theta));
        let k = self.odometry_scale();
        let (dx, dy) = (rel.position.x * k, rel.position.y * k);
        self.x.x += c * dx - s * dy;
        self.x.y += s * dx + c * dy;
        self.x.z = wrap_angle(theta + rel.theta * k);
        // Jacobian of the composition with respect to the state.
        let f = Matrix3::new(
            1.0,
            0.0,
            -s * dx - c * dy,
            0.0,
            1.0,
            c * dx - s * dy,
            0.0,
            0.0,
            1.0,
        );
        let cfg = &self.config;
        let var_xy = cfg.odometry_var_per_m * dist + 1e-8;
        let var_t = cfg.odometry_heading_var_per_m * dist + cfg.odometry_heading_var_per_rad * turn;
        let q = Matrix3::from_diagonal(&Vector3::new(var_xy, var_xy, var_t + 1e-10));
        self.p = f * self.p * f.transpose() + q;
        self.symmetrise();
    }

    /// Takes a GP9 position fix (world frame: x east, y north, metres) read at `now`. Returns
    /// false if it was refused.
    pub fn correct_position(&mut self, now: crate::time::Instant, position: Point2) -> bool {
        if !(position.x.is_finite() && position.y.is_finite()) {
            self.stats.fix_rejects = self.stats.fix_rejects.saturating_add(1);
            return false;
        }
        if !self.initialised() {
            return self.take_init_position(position);
        }
        let innovation = Vector2::new(position.x - self.x.x, position.y - self.x.y);
        if innovation.norm() > self.config.gps_max_error_m {
            self.stats.fix_rejects = self.stats.fix_rejects.saturating_add(1);
            return false;
        }
        let dt = self
            .last_fix_at
            .map_or(0.04, |t| now.saturating_since(t).as_secs_f32())
            .clamp(1e-3, self.config.gps_correlation_s);
        self.last_fix_at = Some(now);
        // The error is correlated over τ: a fix Δt after the last is worth Δt/2τ of an
        // independent one.
        let inflation = 2.0 * self.config.gps_correlation_s / dt;
        let sigma2 = self.config.gps_sigma_m * self.config.gps_sigma_m;
        let r = Matrix2::identity() * (sigma2 * inflation);
        let h = nalgebra::Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        let s = h * self.p * h.transpose() + r;
        let Some(s_inv) = s.try_inverse() else {
            self.stats.fix_rejects = self.stats.fix_rejects.saturating_add(1);
            return false;
        };
        // The gate uses the un-inflated σ: a fix beyond what the GPS can err by is refused even
        // though the filter will only take a sliver of a good one.
        let gate_s = h * self.p * h.transpose() + Matrix2::identity() * sigma2;
        let d2 = gate_s.try_inverse().map_or(f32::INFINITY, |g| {
            (innovation.transpose() * g * innovation)[0]
        });
        if d2.is_nan() || d2 > GATE_2DOF {
            self.stats.fix_rejects = self.stats.fix_rejects.saturating_add(1);
            return false;
        }
        let k = self.p * h.transpose() * s_inv;
        self.apply(k * innovation, k * h, k * r * k.transpose());
        true
    }

    /// Takes a GP9 heading (radians, counter-clockwise from east). Returns false if refused.
    pub fn correct_heading(&mut self, heading: f32) -> bool {
        if !heading.is_finite() {
            self.stats.heading_rejects = self.stats.heading_rejects.saturating_add(1);
            return false;
        }
        if !self.initialised() {
            let h = heading - self.init_odometry_turn;
            self.init_heading = self.init_heading + Point2::new(libm::cosf(h), libm::sinf(h));
            return true;
        }
        if self.ahrs_frozen(heading) {
            self.stats.heading_rejects = self.stats.heading_rejects.saturating_add(1);
            return false;
        }
        let innovation = wrap_angle(heading - self.x.z);
        // The AHRS is the only absolute heading there is: a statistical gate would lock it out
        // for good once a bad match had turned the estimate by a few σ, and the map would be
        // built askew from then on. So only a heading farther off than the unit can err is
        // refused; anything nearer is weighed by the filter.
        if innovation.is_nan() || innovation.abs() > self.config.heading_max_error_rad {
            self.stats.heading_rejects = self.stats.heading_rejects.saturating_add(1);
            return self.heading_lockout(innovation);
        }
        self.heading_refused = None;
        self.apply_heading(innovation);
        self.ahrs_offset = Some(wrap_angle(heading - self.x.z));
        true
    }

    /// True while the AHRS heading stands still although the wheels have turned the robot (see
    /// [`FROZEN_STILL_RAD`]): its headings are then refused, and odometry and scan matching
    /// carry the heading until the AHRS moves again.
    fn ahrs_frozen(&mut self, heading: f32) -> bool {
        let Some((odometry, _)) = self.last_odometry else {
            return false;
        };
        match self.ahrs_moved {
            Some((still_at, odometry_then))
                if wrap_angle(heading - still_at).abs() < FROZEN_STILL_RAD =>
            {
                wrap_angle(odometry.theta - odometry_then).abs() > FROZEN_TURN_RAD
            }
            _ => {
                self.ahrs_moved = Some((heading, odometry.theta));
                false
            }
        }
    }

    /// The Kalman update for a heading measurement `innovation` radians off the estimate.
    fn apply_heading(&mut self, innovation: f32) {
        let r = self.config.heading_sigma_rad * self.config.heading_sigma_rad;
        let s = self.p[(2, 2)] + r;
        let k = self.p.column(2) / s;
        let mut kh = Matrix3::zeros();
        kh.set_column(2, &k);
        self.apply(k * innovation, kh, k * k.transpose() * r);
    }

    /// A heading refused as impossible. One such heading is corrupt data; a whole run of them that
    /// agree with each other (the difference to the estimate steady within
    /// [`HEADING_LOCKOUT_SPREAD_RAD`] for [`HEADING_LOCKOUT_FIXES`] fixes) means the estimate
    /// went wrong, not the AHRS (a frozen AHRS on a turning robot disagrees by more and more): the
    /// heading is then taken, with the filter's heading variance widened to the disagreement.
    /// Returns true if the heading was taken.
    fn heading_lockout(&mut self, innovation: f32) -> bool {
        if innovation.is_nan() {
            return false;
        }
        let (count, lo, hi) = match self.heading_refused {
            Some((n, lo, hi)) => (n.saturating_add(1), lo.min(innovation), hi.max(innovation)),
            None => (1, innovation, innovation),
        };
        if hi - lo > HEADING_LOCKOUT_SPREAD_RAD {
            // Not steady: start counting again from this one.
            self.heading_refused = Some((1, innovation, innovation));
            return false;
        }
        if count < HEADING_LOCKOUT_FIXES {
            self.heading_refused = Some((count, lo, hi));
            return false;
        }
        self.heading_refused = None;
        self.p[(2, 2)] += innovation * innovation;
        self.apply_heading(innovation);
        self.ahrs_offset = None;
        true
    }

    /// The last match offered to [`Self::correct_match`], taken or not (diagnostics).
    pub fn last_match(&self) -> Option<&MatchResult> {
        self.last_match.as_ref()
    }

    /// Takes a scan match (a pose with its covariance). Returns false if the gate refused it.
    pub fn correct_match(&mut self, m: &MatchResult) -> bool {
        if !self.initialised() {
            return false;
        }
        self.last_match = Some(*m);
        let innovation = self.innovation_to(&m.pose);
        // A match may not turn the estimate away from where the AHRS has it by more than the
        // AHRS can err: a run of small wrong turns (a scan matched to a map of itself while the
        // robot turns in a symmetric corner) would otherwise walk the heading off, and the map
        // with it.
        if let Some(offset) = self.ahrs_offset {
            if wrap_angle(innovation.z - offset).abs() > MATCH_AHRS_LIMIT_RAD {
                self.reject_match();
                return false;
            }
        }
        // The match measures the pose only along the directions its scan constrains (the
        // covariance's eigen-directions with a small variance); along an unconstrained one (a
        // corridor's axis) it says nothing, and handing the filter a metre of variance there
        // would leave an f32 inversion to get the gain right to 1e-5 (it did not: a 0.5 m,
        // 29° jump along such a direction). So it is applied as scalar measurements along the
        // constrained directions only, one after the other.
        let eig = m.covariance.symmetric_eigen();
        let mut rows: heapless::Vec<(Vector3<f32>, f32), 3> = heapless::Vec::new();
        for i in 0..3 {
            let var = eig.eigenvalues[i];
            if var.is_finite() && var > 0.0 && var < MATCH_CONSTRAINED_VAR {
                let _ = rows.push((eig.eigenvectors.column(i).into_owned(), var));
            }
        }
        let d2: f32 = rows
            .iter()
            .map(|(v, var)| {
                let e = v.dot(&innovation);
                e * e / ((v.transpose() * self.p * v)[0] + var)
            })
            .sum();
        let gate = match rows.len() {
            0 => {
                self.reject_match();
                return false;
            }
            1 => GATE_1DOF,
            2 => GATE_2DOF,
            _ => GATE_3DOF,
        };
        if d2.is_nan() || d2 > gate {
            self.match_rejects_in_a_row = self.match_rejects_in_a_row.saturating_add(1);
            self.reject_match();
            if self.match_rejects_in_a_row >= MATCH_REJECTS_BEFORE_INFLATE {
                // The map keeps disagreeing with the filter by more than it believes possible:
                // the filter is overconfident in its position. Widen that so the next good match
                // can land (not the heading: the AHRS keeps that honest).
                // Up to a bound: a filter that can be off by a quarter metre lets any plausible
                // match in, and a wider one would hand the pose to the GPS's metres of wander.
                for i in 0..2 {
                    if self.p[(i, i)] < MAX_INFLATED_POSITION_VAR_M2 {
                        self.p[(i, i)] = (self.p[(i, i)] * 4.0).min(MAX_INFLATED_POSITION_VAR_M2);
                    }
                }
                self.match_rejects_in_a_row = 0;
            }
            return false;
        }
        self.match_rejects_in_a_row = 0;
        for (v, var) in rows {
            // The innovation along v from the state as it is now (earlier rows moved it).
            let e = v.dot(&self.innovation_to(&m.pose));
            let pv = self.p * v;
            let s = v.dot(&pv) + var;
            if s.is_nan() || s <= 0.0 {
                continue;
            }
            let k = pv / s;
            self.apply(k * e, k * v.transpose(), k * k.transpose() * var);
        }
        self.stats.scan_matches = self.stats.scan_matches.saturating_add(1);
        true
    }

    /// Matches a scan (`rays` in the scanner frame; the scanner sits at `mount` on the robot)
    /// against `grid` from the current estimate and takes the result, or counts the refusal. An
    /// empty map (the first scan) has nothing to match against and counts as neither. Returns
    /// true if a match was taken.
    pub fn correct_with_scan<const W: usize, const H: usize>(
        &mut self,
        matcher: &ScanMatcher,
        grid: &crate::map::OccupancyGrid<W, H>,
        mount: &Pose2,
        rays: impl Iterator<Item = crate::geometry::ScanRay>,
    ) -> bool {
        let Some(guess) = self.pose() else {
            return false;
        };
        if grid.occupied_count() == 0 {
            return false;
        }
        match matcher.match_scan(grid, &guess, mount, rays) {
            Ok(m) => self.correct_match(&m),
            Err(_) => {
                self.reject_match();
                false
            }
        }
    }

    /// `pose` less the estimate, heading wrapped: (m, m, rad).
    fn innovation_to(&self, pose: &Pose2) -> Vector3<f32> {
        Vector3::new(
            pose.position.x - self.x.x,
            pose.position.y - self.x.y,
            wrap_angle(pose.theta - self.x.z),
        )
    }

    /// Counts a GP9 fix refused before it reached the filter (off the map).
    pub fn reject_fix(&mut self) {
        self.stats.fix_rejects = self.stats.fix_rejects.saturating_add(1);
    }

    /// Counts a match the matcher itself refused.
    pub fn reject_match(&mut self) {
        self.stats.match_rejects = self.stats.match_rejects.saturating_add(1);
    }

    fn take_init_position(&mut self, position: Point2) -> bool {
        let target = self.config.init_fixes.max(1);
        if self.init_count > 0 {
            let mean = self.init_sum * (1.0 / self.init_count as f32);
            if mean.distance(position) > self.config.init_spread_m {
                // One of them is wild: start the average again from this fix.
                self.stats.fix_rejects = self.stats.fix_rejects.saturating_add(1);
                self.init_count = 0;
                self.init_sum = Point2::default();
                self.init_heading = Point2::default();
            }
        }
        self.init_count += 1;
        self.init_sum = self.init_sum + position;
        if self.init_count == target {
            let n = target as f32;
            let mean = self.init_sum * (1.0 / n);
            let heading = if self.init_heading.norm() > 1e-6 {
                wrap_angle(self.init_heading.angle() + self.init_odometry_turn)
            } else {
                0.0
            };
            self.x = Vector3::new(mean.x, mean.y, heading);
            // Relative to the map, which starts here, the pose is exact; the heading is as good
            // as the averaged AHRS.
            let h2 = self.config.heading_sigma_rad * self.config.heading_sigma_rad / n;
            self.p = Matrix3::from_diagonal(&Vector3::new(1e-6, 1e-6, h2));
        }
        true
    }

    /// Applies a measurement update: the state moves by `dx`, the covariance by the Joseph form
    /// `(I − KH) P (I − KH)ᵀ + K R Kᵀ` (`kh` = KH, `krk` = K R Kᵀ), which stays symmetric and
    /// positive in f32 where the short form `(I − KH) P` does not (a match that constrains some
    /// directions to millimetres and leaves another at a metre made it indefinite).
    fn apply(&mut self, dx: Vector3<f32>, kh: Matrix3<f32>, krk: Matrix3<f32>) {
        if !dx.iter().all(|v| v.is_finite()) {
            return;
        }
        self.x += dx;
        self.x.z = wrap_angle(self.x.z);
        let a = Matrix3::identity() - kh;
        self.p = a * self.p * a.transpose() + krk;
        self.symmetrise();
    }

    fn symmetrise(&mut self) {
        let p = (self.p + self.p.transpose()) * 0.5;
        // Keep it finite and positive: a corrupt step must not poison the filter for ever.
        self.p = if p.iter().all(|v| v.is_finite()) {
            p
        } else {
            Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.01))
        };
        for i in 0..3 {
            self.p[(i, i)] = self.p[(i, i)].clamp(1e-10, 1e4);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::{Duration, Instant};

    fn at(ms: u64) -> Instant {
        Instant::ZERO + Duration::from_millis(ms)
    }

    fn ready(x: f32, y: f32, heading: f32) -> Estimator {
        let mut e = Estimator::new(EstimatorConfig {
            init_fixes: 1,
            ..Default::default()
        });
        e.correct_heading(heading);
        e.correct_position(at(0), Point2::new(x, y));
        e
    }

    #[test]
    fn initial_pose_is_the_average_of_the_first_fixes() {
        let mut e = Estimator::new(EstimatorConfig {
            init_fixes: 4,
            ..Default::default()
        });
        for (i, x) in [1.0, 1.2, 0.8, 1.0].iter().enumerate() {
            assert!(e.pose().is_none(), "reported after {i} fixes");
            e.correct_heading(0.1);
            e.correct_position(at(i as u64 * 40), Point2::new(*x, 2.0));
        }
        let p = e.pose().unwrap();
        assert!((p.position.x - 1.0).abs() < 1e-5 && (p.position.y - 2.0).abs() < 1e-5);
        assert!((p.theta - 0.1).abs() < 1e-5);
    }

    #[test]
    fn a_wild_start_up_fix_does_not_set_the_frame() {
        let mut e = Estimator::new(EstimatorConfig {
            init_fixes: 3,
            ..Default::default()
        });
        for (i, x) in [1e20, 1.0, 1.0, 1.0].iter().enumerate() {
            e.correct_heading(0.0);
            e.correct_position(at(i as u64 * 40), Point2::new(*x, 0.0));
        }
        let p = e.pose().unwrap();
        assert!((p.position.x - 1.0).abs() < 1e-5, "{p:?}");
    }

    #[test]
    fn odometry_moves_the_estimate_in_the_world_frame() {
        let mut e = ready(0.0, 0.0, core::f32::consts::FRAC_PI_2);
        // Odometry frame starts at its own origin facing its own +x.
        e.predict(at(0), Pose2::new(0.0, 0.0, 0.0));
        for k in 1..=100 {
            e.predict(at(10 * k), Pose2::new(0.01 * k as f32, 0.0, 0.0));
        }
        let p = e.pose().unwrap();
        // Facing north, one metre forward is one metre north.
        assert!((p.position.x).abs() < 1e-4 && (p.position.y - 1.0).abs() < 1e-4);
        // And the uncertainty grew with the distance.
        assert!(e.covariance().unwrap()[(0, 0)] > 1e-4);
    }

    #[test]
    fn a_calibrated_odometry_is_scaled_and_an_absurd_calibration_is_not_used() {
        let run = |scale: f32| {
            let mut e = Estimator::new(EstimatorConfig {
                init_fixes: 1,
                odometry_scale: scale,
                ..Default::default()
            });
            e.correct_heading(0.0);
            e.correct_position(at(0), Point2::new(0.0, 0.0));
            e.predict(at(0), Pose2::new(0.0, 0.0, 0.0));
            // The wheels report 2 m straight ahead, then a quarter turn on the spot, in small
            // steps.
            for k in 1..=200u64 {
                e.predict(at(10 * k), Pose2::new(0.01 * k as f32, 0.0, 0.0));
            }
            for k in 1..=100u64 {
                let turn = core::f32::consts::FRAC_PI_2 * k as f32 / 100.0;
                e.predict(at(2000 + 10 * k), Pose2::new(2.0, 0.0, turn));
            }
            (e.odometry_scale(), e.pose().unwrap())
        };
        let (_, wheels) = run(1.0);
        assert!((wheels.position.x - 2.0).abs() < 1e-4 && wheels.position.y.abs() < 1e-4);
        assert!((wheels.theta - core::f32::consts::FRAC_PI_2).abs() < 1e-4);
        let (k, calibrated) = run(0.98);
        assert_eq!(k, 0.98);
        // 2 % less distance and 2 % less turn than the wheels say.
        assert!(
            (calibrated.position.x - 1.96).abs() < 1e-4,
            "{calibrated:?}"
        );
        assert!(calibrated.position.y.abs() < 1e-4, "{calibrated:?}");
        assert!((calibrated.theta - 0.98 * core::f32::consts::FRAC_PI_2).abs() < 1e-4);
        for absurd in [0.0, 5.0, f32::NAN, -1.0] {
            let (k, pose) = run(absurd);
            assert_eq!(k, 1.0, "{absurd}");
            assert_eq!(pose, wheels, "{absurd}");
        }
    }

    #[test]
    fn a_calibration_never_outruns_what_the_scan_guard_allows_for() {
        // The guard's remembered returns move with the uncalibrated odometry and allow it
        // DRIFT_PER_M of error: a calibration may shrink the odometry's travel (it then
        // overstates how far the robot has come from a return, the safe way), but may not
        // stretch it by more than that.
        assert!(ODOMETRY_SCALE_RANGE.1 <= 1.0 + crate::nav::scan_guard::DRIFT_PER_M);
        assert!(ODOMETRY_SCALE_RANGE.0 < 1.0 && ODOMETRY_SCALE_RANGE.1 > 1.0);
    }

    #[test]
    fn an_impossible_odometry_step_is_refused() {
        let mut e = ready(0.0, 0.0, 0.0);
        e.predict(at(0), Pose2::new(0.0, 0.0, 0.0));
        // 3 m in 10 ms: corrupt encoder ticks.
        e.predict(at(10), Pose2::new(3.0, 0.0, 0.0));
        // Back to the true reading: relative to the corrupt one also impossible.
        e.predict(at(20), Pose2::new(0.005, 0.0, 0.0));
        e.predict(at(30), Pose2::new(0.010, 0.0, 0.0));
        let p = e.pose().unwrap();
        assert!(p.position.x.abs() < 0.01, "{p:?}");
        assert_eq!(e.stats().odometry_rejects, 2);
        e.predict(at(40), Pose2::new(f32::NAN, 0.0, 0.0));
        assert_eq!(e.stats().odometry_rejects, 3);
        assert!(e.pose().unwrap().position.x.is_finite());
    }

    #[test]
    fn absurd_fixes_are_refused_and_good_ones_move_the_estimate_only_slowly() {
        let mut e = ready(0.0, 0.0, 0.0);
        for (i, x) in [1e20f32, 1e4, f32::NAN, 40.0].iter().enumerate() {
            assert!(!e.correct_position(at(40 * (i as u64 + 1)), Point2::new(*x, *x)));
        }
        assert_eq!(e.stats().fix_rejects, 4);
        assert_eq!(e.pose().unwrap().position, Point2::new(0.0, 0.0));
        // A plausible but biased fix (2 m off) for a second: the estimate barely follows.
        for i in 0..25 {
            assert!(e.correct_position(at(200 + 40 * i), Point2::new(2.0, 0.0)));
        }
        let x = e.pose().unwrap().position.x;
        assert!(x > 0.0 && x < 0.05, "{x}");
    }

    #[test]
    fn a_frozen_ahrs_on_a_turning_robot_is_refused_and_the_wheels_carry_the_turn() {
        let mut e = ready(0.0, 0.0, 0.0);
        e.predict(at(0), Pose2::new(0.0, 0.0, 0.0));
        // The robot turns 1° per 10 ms fix for 90 fixes; the AHRS says 0 throughout.
        let mut refused = 0;
        for i in 1..=90u64 {
            e.predict(at(i * 10), Pose2::new(0.0, 0.0, (i as f32).to_radians()));
            if !e.correct_heading(0.0) {
                refused += 1;
            }
        }
        // Taken until the wheels had turned 3°, refused from then on.
        assert!(refused >= 85, "{refused} refused");
        let theta = e.pose().unwrap().theta.to_degrees();
        assert!((80.0..=91.0).contains(&theta), "estimate {theta}°");
        // The AHRS comes back to life at the true heading: taken again.
        assert!(e.correct_heading(90f32.to_radians()));
        // A live AHRS that turns with the wheels is never taken for frozen.
        let mut e = ready(0.0, 0.0, 0.0);
        e.predict(at(0), Pose2::new(0.0, 0.0, 0.0));
        for i in 1..=90u64 {
            let h = (i as f32).to_radians();
            e.predict(at(i * 10), Pose2::new(0.0, 0.0, h));
            assert!(e.correct_heading(h), "fix {i}");
        }
    }

    #[test]
    fn heading_is_a_strong_measurement_but_gated() {
        let mut e = ready(0.0, 0.0, 0.0);
        e.predict(at(0), Pose2::new(0.0, 0.0, 0.0));
        // Odometry says the robot turned 0.2 rad; the AHRS says 0.1 over a second of fixes.
        e.predict(at(10), Pose2::new(0.0, 0.0, 0.02));
        for _ in 0..25 {
            e.correct_heading(0.01);
        }
        assert!((e.pose().unwrap().theta - 0.01).abs() < 0.005);
        // A heading 90° off the estimate is not believed; one 5° off is weighed.
        assert!(!e.correct_heading(1.6));
        assert!(e.correct_heading(0.01 + 5f32.to_radians()));
        assert_eq!(e.stats().heading_rejects, 1);
    }

    #[test]
    fn a_steady_ahrs_wins_over_an_estimate_gone_wrong_but_a_frozen_one_does_not() {
        let mut e = ready(0.0, 0.0, 0.0);
        // The estimate is 20° off (a bad match turned it); the AHRS says 0 steadily.
        e.x.z = 20f32.to_radians();
        for i in 0..HEADING_LOCKOUT_FIXES {
            let taken = e.correct_heading(0.0);
            assert_eq!(taken, i + 1 == HEADING_LOCKOUT_FIXES, "fix {i}");
        }
        assert!(
            e.pose().unwrap().theta.abs() < 2f32.to_radians(),
            "{:?}",
            e.pose()
        );
        // A frozen AHRS on a turning robot: the disagreement grows, it is never believed.
        let mut e = ready(0.0, 0.0, 0.0);
        e.x.z = 20f32.to_radians();
        for i in 0..100 {
            e.x.z = (20.0 + i as f32).to_radians();
            assert!(!e.correct_heading(0.0));
        }
    }

    #[test]
    fn a_match_may_not_turn_the_estimate_away_from_the_ahrs() {
        let mut e = ready(0.0, 0.0, 0.0);
        e.correct_heading(0.0);
        let m = MatchResult {
            pose: Pose2::new(0.0, 0.0, 0.08),
            covariance: Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, 1e-5)),
            points: 200,
            rms_m: 0.01,
        };
        // 4.6° off what the AHRS says: refused, however sure the match is of itself.
        assert!(!e.correct_match(&m));
        // 1.1°: taken.
        assert!(e.correct_match(&MatchResult {
            pose: Pose2::new(0.0, 0.0, 0.02),
            ..m
        }));
    }

    #[test]
    fn a_match_corrects_and_an_absurd_one_is_gated() {
        let mut e = ready(0.0, 0.0, 0.0);
        e.predict(at(0), Pose2::new(0.0, 0.0, 0.0));
        for k in 1..=100 {
            e.predict(at(10 * k), Pose2::new(0.01 * k as f32, 0.0, 0.0));
        }
        // The scan says the robot is 3 cm short of where odometry put it.
        let m = MatchResult {
            pose: Pose2::new(0.97, 0.0, 0.0),
            covariance: Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, 1e-5)),
            points: 200,
            rms_m: 0.01,
        };
        assert!(e.correct_match(&m));
        let x = e.pose().unwrap().position.x;
        assert!((x - 0.97).abs() < 0.01, "{x}");
        let far = MatchResult {
            pose: Pose2::new(2.0, 0.0, 0.0),
            ..m
        };
        assert!(!e.correct_match(&far));
        assert_eq!(e.stats().scan_matches, 1);
        assert_eq!(e.stats().match_rejects, 1);
    }
}
