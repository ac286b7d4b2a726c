//! Criterion benchmarks of the per-scan work's parts on a synthetic world (a corridor with
//! boxes): integrating a 682-ray scan into the 1001 x 1001 grid, updating the clearance grid, and
//! a full clearway search across the 10 m map. `cargo bench -p rota-firmware`.

use criterion::{criterion_group, criterion_main, Criterion};
use rota_firmware::geometry::ScanRay;
use rota_firmware::geometry::{Point2, Pose2, URG_MOUNT};
use rota_firmware::map::{ClearanceGrid, GridGeometry, OccupancyGrid};
use rota_firmware::plan::clearway::{ClearwayConfig, ClearwayPlanner};
use rota_firmware::plan::{MapView, Planner};

#[path = "../tests/common/mod.rs"]
mod common;
use common::{scan, Aabb};

fn world() -> Vec<Aabb> {
    let mut b = vec![
        Aabb::new(-5.0, -5.0, 5.0, -4.9),
        Aabb::new(-5.0, 4.9, 5.0, 5.0),
        Aabb::new(-5.0, -5.0, -4.9, 5.0),
        Aabb::new(4.9, -5.0, 5.0, 5.0),
    ];
    for i in 0..6 {
        let x = -3.5 + i as f32 * 1.4;
        b.push(Aabb::new(
            x,
            -1.0 + (i % 2) as f32,
            x + 0.5,
            0.5 + (i % 2) as f32,
        ));
    }
    b
}

fn bench(_c: &mut Criterion) {
    let boxes = world();
    let poses: Vec<Pose2> = (0..40)
        .map(|i| Pose2::new(-4.0 + i as f32 * 0.2, -3.0, 0.3 + 0.02 * i as f32))
        .collect();
    let scans: Vec<Vec<ScanRay>> = poses.iter().map(|p| scan(&boxes, p)).collect();
    common::big_stack(move || {
        // The deployed sizes, named: clearway runs at any size, so nothing else would fix them.
        let mut grid: Box<OccupancyGrid> = Box::new(OccupancyGrid::new(GridGeometry::default()));
        let mut clearance: Box<ClearanceGrid> = Box::new(ClearanceGrid::new());
        clearance.reset(&grid);
        let mut c = Criterion::default().configure_from_args();
        let mut k = 0usize;
        c.bench_function("integrate_scan_682_rays_1cm", |b| {
            b.iter(|| {
                let i = k % poses.len();
                k += 1;
                grid.integrate_scan(
                    &poses[i].compose(&URG_MOUNT),
                    rota_firmware::geometry::consecutive_beams(scans[i].iter().copied()),
                    4.0,
                );
                clearance.apply_changes(&grid);
                grid.clear_changes();
            })
        });
        // The whole search in one step (the deployed planner spreads a long one over steps).
        let mut planner = Box::new(ClearwayPlanner::new(ClearwayConfig {
            search_slices: 1,
            ..ClearwayConfig::default()
        }));
        let start = Pose2::new(-4.2, -4.2, 0.0);
        c.bench_function("clearway_full_search_10m", |b| {
            b.iter(|| {
                planner.begin(start.position, Point2::new(4.2, 4.2));
                let view = MapView {
                    grid: &grid,
                    clearance: &clearance,
                };
                planner.step(&view, &start)
            })
        });
        c.final_summary();
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
