//! Whole-mission benchmark: the firmware's per-scan work (map update + route check/replan +
//! control) timed inside full simulated missions, on the thesis's complex world and on Moving AI
//! rooms and maze maps and a BARN cylinder world shipped in `data/`.
//!
//! `cargo bench -p rota-host-sim --bench missions` (or `make bench`) prints one row per mission:
//! outcome, simulated and wall time, speed-up over real time, and the p50/p99/max of the per-scan
//! cycle in microseconds. The README's figures come from this command.
//!
//! Scenarios for the grid maps come from their `.scen` files: the first lines whose start and goal
//! leave room for the robot and whose optimal length is 2..12 m, so each run is a real mission.

use rota_firmware::plan::PlannerKind;
use rota_host_sim::noise::NoiseModel;
use rota_host_sim::runner::{percentile, run_mission, MissionSpec};
use rota_host_sim::world::{Pose, World, WorldOptions};
use std::path::{Path, PathBuf};

struct Case {
    name: String,
    world: World,
    start: Pose,
    goal: (f64, f64),
    planner: PlannerKind,
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scenarios(map: &str, cell: f64, want: usize) -> Vec<Case> {
    let path = root().join("data/movingai").join(map);
    let options = WorldOptions {
        cell_size_m: Some(cell),
        bounds: None,
    };
    let world = match World::load(&path, &options) {
        Ok(w) => w,
        Err(e) => panic!("{}: {e}", path.display()),
    };
    let scen = std::fs::read_to_string(path.with_extension("map.scen")).unwrap_or_default();
    let [x0, _, _, y1] = world.bounds();
    let to_world = |col: f64, row: f64| (x0 + (col + 0.5) * cell, y1 - (row + 0.5) * cell);
    let mut out = Vec::new();
    for line in scen.lines().skip(1) {
        let f: Vec<&str> = line.split('\t').collect();
        if f.len() < 9 {
            continue;
        }
        let n = |i: usize| f[i].trim().parse::<f64>().unwrap_or(f64::NAN);
        let (sx, sy, gx, gy, opt) = (n(4), n(5), n(6), n(7), n(8));
        let len_m = opt * cell;
        if !(2.0..=12.0).contains(&len_m) {
            continue;
        }
        let s = to_world(sx, sy);
        let g = to_world(gx, gy);
        if !world.roomy_at(s, 0.15) || !world.roomy_at(g, 0.15) {
            continue;
        }
        let theta = (g.1 - s.1).atan2(g.0 - s.0);
        out.push(Case {
            name: format!("{map}@{cell}m #{}", out.len() + 1),
            world: World::load(&path, &options).expect("loaded once already"),
            start: Pose {
                x: s.0,
                y: s.1,
                theta,
            },
            goal: g,
            planner: PlannerKind::Clearway,
        });
        if out.len() == want {
            break;
        }
    }
    out
}

fn scene(file: &str, planner: PlannerKind) -> Case {
    let path = root().join(file);
    let world = World::load(&path, &WorldOptions::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    Case {
        name: format!("{file} ({})", planner.name()),
        start: world.start().expect("scene has a start"),
        goal: world.goal().expect("scene has a goal"),
        world,
        planner,
    }
}

fn main() {
    // `cargo bench` passes --bench; a filter argument selects cases by substring.
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with("--"));
    let mut cases = vec![
        scene("worlds/thesis-complex.toml", PlannerKind::Clearway),
        scene("worlds/thesis-complex.toml", PlannerKind::Thesis),
        scene("worlds/thesis-simple.toml", PlannerKind::Clearway),
    ];
    cases.extend(scenarios("maze512-32-0.map", 0.05, 3));
    cases.extend(scenarios("64room_000.map", 0.05, 2));
    cases.extend(scenarios("32room_000.map", 0.05, 2));
    let barn = root().join("data/barn/world_0_cylinders.csv");
    if let Ok(world) = World::load(
        &barn,
        &WorldOptions {
            cell_size_m: None,
            bounds: Some([-4.5, 0.0, 0.0, 14.0]),
        },
    ) {
        cases.push(Case {
            name: "barn world_0".into(),
            world,
            start: Pose {
                x: -2.0,
                y: 3.0,
                theta: std::f64::consts::FRAC_PI_2,
            },
            goal: (-2.0, 13.0),
            planner: PlannerKind::Clearway,
        });
    }
    println!(
        "| mission | outcome | sim s | wall s | x real time | scans | p50 µs | p99 µs | max µs |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut all = Vec::new();
    for case in cases {
        if filter.as_deref().is_some_and(|f| !case.name.contains(f)) {
            continue;
        }
        let spec = MissionSpec {
            start: case.start,
            goal: case.goal,
            planner: case.planner,
            noise: NoiseModel::None,
            seed: 1,
            max_sim_time_s: 600.0,
            goal_as_latlon: true,
            progress: false,
            faults: Vec::new(),
            base: Default::default(),
        };
        let t = std::time::Instant::now();
        let r = run_mission(&case.world, &spec, None);
        let wall = t.elapsed().as_secs_f64();
        if case.planner == PlannerKind::Clearway {
            all.extend_from_slice(&r.cycle_us);
        }
        println!(
            "| {} | {} | {:.1} | {:.2} | {:.0} | {} | {} | {} | {} |",
            case.name,
            r.outcome.name(),
            r.sim_time_s,
            wall,
            r.sim_time_s / wall.max(1e-9),
            r.cycles,
            percentile(&r.cycle_us, 50.0),
            percentile(&r.cycle_us, 99.0),
            r.cycle_us.iter().max().copied().unwrap_or(0),
        );
    }
    println!(
        "\nclearway, all missions: {} scans, p50 {} µs, p99 {} µs, max {} µs",
        all.len(),
        percentile(&all, 50.0),
        percentile(&all, 99.0),
        all.iter().max().copied().unwrap_or(0)
    );
}
