//! The per-scan work's stages counted in instructions with iai-callgrind, so a change of a few
//! percent shows run to run (wall-time benches stay in criterion: `firmware/benches`).
//!
//! `make bench-instructions` (needs valgrind and `iai-callgrind-runner` of the same version as the
//! `iai-callgrind` dev-dependency). The input is a committed recording of the thesis's complex
//! world's mission (`fixtures/thesis-complex.rec`, written by `cargo bench -p rota-host-sim
//! --bench replan -- --write-fixture`): the maps are built from its first scans, as the firmware
//! built them, and each stage runs once on the next scan, at the firmware's real sizes (the
//! 1001 x 1001 fine grid, the 251 x 251 clearance grid, 682-ray scans).
//!
//! Stages: a scan into the fine grid; the clearance grid's update from its change log; clearway's
//! route check (a scan that leaves the route clear); a re-plan (a search across the mission's
//! map from where the robot stands, and the route it gives); one scan match against the grid.

#[path = "common/recording.rs"]
mod recording;

use iai_callgrind::{library_benchmark, library_benchmark_group, main};
use recording::{Frame, Recording};
use rota_firmware::drivers::urg::Scan;
use rota_firmware::estimate::{MatchConfig, ScanMatcher};
use rota_firmware::geometry::{Point2, URG_MOUNT};
use rota_firmware::map::{ClearanceGrid, OccupancyGrid};
use rota_firmware::plan::clearway::{ClearwayConfig, ClearwayPlanner};
use rota_firmware::plan::{Decision, MapView, Planner};
use std::hint::black_box;

/// The scan the stages run on: far enough into the mission that the map holds the walls around
/// the start and clearway has a route that this scan leaves clear.
const AT: usize = 30;

/// The maps and the planner as the firmware had them just before scan `at`.
struct Stage {
    grid: Box<OccupancyGrid>,
    clearance: Box<ClearanceGrid>,
    planner: Box<ClearwayPlanner>,
    frame: Frame,
    scan: Scan,
    goal: Point2,
}

fn fixture() -> Recording {
    let path = recording::root().join("host-sim/benches/fixtures/thesis-complex.rec");
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    recording::read(&bytes)
        .and_then(|r| r.into_iter().next())
        .expect("a recording")
}

/// A zeroed box: all-zero bytes are a valid value of the firmware's maps and planner (their
/// docs say so), and building them by value would need megabytes of stack.
fn zeroed<T>() -> Box<T> {
    let layout = std::alloc::Layout::new::<T>();
    // SAFETY: only used for the firmware types whose docs promise all-zero bytes are valid (all
    // of them megabytes, so the layout is never zero-sized); a null pointer is refused.
    unsafe {
        let p = std::alloc::alloc_zeroed(layout) as *mut T;
        if p.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        Box::from_raw(p)
    }
}

fn stage(at: usize) -> Stage {
    let rec = fixture();
    let mut grid: Box<OccupancyGrid> = zeroed();
    grid.reset(rec.geometry);
    let mut clearance: Box<ClearanceGrid> = zeroed();
    clearance.reset(&grid);
    let mut planner: Box<ClearwayPlanner> = zeroed();
    // Whole searches: a re-plan is measured as the search it is, not as its first slice.
    planner.init(ClearwayConfig {
        search_slices: 1,
        ..ClearwayConfig::default()
    });
    let start = rec.frames[0].pose.position;
    planner.begin(start, rec.goal);
    for frame in &rec.frames[..at] {
        grid.integrate_scan(&frame.sensor(), frame.scan().rays(), 4.0);
        clearance.apply_changes(&grid);
        let view = MapView {
            grid: &grid,
            clearance: &clearance,
        };
        planner.step(&view, &frame.pose);
        grid.clear_changes();
    }
    let frame = rec.frames[at].clone();
    Stage {
        grid,
        clearance,
        planner,
        scan: frame.scan(),
        frame,
        goal: rec.goal,
    }
}

/// [`stage`] with scan `at` already in the fine grid (its changes not yet consumed).
fn integrated(at: usize) -> Stage {
    let mut s = stage(at);
    s.grid.integrate_scan(&s.frame.sensor(), s.scan.rays(), 4.0);
    s
}

/// [`integrated`] with the clearance grid brought up to date too.
fn mapped(at: usize) -> Stage {
    let mut s = integrated(at);
    s.clearance.apply_changes(&s.grid);
    s
}

/// [`mapped`] with a planner that has no route yet, so its step searches from scratch.
fn unplanned(at: usize) -> Stage {
    let mut s = mapped(at);
    s.planner.begin(s.frame.pose.position, s.goal);
    s
}

#[library_benchmark]
#[bench::thesis_complex(stage(AT))]
fn scan_into_grid(mut s: Stage) -> Stage {
    s.grid.integrate_scan(&s.frame.sensor(), s.scan.rays(), 4.0);
    s
}

#[library_benchmark]
#[bench::thesis_complex(integrated(AT))]
fn clearance_update(mut s: Stage) -> Stage {
    s.clearance.apply_changes(&s.grid);
    s
}

#[library_benchmark]
#[bench::thesis_complex(mapped(AT))]
fn route_check(mut s: Stage) -> (Stage, Decision) {
    let before = s.planner.stats();
    let view = MapView {
        grid: &s.grid,
        clearance: &s.clearance,
    };
    let d = s.planner.step(&view, &s.frame.pose);
    // A scan that forced a search would measure the re-plan instead: refuse to report it.
    assert_eq!(
        s.planner.stats().searches,
        before.searches,
        "scan {AT} re-planned"
    );
    (s, d)
}

#[library_benchmark]
#[bench::thesis_complex(unplanned(AT))]
fn replan(mut s: Stage) -> (Stage, Decision) {
    let view = MapView {
        grid: &s.grid,
        clearance: &s.clearance,
    };
    let d = s.planner.step(&view, &s.frame.pose);
    (s, d)
}

#[library_benchmark]
#[bench::thesis_complex(stage(AT))]
fn scan_match(s: Stage) -> Stage {
    let matcher = ScanMatcher::new(MatchConfig::default());
    let guess = s.frame.pose;
    let r = matcher.match_scan(&s.grid, &guess, &URG_MOUNT, s.scan.rays());
    let _ = black_box(r);
    s
}

library_benchmark_group!(
    name = stages;
    benchmarks = scan_into_grid, clearance_update, route_check, replan, scan_match
);

main!(library_benchmark_groups = stages);
