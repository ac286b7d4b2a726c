//! A log through the robot's path: emulated URG → SCIP bytes → firmware driver → occupancy grid.
//!
//! The simulated clock advances in the runner's 10 ms cycles. Each cycle, as
//! `runner::serve_devices` does, the emulated URG reads what the driver wrote, advances, and its
//! measurement callback, instead of ray-casting a world, copies the log's next line into steps
//! 44..=725 (steps 0..=43 and 726..=768 read 0; the driver does not ask for them); then the
//! firmware's [`UrgDriver`] polls its end of the link. The driver runs its whole connect
//! handshake (`QT`, `PP`, `VV`, `MD0044072501000`) against the emulator first, so log lines are
//! consumed from the first stream message on, one per 100 ms scan period, whatever the log's
//! own time stamps say (only the order of the lines matters to the map).
//!
//! Each scan the driver delivers is matched back to its log line by its sensor time stamp (the
//! emulator stamps a scan with the start of its period), and mapped once per
//! [`LogEstimator`] into three grids: the whole log, its first half and its second half (the last
//! two only for [`sharpness::consistency`]).
//!
//! The grid drops "self hits" by the youBot's geometry (`geometry::is_self_hit`: the strip
//! 0–68 mm behind the lens, within 0.2 m to either side). The logged robot is not a youBot, but
//! the published logs hold no reading under 200 mm, so the rule drops none of their returns.
//! Ranges beyond the 4 m free range are still mapped as hits, as the controller does (about 5 %
//! of the logs' distances).

use std::collections::BTreeMap;

use rota_firmware::drivers::urg::{UrgConfig, UrgDriver, UrgFaults, FIRST_STEP};
use rota_firmware::geometry::ScanRay;
use rota_firmware::geometry::{Point2, Pose2};
use rota_firmware::map::{GridGeometry, OccupancyGrid};
use rota_firmware::time::Instant;

use super::odometry::{DiffDriveConfig, DiffDriveOdometry};
use super::parse::{UrgLog, READINGS};
use super::sharpness::{self, Sharpness};
use super::{LogEstimator, FREE_RANGE_M, LASER_MOUNT};
use crate::devices::urg::{UrgEmulator, UrgEmulatorConfig, DEVICE_STEPS, SCAN_PERIOD_US};
use crate::link::ByteLink;
use crate::rig::CYCLE_US;
use crate::stack::on_big_stack;

/// Smallest cell the pipeline picks, metres.
pub const MIN_CELL_M: f32 = 0.02;
/// Cell sizes are rounded up to a multiple of this, metres.
const CELL_STEP_M: f64 = 0.005;
/// Simulated time allowed after the last line is fed for its scan to arrive, microseconds.
const TAIL_US: u64 = 1_000_000;
/// Simulated time allowed for the connect handshake before giving up, microseconds.
const CONNECT_US: u64 = 10_000_000;

/// How to map a log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PipelineConfig {
    /// The wheels, for odometry.
    pub odometry: DiffDriveConfig,
    /// The laser on the robot (robot frame, metres and radians).
    pub laser_mount: Pose2,
    /// How far a beam with no echo is taken as seen-free, metres.
    pub free_range_m: f32,
    /// Where the grid lies; `None` picks one from the odometry ([`grid_geometry_for_log`]).
    pub geometry: Option<GridGeometry>,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            odometry: DiffDriveConfig::CORESLAM_ROBOT,
            laser_mount: LASER_MOUNT,
            free_range_m: FREE_RANGE_M,
            geometry: None,
        }
    }
}

/// One estimator's maps and path.
pub struct MapRun {
    /// The estimator's name.
    pub name: String,
    /// The map of the whole log.
    pub grid: Box<OccupancyGrid>,
    /// The map of the scans from the log's first half of lines only.
    pub first_half: Box<OccupancyGrid>,
    /// The map of the scans from the second half only.
    pub second_half: Box<OccupancyGrid>,
    /// Robot pose each scan was mapped from, world frame (metres, radians), in scan order.
    pub trajectory: Vec<Pose2>,
    /// The map's figures of merit.
    pub sharpness: Sharpness,
}

/// What mapping a log produced.
pub struct LogMapping {
    /// Lines (scans) in the log.
    pub scans_in_log: usize,
    /// Lines the emulator sent as MD scan messages.
    pub scans_sent: usize,
    /// Scans the driver delivered and the pipeline mapped.
    pub scans_mapped: usize,
    /// 1-based line numbers of the scans sent but never delivered by the driver.
    pub dropped_lines: Vec<usize>,
    /// The driver's fault counters at the end.
    pub driver_faults: UrgFaults,
    /// Simulated time from the driver's first poll to the last scan, seconds.
    pub sim_time_s: f64,
    /// Distance the odometry says the axle centre travelled, metres.
    pub odometry_path_m: f64,
    /// The grid's geometry.
    pub geometry: GridGeometry,
    /// One entry per estimator, in the order given.
    pub runs: Vec<MapRun>,
}

/// Odometry poses of every line of `log` (axle centre, odometry frame).
pub fn odometry_poses(log: &UrgLog, config: DiffDriveConfig) -> (Vec<Pose2>, f64) {
    let mut odo = DiffDriveOdometry::new(config);
    let poses = log
        .scans
        .iter()
        .map(|s| odo.update(s.left_ticks, s.right_ticks))
        .collect();
    (poses, odo.path_length_m())
}

/// A 1001 x 1001 grid for a run along `poses`: centred on the middle of their bounding box,
/// which it covers with `margin_m` (metres) to spare on every side, with cells of at least
/// [`MIN_CELL_M`], rounded up to 5 mm.
pub fn grid_geometry_for_log(poses: &[Pose2], margin_m: f32) -> GridGeometry {
    let (mut x0, mut y0, mut x1, mut y1) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for p in poses
        .iter()
        .filter(|p| p.position.x.is_finite() && p.position.y.is_finite())
    {
        x0 = x0.min(f64::from(p.position.x));
        x1 = x1.max(f64::from(p.position.x));
        y0 = y0.min(f64::from(p.position.y));
        y1 = y1.max(f64::from(p.position.y));
    }
    let span = (x1 - x0).max(y1 - y0) + 2.0 * f64::from(margin_m);
    let cells = (OccupancyGrid::<1001, 1001>::WIDTH - 1) as f64;
    let cell = ((span / cells) / CELL_STEP_M - 1e-9).ceil() * CELL_STEP_M;
    GridGeometry {
        centre: Point2::new((0.5 * (x0 + x1)) as f32, (0.5 * (y0 + y1)) as f32),
        resolution_m: (cell as f32).max(MIN_CELL_M),
    }
}

struct Run {
    estimator: Box<dyn LogEstimator + Send>,
    grid: Box<OccupancyGrid>,
    first_half: Box<OccupancyGrid>,
    second_half: Box<OccupancyGrid>,
    trajectory: Vec<Pose2>,
}

/// Maps `log` once per estimator (see the module docs). Builds the megabyte-sized grids on a
/// thread with a large stack, so it may be called from any thread.
pub fn map_log(
    log: &UrgLog,
    config: &PipelineConfig,
    estimators: Vec<Box<dyn LogEstimator + Send>>,
) -> LogMapping {
    // The grids alone, no planner: a quarter of the firmware's stack is room enough.
    on_big_stack(64 << 20, "mapping", || {
        map_on_this_thread(log, config, estimators)
    })
}

fn map_on_this_thread(
    log: &UrgLog,
    config: &PipelineConfig,
    estimators: Vec<Box<dyn LogEstimator + Send>>,
) -> LogMapping {
    let (odometry, odometry_path_m) = odometry_poses(log, config.odometry);
    let geometry = config.geometry.unwrap_or_else(|| {
        grid_geometry_for_log(
            &odometry,
            config.free_range_m + config.laser_mount.position.x,
        )
    });
    let mut runs: Vec<Run> = estimators
        .into_iter()
        .map(|estimator| Run {
            estimator,
            grid: Box::new(OccupancyGrid::new(geometry)),
            first_half: Box::new(OccupancyGrid::new(geometry)),
            second_half: Box::new(OccupancyGrid::new(geometry)),
            trajectory: Vec::with_capacity(log.scans.len()),
        })
        .collect();

    let n = log.scans.len();
    let half = n / 2;
    let (mut host, mut port) = ByteLink::new().split();
    let mut urg = UrgEmulator::new(UrgEmulatorConfig::default());
    let mut driver = UrgDriver::new(UrgConfig::default());
    let mut scratch = Vec::with_capacity(4096);
    let mut rays: Vec<ScanRay> = Vec::with_capacity(READINGS);
    // Sensor time stamp (ms, 24 bits) of each scan sent -> its line index.
    let mut sent: BTreeMap<u32, usize> = BTreeMap::new();
    let mut delivered = vec![false; n];
    let mut next_line = 0usize;
    let mut scans_mapped = 0usize;
    let mut last_fed_at: Option<u64> = None;
    let mut last_scan_at = 0u64;
    let mut now_us = 0u64;
    loop {
        // The device side, as runner::serve_devices does for the URG.
        scratch.clear();
        port.read_all(&mut scratch);
        if !scratch.is_empty() {
            urg.receive(now_us, &scratch);
        }
        let mut fed_now: Vec<usize> = Vec::new();
        urg.poll(now_us, &mut |readings: &mut [u16; DEVICE_STEPS]| {
            readings.fill(0);
            if let Some(scan) = log.scans.get(next_line) {
                let first = usize::from(FIRST_STEP);
                readings[first..first + READINGS].copy_from_slice(&scan.ranges_mm);
                fed_now.push(next_line);
            }
            next_line += 1;
        });
        // A stream message for the period starting at `start` goes out at the first poll at or
        // after `start + period`: with 10 ms cycles and periods on 100 ms boundaries, exactly then.
        for (k, &line) in fed_now.iter().rev().enumerate() {
            let start = now_us.saturating_sub(SCAN_PERIOD_US * (k as u64 + 1));
            sent.insert(urg.sensor_time_ms(start), line);
            last_fed_at = Some(now_us);
        }
        scratch.clear();
        urg.drain_output(&mut scratch);
        port.write(&scratch);

        // The firmware side.
        if let Some(scan) = driver.poll(Instant::from_micros(now_us), &mut host) {
            let stamp = (scan.sensor_time_ms & 0x00FF_FFFF) as u32;
            if let Some(&line) = sent.get(&stamp) {
                rays.clear();
                rays.extend(scan.rays());
                for run in runs.iter_mut() {
                    map_scan(run, odometry[line], &rays, line < half, config);
                }
                delivered[line] = true;
                scans_mapped += 1;
                last_scan_at = now_us;
            }
        }

        now_us += CYCLE_US;
        let done = match last_fed_at {
            Some(t) if next_line >= n => {
                delivered.last().copied().unwrap_or(true) || now_us > t + TAIL_US
            }
            Some(_) => false,
            None => n == 0 || now_us > CONNECT_US,
        };
        if done {
            break;
        }
    }

    let scans_sent = sent.len();
    let dropped_lines = sent
        .values()
        .filter(|&&line| !delivered[line])
        .map(|&line| log.scans[line].line)
        .collect();
    let runs = runs
        .into_iter()
        .map(|r| {
            let sharpness = sharpness::measure(&r.grid, &r.first_half, &r.second_half);
            MapRun {
                name: r.estimator.name().to_string(),
                grid: r.grid,
                first_half: r.first_half,
                second_half: r.second_half,
                trajectory: r.trajectory,
                sharpness,
            }
        })
        .collect();
    LogMapping {
        scans_in_log: n,
        scans_sent,
        scans_mapped,
        dropped_lines,
        driver_faults: *driver.faults(),
        sim_time_s: last_scan_at as f64 * 1e-6,
        odometry_path_m,
        geometry,
        runs,
    }
}

fn map_scan(
    run: &mut Run,
    odometry: Pose2,
    rays: &[ScanRay],
    first: bool,
    config: &PipelineConfig,
) {
    run.estimator.on_odometry(odometry);
    let pose = run.estimator.on_scan(&run.grid, rays);
    run.trajectory.push(pose);
    let sensor = pose.compose(&config.laser_mount);
    let half = if first {
        &mut run.first_half
    } else {
        &mut run.second_half
    };
    for grid in [&mut run.grid, half] {
        grid.integrate_scan(&sensor, rays.iter().copied(), config.free_range_m);
        grid.clear_changes();
    }
}
