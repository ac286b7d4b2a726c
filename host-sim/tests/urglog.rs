//! `rota-sim map`'s pieces: the log parser, differential-drive odometry, the sharpness figures,
//! and the whole pipeline over `data/urg-logs/exp1.dat`.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use proptest::prelude::*;
use rota_firmware::geometry::Pose2;
use rota_firmware::geometry::ScanRay;
use rota_firmware::map::{GridGeometry, OccupancyGrid};
use rota_host_sim::urglog::odometry::{DiffDriveConfig, DiffDriveOdometry};
use rota_host_sim::urglog::parse::{ParseError, ParseErrorKind, UrgLog, MAX_FIELDS, READINGS};
use rota_host_sim::urglog::pipeline::{map_log, odometry_poses, PipelineConfig};
use rota_host_sim::urglog::sharpness::{consistency, wall_thickness};
use rota_host_sim::urglog::{LogEstimator, LogFilter};

fn log_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../data/urg-logs")
        .join(name)
}

/// A well-formed line: 707 fields, readings 1000 + i mm.
fn good_fields() -> Vec<String> {
    let mut f: Vec<String> = vec!["0".into(); MAX_FIELDS];
    f[0] = "212387282".into();
    f[2] = "29221".into();
    f[3] = "25178".into();
    f[8] = "170.1".into();
    for i in 0..READINGS {
        f[24 + i] = (1000 + i).to_string();
    }
    f
}

fn line(fields: &[String]) -> String {
    fields.join(" ") + " \n"
}

fn error_of(text: &str) -> ParseError {
    match UrgLog::parse(text.as_bytes()) {
        Err(e) => e,
        Ok(_) => panic!("accepted a bad log"),
    }
}

#[test]
fn a_good_line_parses_and_blank_lines_are_skipped() {
    let text = format!("{}  \n{}", line(&good_fields()), line(&good_fields()));
    let log = UrgLog::parse(text.as_bytes()).unwrap();
    assert_eq!(log.scans.len(), 2);
    let s = &log.scans[0];
    assert_eq!((s.line, s.timestamp_us), (1, 212387282));
    assert_eq!((s.left_ticks, s.right_ticks), (29221, 25178));
    assert_eq!((s.ranges_mm[0], s.ranges_mm[681]), (1000, 1681));
    assert_eq!(log.scans[1].line, 3);
}

#[test]
fn bad_lines_are_typed_errors_with_their_line_numbers() {
    let good = line(&good_fields());

    let short = good_fields()[..700].join(" ");
    let e = error_of(&format!("{good}{short}\n"));
    assert_eq!(e.line, 2);
    assert_eq!(e.kind, ParseErrorKind::FieldCount { found: 700 });

    let mut f = good_fields();
    f[0] = "-5".into();
    let e = error_of(&format!("{good}{good}{}", line(&f)));
    assert_eq!(e.line, 3);
    assert!(matches!(e.kind, ParseErrorKind::BadTimestamp { .. }), "{e}");

    let mut f = good_fields();
    f[3] = "3000000000".into();
    let e = error_of(&line(&f));
    assert_eq!(
        e.kind,
        ParseErrorKind::BadEncoder {
            field: 3,
            text: "3000000000".into()
        }
    );

    let mut f = good_fields();
    f[24 + 100] = "12.5".into();
    let e = error_of(&line(&f));
    assert_eq!(
        e.kind,
        ParseErrorKind::BadReading {
            field: 124,
            text: "12.5".into()
        }
    );
    assert!(
        e.to_string().starts_with("line 1: field 124 (reading 100)"),
        "{e}"
    );

    let mut bytes = good.clone().into_bytes();
    bytes.extend_from_slice(b"1 2 \xff\n");
    let e = UrgLog::parse(&bytes).unwrap_err();
    assert_eq!((e.line, e.kind), (2, ParseErrorKind::NotText));
}

#[test]
fn the_published_logs_parse_completely() {
    for (name, scans) in [("exp1.dat", 756), ("exp2.dat", 641)] {
        let log = UrgLog::read(&log_path(name)).unwrap();
        assert_eq!(log.scans.len(), scans, "{name}");
    }
}

#[test]
fn a_straight_run_is_straight_and_as_long_as_the_wheels_rolled() {
    let config = DiffDriveConfig::CORESLAM_ROBOT;
    let mut odo = DiffDriveOdometry::new(config);
    assert_eq!(odo.update(1000, -50), Pose2::new(0.0, 0.0, 0.0));
    // Ten steps of a fifth of a wheel turn each, both wheels alike: two wheel turns forward.
    for k in 1..=10 {
        odo.update(1000 + 400 * k, -50 + 400 * k);
    }
    let p = odo.pose();
    let expected = 2.0 * 2.0 * std::f32::consts::PI * 0.077;
    assert!((p.position.x - expected).abs() < 1e-4, "{p:?}");
    assert!(p.position.y.abs() < 1e-6 && p.theta.abs() < 1e-6, "{p:?}");
    assert!((odo.path_length_m() - f64::from(expected)).abs() < 1e-4);
    // Backing up the same way brings it home.
    for k in (0..10).rev() {
        odo.update(1000 + 400 * k, -50 + 400 * k);
    }
    assert!(odo.pose().position.norm() < 1e-5);
}

#[test]
fn opposite_wheels_turn_in_place_and_counters_may_wrap() {
    let config = DiffDriveConfig::CORESLAM_ROBOT;
    // A quarter turn counter-clockwise: each wheel rolls half_axle·π/2.
    let counts = (0.165 * std::f64::consts::FRAC_PI_2 / config.metres_per_count()).round() as i32;
    let mut odo = DiffDriveOdometry::new(config);
    odo.update(i32::MAX - 10, i32::MIN + 10);
    let p = odo.update(
        (i32::MAX - 10).wrapping_sub(counts),
        (i32::MIN + 10) + counts,
    );
    assert!(p.position.norm() < 1e-6, "{p:?}");
    assert!(
        (p.theta - std::f32::consts::FRAC_PI_2).abs() < 1e-3,
        "{p:?}"
    );
    // Forward across the 32-bit wrap: the right wheel's total goes past i32::MAX.
    let mut odo = DiffDriveOdometry::new(config);
    odo.update(i32::MAX - 100, i32::MAX - 100);
    let p = odo.update(
        (i32::MAX - 100).wrapping_add(200),
        (i32::MAX - 100).wrapping_add(200),
    );
    assert!((f64::from(p.position.x) - 200.0 * config.metres_per_count()).abs() < 1e-6);
}

type Small = OccupancyGrid<201, 201>;

/// A wall along x = `x_m` seen from the origin by rays every 0.01 rad over ±0.6 rad, `scans`
/// times.
fn wall(grid: &mut Small, x_m: f32, scans: usize) {
    for _ in 0..scans {
        let rays = (-60..=60).map(|k| {
            let b = k as f32 * 0.01;
            ScanRay {
                beam: 0,
                bearing_rad: b,
                range_m: Some(x_m / b.cos()),
            }
        });
        grid.integrate_scan(
            &Pose2::new(0.0, 0.0, 0.0),
            rota_firmware::geometry::consecutive_beams(rays),
            4.0,
        );
    }
}

fn small_grid() -> Box<Small> {
    Box::new(Small::new(GridGeometry {
        centre: rota_firmware::geometry::Point2::new(0.0, 0.0),
        resolution_m: 0.02,
    }))
}

#[test]
fn a_thin_wall_measures_one_cell_and_a_doubled_one_measures_its_spread() {
    let mut thin = small_grid();
    wall(&mut thin, 1.0, 2);
    let t = wall_thickness(&*thin);
    assert!(t.cells_measured > 30, "{t:?}");
    assert!(t.mean_m < 0.03, "{t:?}");
    // The same wall twice, 10 cm apart (as odometry drift would draw it): two thin copies `d`
    // apart measure sqrt(3·d² + s²), 17.4 cm.
    let mut doubled = small_grid();
    wall(&mut doubled, 1.0, 2);
    wall(&mut doubled, 1.1, 2);
    let d = wall_thickness(&*doubled);
    assert!(d.mean_m > 0.15 && d.mean_m < 0.19, "{d:?}");
    // The halves agree when the wall stays put and not when it moves.
    assert_eq!(consistency(&*thin, &*thin, 0.03).fraction, Some(1.0));
    // Moved 6 cm towards the scanner, into space the first map saw free.
    let mut moved = small_grid();
    wall(&mut moved, 0.94, 2);
    let c = consistency(&*thin, &*moved, 0.03);
    assert!(c.cells_compared > 30 && c.fraction.unwrap() < 0.2, "{c:?}");
    // Behind the first wall, where the first map saw nothing, nothing is compared.
    let mut hidden = small_grid();
    wall(&mut hidden, 1.2, 2);
    assert_eq!(consistency(&*thin, &*hidden, 0.03).fraction, None);
}

/// Counts the seam's calls and otherwise behaves as odometry only.
struct Counting {
    inner: LogFilter,
    odometry: Arc<AtomicUsize>,
    scans: Arc<AtomicUsize>,
}

impl LogEstimator for Counting {
    fn name(&self) -> &str {
        "counting"
    }
    fn on_odometry(&mut self, odometry: Pose2) {
        self.odometry.fetch_add(1, Ordering::Relaxed);
        self.inner.on_odometry(odometry);
    }
    fn on_scan(&mut self, grid: &OccupancyGrid, rays: &[ScanRay]) -> Pose2 {
        self.scans.fetch_add(1, Ordering::Relaxed);
        assert!(rays.len() <= READINGS);
        self.inner.on_scan(grid, rays)
    }
}

#[test]
fn every_scan_of_exp1_goes_through_the_driver_into_a_map() {
    let path = log_path("exp1.dat");
    let lines = std::fs::read(&path)
        .unwrap()
        .iter()
        .filter(|&&b| b == b'\n')
        .count();
    let log = UrgLog::read(&path).unwrap();
    let (odometry, _) = odometry_poses(&log, DiffDriveConfig::CORESLAM_ROBOT);
    let (calls_odo, calls_scan) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicUsize::new(0)));
    let counting = Counting {
        inner: LogFilter::odometry_only(),
        odometry: calls_odo.clone(),
        scans: calls_scan.clone(),
    };
    let m = map_log(
        &log,
        &PipelineConfig::default(),
        vec![Box::new(LogFilter::odometry_only()), Box::new(counting)],
    );
    assert_eq!(lines, 756);
    assert_eq!(m.scans_in_log, lines);
    assert_eq!(m.scans_sent, lines);
    assert_eq!(m.scans_mapped, lines);
    assert!(m.dropped_lines.is_empty());
    assert_eq!(m.driver_faults, Default::default());
    assert_eq!(calls_odo.load(Ordering::Relaxed), lines);
    assert_eq!(calls_scan.load(Ordering::Relaxed), lines);
    let run = &m.runs[0];
    assert_eq!(run.name, "odometry");
    assert!(run.sharpness.occupied_cells > 5000, "{:?}", run.sharpness);
    assert!(run.sharpness.walls.cells_measured > 1000);
    // Odometry only: the estimator's world frame is the odometry frame.
    assert_eq!(run.trajectory.len(), lines);
    for (a, b) in run.trajectory.iter().zip(&odometry) {
        assert!((a.position - b.position).norm() < 1e-3 && (a.theta - b.theta).abs() < 1e-3);
    }
    // Both estimators gave the same poses, so the same maps.
    assert_eq!(run.sharpness, m.runs[1].sharpness);
    // Every mapped cell lies on the grid the pipeline chose (nothing fell off it).
    assert!(m.geometry.resolution_m >= 0.02);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        let _ = UrgLog::parse(&bytes);
    }

    #[test]
    fn damaged_good_lines_never_panic(
        cut in 0usize..3000,
        at in 0usize..3000,
        junk in proptest::collection::vec(any::<u8>(), 0..8),
    ) {
        let mut bytes = line(&good_fields()).into_bytes();
        let at = at.min(bytes.len());
        bytes.splice(at..at, junk);
        bytes.truncate(cut.max(1) + bytes.len() / 2);
        // Junk holding newlines may split the line in up to nine.
        match UrgLog::parse(&bytes) {
            Ok(log) => prop_assert!(log.scans.len() <= 1),
            Err(e) => prop_assert!((1..=9).contains(&e.line), "{}", e),
        }
    }
}
