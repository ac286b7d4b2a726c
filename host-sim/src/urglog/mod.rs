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
//! The seam for a scan matcher is [`LogEstimator`]: [`OdometryOnly`] is the firmware's
//! `Estimator` fed odometry alone; a scan-matched estimator implements the same trait and is
//! passed to [`pipeline::map_log`] as a second column.

pub mod odometry;
pub mod parse;
pub mod picture;
pub mod pipeline;
pub mod sharpness;

use rota_firmware::estimate::{Estimator, EstimatorConfig};
use rota_firmware::geometry::{Point2, Pose2};
use rota_firmware::map::{OccupancyGrid, ScanRay};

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

/// The firmware's [`Estimator`] on odometry alone: one fix at the origin, heading 0, at the start
/// (`init_fixes: 1`), then only `predict` with each odometry pose.
#[derive(Debug, Clone)]
pub struct OdometryOnly {
    estimator: Estimator,
}

impl OdometryOnly {
    /// An estimator whose world frame is the odometry frame.
    pub fn new() -> Self {
        let mut estimator = Estimator::new(EstimatorConfig {
            init_fixes: 1,
            ..EstimatorConfig::default()
        });
        estimator.correct(Point2::new(0.0, 0.0), 0.0);
        Self { estimator }
    }
}

impl Default for OdometryOnly {
    fn default() -> Self {
        Self::new()
    }
}

impl LogEstimator for OdometryOnly {
    fn name(&self) -> &str {
        "odometry"
    }

    fn on_odometry(&mut self, odometry: Pose2) {
        self.estimator.predict(odometry);
    }

    fn on_scan(&mut self, _grid: &OccupancyGrid, _rays: &[ScanRay]) -> Pose2 {
        self.estimator.pose().unwrap_or_default()
    }
}
