//! Maps real URG-04LX logs (`data/urg-logs/*.dat`) through the firmware's own path:
//! `rota-sim map LOG`.
//!
//! - [`parse`]: the log format (typed errors with line numbers; never panics).
//! - [`odometry`]: differential-drive odometry from the two encoder totals.
//! - [`pipeline`]: each scan goes to the emulated URG ([`crate::devices::urg::UrgEmulator`]) in
//!   place of its ray cast, out as SCIP 2.0 `MD` bytes over an in-memory link
//!   ([`crate::link`]) into the firmware's `UrgDriver` (which first runs its connect handshake
//!   with the emulator), and from the driver's decoded scan into the firmware's
//!   `OccupancyGrid::integrate_scan`, from the robot pose a [`LogEstimator`] gives.
//! - [`sharpness`]: figures of merit for a map with no ground truth.
//! - [`picture`]: the maps side by side as a PNG.
//!
//! The seam for a scan matcher is [`LogEstimator`]: [`LogFilter::odometry_only`] is the firmware's
//! `Estimator` fed odometry alone; a scan-matched estimator implements the same trait and is
//! passed to [`pipeline::map_log`] as a second column.

pub mod odometry;
pub mod parse;
pub mod picture;
pub mod pipeline;
pub mod sharpness;

use rota_firmware::estimate::{Estimator, EstimatorConfig, ScanMatcher};
use rota_firmware::geometry::ScanRay;
use rota_firmware::geometry::{Point2, Pose2};
use rota_firmware::map::OccupancyGrid;

/// Where the logged robot carries its laser, robot frame (x forward, y left, metres; heading
/// radians): 145 mm ahead of the wheel axle's centre, on the centre line, facing forward.
pub const LASER_MOUNT: Pose2 = Pose2::new(0.145, 0.0, 0.0);

/// The longest range the map takes as seen-free for a beam with no echo, metres (BreezySLAM's
/// useful range for these logs, and the firmware controller's `free_range_m`).
pub const FREE_RANGE_M: f32 = 4.0;

/// A source of robot poses for a log's scans: what [`pipeline::map_log`] asks before mapping
/// each scan.
///
/// For every scan the driver delivers, the pipeline calls [`LogEstimator::on_odometry`] with the
/// odometry read with that scan, then [`LogEstimator::on_scan`] with the estimator's own map so far
/// (everything before this scan) and the scan's rays, and maps the scan from the pose it returns.
/// Scans the driver dropped (none in the published logs) get neither call; the next odometry pose
/// still carries the whole motion, as poses are absolute in the odometry frame.
pub trait LogEstimator {
    /// A short name for the JSON output and the picture (e.g. `odometry`, `matched`).
    fn name(&self) -> &str;

    /// The robot's odometry pose read with the next scan: the axle centre in the odometry frame
    /// (origin and heading 0 at the log's first line), metres and radians.
    fn on_odometry(&mut self, odometry: Pose2);

    /// The next scan: `grid` is this estimator's map before the scan, `rays` the driver's rays
    /// (`Scan::rays`: bearings in radians counter-clockwise from the laser's forward axis, ranges
    /// in metres, `None` for no echo) in the laser frame, which sits at [`LASER_MOUNT`] on the
    /// robot. Returns the robot (axle centre) pose in the map's world frame, metres and radians,
    /// to map this scan from.
    fn on_scan(&mut self, grid: &OccupancyGrid, rays: &[ScanRay]) -> Pose2;
}

/// Time between the logs' scans as the firmware's estimator is told it, microseconds (the
/// URG-04LX's 10 Hz).
const SCAN_PERIOD_US: u64 = 100_000;

/// The firmware's [`Estimator`] started at the origin with heading 0 (one start-up fix,
/// `init_fixes: 1`), its clock advanced one scan period per odometry reading.
///
/// The logged robot's odometry (two wheels on an indoor floor, no AHRS) is far worse than the
/// youBot's: its heading drifts by tens of degrees over the log (the odometry-only map bends its
/// straight corridors). With the youBot's process noise the filter believes it too much and its
/// gate refuses the scan matches that correct it, so this robot gets ten times the σ per metre
/// and per radian.
fn log_estimator() -> Estimator {
    let mut estimator = Estimator::new(EstimatorConfig {
        init_fixes: 1,
        odometry_var_per_m: 0.1 * 0.1,
        odometry_heading_var_per_m: 0.1 * 0.1,
        odometry_heading_var_per_rad: 0.1 * 0.1,
        ..EstimatorConfig::default()
    });
    estimator.correct_heading(0.0);
    estimator.correct_position(rota_firmware::time::Instant::ZERO, Point2::new(0.0, 0.0));
    estimator
}

/// The firmware's [`Estimator`] on the log: odometry predicts and, when it has a matcher, every
/// scan is matched against the map built so far and corrects the pose before the scan is mapped
/// (as on the robot, but with no GP9).
#[derive(Debug, Clone)]
pub struct LogFilter {
    estimator: Estimator,
    matcher: Option<ScanMatcher>,
    readings: u64,
}

impl LogFilter {
    /// Odometry alone (`predict` with each odometry pose); its world frame is the odometry
    /// frame.
    pub fn odometry_only() -> Self {
        Self {
            estimator: log_estimator(),
            matcher: None,
            readings: 0,
        }
    }

    /// Odometry and the firmware's scan-to-map matcher ([`ScanMatcher`]); its world frame is the
    /// odometry frame at the start.
    pub fn matched() -> Self {
        Self {
            matcher: Some(ScanMatcher::default()),
            ..Self::odometry_only()
        }
    }

    /// Scan matches the filter took and refused.
    pub fn stats(&self) -> &rota_firmware::estimate::EstimatorStats {
        self.estimator.stats()
    }
}

impl LogEstimator for LogFilter {
    fn name(&self) -> &str {
        if self.matcher.is_some() {
            "matched"
        } else {
            "odometry"
        }
    }

    fn on_odometry(&mut self, odometry: Pose2) {
        self.readings += 1;
        let now = rota_firmware::time::Instant::from_micros(self.readings * SCAN_PERIOD_US);
        self.estimator.predict(now, odometry);
    }

    fn on_scan(&mut self, grid: &OccupancyGrid, rays: &[ScanRay]) -> Pose2 {
        if let Some(matcher) = &self.matcher {
            self.estimator
                .correct_with_scan(matcher, grid, &LASER_MOUNT, rays.iter().copied());
        }
        self.estimator.pose().unwrap_or_default()
    }
}
