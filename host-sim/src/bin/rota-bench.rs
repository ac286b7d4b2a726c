//! `rota-bench`: the planners side by side on every shipped world set; writes `BENCHMARKS.md`.
//!
//! `make bench` runs it (`cargo run --release -p rota-host-sim --bin rota-bench`). It calls the
//! simulator's library directly, two missions at a time (the development machine has two cores),
//! and writes:
//! - `target/bench/missions.jsonl`: one JSON line per mission (what `rota-sim run --json` prints,
//!   plus the set, the known-map verdict and the command that reproduces it);
//! - `target/bench/suite.json`: the tables' figures;
//! - `BENCHMARKS.md` and its pictures in `docs/benchmarks/`.
//!
//! `BENCH_DIR` replaces `target/bench` (relative to the repository root) for all of these and for
//! the other benches' `instructions.json` and `replan.json`, which it renders when present.
//!
//! Flags: `--quick` (or `BENCH_QUICK=1`): a small subset for smoke use; `--threads N` (2);
//! `--out PATH` (BENCHMARKS.md); `--render-only`: re-render BENCHMARKS.md from
//! `target/bench/suite.json` (e.g. after the instruction-count benches wrote their JSON);
//! `--no-pictures`; `--speed-only [--reps N]`: only the simulator-speed missions, printed as JSON
//! lines (to profile them).
//!
//! World sets (each mission once per planner, no noise, seed 1, goal as latitude/longitude):
//! - `shipped`: `worlds/*.toml` with their own start and goal;
//! - `movingai`: the `data/movingai/*.map.scen` scenarios, at a per-map cell size chosen so the
//!   map's corridors and doors are wider than the youBot ([`MOVINGAI`]), cropped to the
//!   scenario's box plus [`CROP_MARGIN_M`] so the firmware's map keeps fine cells;
//! - `barn`: the 300 BARN worlds of `data/barn/` from (−2, 3) to (−2, 13) in walls at
//!   x = −4.5, 0 and y = 0, 14;
//! - `generated`: the committed `worlds/generated/*.toml` plus worlds drawn here by
//!   `world::generate` from fixed seeds, some with walled-in goals.
//!
//! "Solvable" is decided with full knowledge: the inscribed-circle robot of
//! `world::shortest` (0.21 m radius) has a route ([`DiscGrid`]); its length is the path ratio's
//! denominator.

use rota_firmware::plan::PlannerKind;
use rota_host_sim::noise::NoiseModel;
use rota_host_sim::picture::{Caption, MissionPictures};
use rota_host_sim::runner::{
    percentile, run_mission, run_mission_observed, MissionObserver, MissionSpec, Outcome,
};
use rota_host_sim::world::generate::{generate, Kind};
use rota_host_sim::world::shortest::{
    polyline_length_m, DiscGrid, ROBOT_RADIUS_M, SHORTEST_CELL_M,
};
use rota_host_sim::world::{scen, Pose, World, WorldFormat, WorldOptions};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Longest simulated mission, seconds: `rota-sim run`'s default, long enough for the thesis
/// planner's backtracking on the shipped worlds.
const MAX_SIM_TIME_S: f64 = 900.0;
/// The BARN worlds' free region (m) and mission.
const BARN_BOUNDS: [f64; 4] = [-4.5, 0.0, 0.0, 14.0];
const BARN_START: (f64, f64) = (-2.0, 3.0);
const BARN_GOAL: (f64, f64) = (-2.0, 13.0);
/// The BARN metric's time limit, seconds (the challenge's `run.py`).
const BARN_TIMEOUT_S: f64 = 100.0;
/// Margin around a Moving AI scenario's start and goal that stays in the world, metres.
const CROP_MARGIN_M: f64 = 3.0;
/// Moving AI scenarios whose optimal length (m, at the map's cell size) lies in this range.
const SCEN_LENGTH_M: (f64, f64) = (5.0, 12.0);
/// Start and goal must leave this much room (m) round the footprint at every heading.
const ROOMY_M: f64 = 0.15;

/// Moving AI maps and their cell size (m): the narrowest passage (door, corridor, gap between
/// clutter cells) in cells times the cell size must exceed the youBot's 0.38 m width.
const MOVINGAI: [(&str, f64, &str); 17] = [
    ("8room_000", 0.6, "1-cell doors → 0.6 m"),
    ("16room_000", 0.6, "1-cell doors → 0.6 m"),
    ("32room_000", 0.6, "1-cell doors → 0.6 m"),
    ("64room_000", 0.6, "1-cell doors → 0.6 m"),
    ("maze512-1-0", 0.6, "1-cell corridors → 0.6 m"),
    ("maze512-4-0", 0.15, "4-cell corridors → 0.6 m"),
    ("maze512-8-0", 0.08, "8-cell corridors → 0.64 m"),
    ("maze512-32-0", 0.05, "32-cell corridors → 1.6 m"),
    ("random512-10-0", 0.6, "1-cell gaps → 0.6 m"),
    ("random512-20-0", 0.6, "1-cell gaps → 0.6 m"),
    ("random512-30-0", 0.6, "1-cell gaps → 0.6 m"),
    ("random512-40-0", 0.6, "1-cell gaps → 0.6 m"),
    ("Berlin_0_512", 0.2, "streets ≥ 3 cells → ≥ 0.6 m"),
    ("Boston_0_512", 0.2, "streets ≥ 3 cells → ≥ 0.6 m"),
    ("Paris_0_512", 0.2, "streets ≥ 3 cells → ≥ 0.6 m"),
    ("arena", 0.3, "passages ≥ 2 cells → ≥ 0.6 m"),
    ("den520d", 0.2, "corridors ≥ 3 cells → ≥ 0.6 m"),
];

/// Generated worlds drawn by the bench: (kind, seed, walled in).
const GENERATED_SEED: u64 = 300;

const PLANNERS: [PlannerKind; 2] = [PlannerKind::Clearway, PlannerKind::Thesis];

/// One start/goal pair in one world, run once per planner.
struct Case {
    set: &'static str,
    name: String,
    world: World,
    start: Pose,
    goal: (f64, f64),
    /// `rota-sim run` arguments that load the same world, start and goal.
    args: String,
    /// BARN: the reference length (m) of `labels-youbot.tsv` for the 0.19 m disc.
    barn_ref_m: Option<f64>,
    /// Draw a picture of each planner's mission under this file stem.
    picture: Option<String>,
}

/// One mission's figures.
#[derive(Clone)]
struct Mission {
    set: &'static str,
    name: String,
    planner: PlannerKind,
    solvable: bool,
    shortest_m: Option<f64>,
    outcome: Outcome,
    returned_to_start: bool,
    collisions: u32,
    path_length_m: f64,
    sim_time_s: f64,
    time_to_goal_s: f64,
    wall_s: f64,
    cycle_us: Vec<u64>,
    barn_score: Option<f64>,
    args: String,
}

impl Mission {
    fn ratio(&self) -> Option<f64> {
        match (self.outcome, self.shortest_m) {
            (Outcome::Reached, Some(d)) if d > 0.0 => Some(self.path_length_m / d),
            _ => None,
        }
    }

    fn json(&self) -> Value {
        json!({
            "set": self.set,
            "mission": self.name,
            "planner": self.planner.name(),
            "solvable": self.solvable,
            "shortest_path_m": self.shortest_m.map(r3),
            "outcome": self.outcome.name(),
            "returned_to_start": self.returned_to_start,
            "collisions": self.collisions,
            "path_length_m": r3(self.path_length_m),
            "path_ratio": self.ratio().map(r3),
            "sim_time_s": r3(self.sim_time_s),
            "time_to_goal_s": r3(self.time_to_goal_s),
            "wall_time_s": r3(self.wall_s),
            "x_real_time": r3(self.sim_time_s / self.wall_s.max(1e-9)),
            "cycles": self.cycle_us.len(),
            "cycle_us_p50": percentile(&self.cycle_us, 50.0),
            "cycle_us_p99": percentile(&self.cycle_us, 99.0),
            "cycle_us_max": self.cycle_us.iter().max().copied().unwrap_or(0),
            "barn_score": self.barn_score.map(|v| (v * 1e4).round() / 1e4),
            "command": format!("rota-sim run {} --planner {} --seed 1 --json", self.args, self.planner.name()),
        })
    }
}

fn r3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn shipped(quick: bool) -> Vec<Case> {
    let mut names: Vec<PathBuf> = std::fs::read_dir(root().join("worlds"))
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    names.retain(|p| p.extension().is_some_and(|e| e == "toml"));
    names.sort();
    if quick {
        names.retain(|p| p.to_string_lossy().contains("thesis-"));
    }
    names
        .into_iter()
        .filter_map(|p| {
            let w = World::load(&p, &WorldOptions::default()).ok()?;
            let stem = p.file_stem()?.to_string_lossy().to_string();
            Some(Case {
                set: "shipped",
                start: w.start()?,
                goal: w.goal()?,
                world: w,
                args: format!("--world worlds/{stem}.toml"),
                picture: matches!(stem.as_str(), "thesis-complex" | "doorway")
                    .then(|| stem.clone()),
                name: stem,
                barn_ref_m: None,
            })
        })
        .collect()
}

/// The Moving AI cases, and a line per map left out (why).
fn movingai(quick: bool) -> (Vec<Case>, Vec<String>) {
    let mut out = Vec::new();
    let mut skipped = Vec::new();
    for (i, &(map, cell, _)) in MOVINGAI.iter().enumerate() {
        if quick && i % 4 != 3 {
            continue;
        }
        let scen_path = root().join(format!("data/movingai/{map}.map.scen"));
        let Ok(all) = scen::load(&scen_path) else {
            eprintln!("skipped {map}: no scenario file");
            continue;
        };
        let Some(first) = all.first() else { continue };
        let map_path = first.map_path(&scen_path);
        let Ok(full) = World::load(
            &map_path,
            &WorldOptions {
                cell_size_m: Some(cell),
                bounds: None,
            },
        ) else {
            eprintln!("skipped {map}: map did not load");
            continue;
        };
        // Every scenario of the wanted length whose ends leave room, in file order; take the
        // ones a third and two thirds of the way through (deterministic, spread over buckets).
        let fit: Vec<usize> = all
            .iter()
            .enumerate()
            .filter(|(_, s)| {
                let l = s.optimal_length_m(cell);
                l >= SCEN_LENGTH_M.0
                    && l <= SCEN_LENGTH_M.1
                    && full.roomy_at(s.start_m(cell), ROOMY_M)
                    && full.roomy_at(s.goal_m(cell), ROOMY_M)
            })
            .map(|(k, _)| k)
            .collect();
        let picks: Vec<usize> = if fit.is_empty() {
            Vec::new()
        } else if quick {
            vec![fit[fit.len() / 2]]
        } else {
            let mut v = vec![fit[fit.len() / 3], fit[(2 * fit.len()) / 3]];
            v.dedup();
            v
        };
        if picks.is_empty() {
            skipped.push(format!(
                "`{map}` at {cell} m: no scenario of 5–12 m whose start and goal leave room for the robot"
            ));
        }
        for index in picks {
            let s = &all[index];
            let (a, b) = (s.start_m(cell), s.goal_m(cell));
            let ext = full.bounds();
            let crop = [
                (a.0.min(b.0) - CROP_MARGIN_M).max(ext[0]),
                (a.1.min(b.1) - CROP_MARGIN_M).max(ext[1]),
                (a.0.max(b.0) + CROP_MARGIN_M).min(ext[2]),
                (a.1.max(b.1) + CROP_MARGIN_M).min(ext[3]),
            ];
            let Ok(world) = World::load(
                &map_path,
                &WorldOptions {
                    cell_size_m: Some(cell),
                    bounds: Some(crop),
                },
            ) else {
                continue;
            };
            out.push(Case {
                set: "movingai",
                name: format!("{map} #{index} @{cell} m"),
                world,
                start: Pose {
                    x: a.0,
                    y: a.1,
                    theta: s.start_heading_rad(),
                },
                goal: b,
                args: format!(
                    "--scen data/movingai/{map}.map.scen --index {index} --cell-size {cell} --bounds {:.3},{:.3},{:.3},{:.3}",
                    crop[0], crop[1], crop[2], crop[3]
                ),
                barn_ref_m: None,
                picture: (out.is_empty()).then(|| format!("movingai-{map}-{index}")),
            });
        }
    }
    (out, skipped)
}

fn barn_labels() -> BTreeMap<usize, f64> {
    let text =
        std::fs::read_to_string(root().join("data/barn/labels-youbot.tsv")).unwrap_or_default();
    let mut out = BTreeMap::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split('\t').collect();
        if f.len() < 5 {
            continue;
        }
        let n = f[0]
            .trim_start_matches("world_")
            .trim_end_matches("_cylinders.csv")
            .parse::<usize>();
        if let (Ok(n), Ok(r)) = (n, f[4].trim().parse::<f64>()) {
            out.insert(n, r);
        }
    }
    out
}

fn barn(quick: bool) -> Vec<Case> {
    let labels = barn_labels();
    let ids: Vec<usize> = if quick {
        vec![0, 100, 200, 299]
    } else {
        (0..300).collect()
    };
    let mut out = Vec::new();
    for n in ids {
        let rel = format!("data/barn/world_{n}_cylinders.csv");
        let Ok(world) = World::load(
            &root().join(&rel),
            &WorldOptions {
                cell_size_m: None,
                bounds: Some(BARN_BOUNDS),
            },
        ) else {
            eprintln!("skipped {rel}");
            continue;
        };
        out.push(Case {
            set: "barn",
            name: format!("world_{n}"),
            world,
            start: Pose {
                x: BARN_START.0,
                y: BARN_START.1,
                theta: std::f64::consts::FRAC_PI_2,
            },
            goal: BARN_GOAL,
            args: format!("--world {rel} --bounds -4.5,0,0,14 --start -2,3,1.5708 --goal -2,13"),
            barn_ref_m: labels.get(&n).copied(),
            picture: (n == 0).then(|| "barn-world_0".to_string()),
        });
    }
    out
}

fn generated(quick: bool) -> Vec<Case> {
    let mut out = Vec::new();
    let dir = root().join("worlds/generated");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    names.retain(|p| p.extension().is_some_and(|e| e == "toml"));
    names.sort();
    if quick {
        names.retain(|p| {
            let s = p.to_string_lossy();
            s.ends_with("-1.toml") && (s.contains("maze") || s.contains("office"))
        });
    }
    for p in names {
        let Ok(w) = World::load(&p, &WorldOptions::default()) else {
            continue;
        };
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let (Some(start), Some(goal)) = (w.start(), w.goal()) else {
            continue;
        };
        out.push(Case {
            set: "generated",
            args: format!("--world worlds/generated/{stem}.toml"),
            picture: (stem == "office-walled-1").then(|| format!("generated-{stem}")),
            name: stem,
            world: w,
            start,
            goal,
            barn_ref_m: None,
        });
    }
    // Freshly drawn worlds: every kind once, and four of them walled in.
    let draws: Vec<(Kind, bool)> = Kind::ALL
        .iter()
        .map(|&k| (k, false))
        .chain(
            [Kind::ALL[0], Kind::ALL[2], Kind::ALL[5], Kind::ALL[6]]
                .iter()
                .map(|&k| (k, true)),
        )
        .collect();
    let draws = if quick { &draws[..2] } else { &draws[..] };
    for &(kind, walled) in draws {
        let Ok(g) = generate(kind, GENERATED_SEED, walled) else {
            eprintln!("generate {} failed", kind.name());
            continue;
        };
        let Ok(w) = World::parse(&g.text, WorldFormat::Scene, &WorldOptions::default()) else {
            continue;
        };
        let (Some(start), Some(goal)) = (w.start(), w.goal()) else {
            continue;
        };
        let wall = if walled { " --walled-in" } else { "" };
        out.push(Case {
            set: "generated",
            name: format!(
                "{}-{GENERATED_SEED}{}",
                kind.name(),
                if walled { "-walled" } else { "" }
            ),
            world: w,
            start,
            goal,
            args: format!(
                "--world <(rota-sim generate --kind {} --seed {GENERATED_SEED}{wall})",
                kind.name()
            ),
            barn_ref_m: None,
            picture: None,
        });
    }
    out
}

/// The BARN metric (`run.py` of the challenge, ../barn/README.md): success × (ref/2) /
/// clip(t, 2·ref/2, 8·ref/2), with `ref` the reference length (m) at 2 m/s nominal; success is
/// reaching the goal without contact within 100 s.
fn barn_score(reached: bool, contact: bool, t_s: f64, ref_m: f64) -> f64 {
    let opt = ref_m / 2.0;
    if !reached || contact || t_s > BARN_TIMEOUT_S {
        return 0.0;
    }
    opt / t_s.clamp(2.0 * opt, 8.0 * opt)
}

fn run_case(case: &Case, pictures: Option<&Path>) -> Vec<Mission> {
    let grid = DiscGrid::new(&case.world, SHORTEST_CELL_M, ROBOT_RADIUS_M);
    let shortest = grid
        .route((case.start.x, case.start.y), case.goal)
        .map(|p| polyline_length_m(&p));
    PLANNERS
        .iter()
        .map(|&planner| {
            let spec = MissionSpec {
                seed: 1,
                max_sim_time_s: MAX_SIM_TIME_S,
                ..MissionSpec::new(case.start, case.goal, planner)
            };
            // The picture, when this case has one, is drawn by the mission's observer at its end
            // (the firmware's whole map: occupied, seen free, unknown).
            let mut picture = match (pictures, &case.picture) {
                (Some(dir), Some(stem)) => picture_for(dir, stem, case, planner),
                _ => None,
            };
            let t = Instant::now();
            let observer = picture
                .as_mut()
                .map(|p| p as &mut (dyn MissionObserver + Send));
            let r = run_mission_observed(&case.world, &spec, None, observer);
            let wall_s = t.elapsed().as_secs_f64();
            if let Some(Err(e)) = picture.map(MissionPictures::finish) {
                eprintln!("{}: {e}", case.name);
            }
            let time_to_goal_s = r.sim_time_s - r.mission_start_s.unwrap_or(0.0);
            let reached = r.outcome == Outcome::Reached;
            Mission {
                set: case.set,
                name: case.name.clone(),
                planner,
                solvable: shortest.is_some(),
                shortest_m: shortest,
                outcome: r.outcome,
                returned_to_start: r.returned_to_start,
                collisions: r.collisions,
                path_length_m: r.path_length_m,
                sim_time_s: r.sim_time_s,
                time_to_goal_s,
                wall_s,
                barn_score: case
                    .barn_ref_m
                    .map(|rf| barn_score(reached, r.collisions > 0, time_to_goal_s, rf)),
                cycle_us: r.cycle_us,
                args: case.args.clone(),
            }
        })
        .collect()
}

/// The final picture of `case` under `planner`, `dir/STEM-PLANNER.png`.
fn picture_for<'w>(
    dir: &Path,
    stem: &str,
    case: &'w Case,
    planner: PlannerKind,
) -> Option<MissionPictures<'w>> {
    let caption = Caption {
        world: case.name.clone(),
        planner: planner.name().to_string(),
        noise: NoiseModel::None.name().to_string(),
        seed: 1,
        outcome: None,
        sim_time_s: 0.0,
        frame: None,
    };
    let path = dir.join(format!("{stem}-{}.png", planner.name()));
    let start = (case.start.x, case.start.y);
    match MissionPictures::new(&case.world, caption, start, case.goal, Some(path), None) {
        Ok(p) => Some(p),
        Err(e) => {
            eprintln!("{}: {e}", case.name);
            None
        }
    }
}

/// Runs `cases` on `threads` workers; missions in case order.
fn run_all(cases: &[Case], threads: usize, pictures: Option<&Path>) -> Vec<Mission> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, Vec<Mission>)>> = Mutex::new(Vec::new());
    let started = Instant::now();
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(case) = cases.get(i) else { break };
                let m = run_case(case, pictures);
                let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                eprintln!(
                    "[{n}/{}] {:.0} s  {} {}: {}",
                    cases.len(),
                    started.elapsed().as_secs_f64(),
                    case.set,
                    case.name,
                    m.iter()
                        .map(|m| format!("{} {}", m.planner.name(), m.outcome.name()))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
                if let Ok(mut r) = results.lock() {
                    r.push((i, m));
                }
            });
        }
    });
    let mut r = results.into_inner().unwrap_or_default();
    r.sort_by_key(|(i, _)| *i);
    r.into_iter().flat_map(|(_, m)| m).collect()
}

/// The simulator's speed on the 10 m thesis worlds at 1 cm: each mission alone (nothing else of
/// this bench running), best of `reps` wall times, as a multiple of real time.
fn speed(reps: usize, only: Option<PlannerKind>) -> Vec<Value> {
    let mut out = Vec::new();
    for name in ["thesis-simple", "thesis-complex", "thesis-impossible"] {
        let p = root().join(format!("worlds/{name}.toml"));
        let Ok(world) = World::load(&p, &WorldOptions::default()) else {
            continue;
        };
        let (Some(start), Some(goal)) = (world.start(), world.goal()) else {
            continue;
        };
        for planner in PLANNERS {
            if only.is_some_and(|p| p != planner) {
                continue;
            }
            let spec = MissionSpec {
                seed: 1,
                max_sim_time_s: MAX_SIM_TIME_S,
                ..MissionSpec::new(start, goal, planner)
            };
            let mut walls = Vec::new();
            let mut cpus = Vec::new();
            let mut sim = 0.0;
            for _ in 0..reps.max(1) {
                let t = Instant::now();
                let c = process_cpu_s();
                let r = run_mission(&world, &spec, None);
                walls.push(t.elapsed().as_secs_f64());
                cpus.push(process_cpu_s() - c);
                sim = r.sim_time_s;
            }
            walls.sort_by(f64::total_cmp);
            cpus.sort_by(f64::total_cmp);
            let best = walls[0];
            let median = walls[walls.len() / 2];
            let cpu = cpus[cpus.len() / 2];
            out.push(json!({
                "world": name,
                "planner": planner.name(),
                "sim_time_s": r3(sim),
                "wall_best_s": r3(best),
                "wall_median_s": r3(median),
                "x_real_time_best": (sim / best.max(1e-9)).round(),
                "x_real_time_median": (sim / median.max(1e-9)).round(),
                "cpu_median_s": r3(cpu),
                "x_cpu_time": (sim / cpu.max(1e-9)).round(),
                "reps": reps,
            }));
        }
    }
    out
}

/// CPU seconds this process has used (all threads): unlike wall time, not inflated when other
/// work shares the cores.
fn process_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant the kernel knows.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0.0;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// One row of a set × planner table.
fn summarise(missions: &[&Mission]) -> Value {
    let solvable: Vec<&&Mission> = missions.iter().filter(|m| m.solvable).collect();
    let unsolvable: Vec<&&Mission> = missions.iter().filter(|m| !m.solvable).collect();
    let count = |v: &[&&Mission], o: Outcome| v.iter().filter(|m| m.outcome == o).count();
    let ratios: Vec<f64> = missions.iter().filter_map(|m| m.ratio()).collect();
    let ttg: Vec<f64> = missions
        .iter()
        .filter(|m| m.outcome == Outcome::Reached)
        .map(|m| m.time_to_goal_s)
        .collect();
    let mut scans: Vec<u64> = missions
        .iter()
        .flat_map(|m| m.cycle_us.iter().copied())
        .collect();
    scans.sort_unstable();
    let speeds: Vec<f64> = missions
        .iter()
        .map(|m| m.sim_time_s / m.wall_s.max(1e-9))
        .collect();
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let worst = |v: &[f64]| {
        v.iter()
            .copied()
            .fold(None, |a: Option<f64>, x| Some(a.map_or(x, |a| a.max(x))))
    };
    let mut sorted_speeds = speeds.clone();
    sorted_speeds.sort_by(f64::total_cmp);
    let barn: Vec<f64> = missions.iter().filter_map(|m| m.barn_score).collect();
    let mut outcomes = BTreeMap::new();
    for m in missions {
        *outcomes.entry(m.outcome.name()).or_insert(0usize) += 1;
    }
    json!({
        "missions": missions.len(),
        "solvable": solvable.len(),
        "reached_solvable": count(&solvable, Outcome::Reached),
        "impossible_correct": count(&unsolvable, Outcome::Impossible),
        "impossible_false": count(&solvable, Outcome::Impossible),
        "unsolvable": unsolvable.len(),
        "contacts": missions.iter().map(|m| m.collisions as usize).sum::<usize>(),
        "outcomes": outcomes,
        "path_ratio_mean": mean(&ratios).map(r3),
        "path_ratio_worst": worst(&ratios).map(r3),
        "time_to_goal_mean_s": mean(&ttg).map(|v| (v * 10.0).round() / 10.0),
        "time_to_goal_worst_s": worst(&ttg).map(|v| (v * 10.0).round() / 10.0),
        "scans": scans.len(),
        "scan_us_p50": percentile(&scans, 50.0),
        "scan_us_p99": percentile(&scans, 99.0),
        "scan_us_max": scans.last().copied().unwrap_or(0),
        "x_real_time_median": sorted_speeds.get(sorted_speeds.len() / 2).map(|v| v.round()),
        "x_real_time_min": sorted_speeds.first().map(|v| v.round()),
        "barn_score_mean": mean(&barn).map(|v| (v * 1e4).round() / 1e4),
        "wall_s": r3(missions.iter().map(|m| m.wall_s).sum::<f64>()),
    })
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let has = |f: &str| args.iter().any(|a| a == f);
    let value = |f: &str| {
        args.iter()
            .position(|a| a == f)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let quick = has("--quick") || std::env::var("BENCH_QUICK").is_ok_and(|v| v == "1");
    let threads = value("--threads")
        .and_then(|v| v.parse().ok())
        .unwrap_or(2usize);
    let out = PathBuf::from(
        value("--out")
            .unwrap_or_else(|| root().join("BENCHMARKS.md").to_string_lossy().to_string()),
    );
    // The other benches write their JSON beside ours; `BENCH_DIR` moves all of it.
    let bench_dir = std::env::var_os("BENCH_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target/bench"));
    let pictures_dir = root().join("docs/benchmarks");
    if let Err(e) = std::fs::create_dir_all(&bench_dir) {
        eprintln!("{}: {e}", bench_dir.display());
        std::process::exit(1);
    }
    let suite_path = bench_dir.join("suite.json");
    if has("--render-only") {
        let suite: Value = std::fs::read_to_string(&suite_path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_else(|| {
                eprintln!(
                    "{}: missing or bad; run without --render-only",
                    suite_path.display()
                );
                std::process::exit(1)
            });
        write_markdown(&out, &suite, &bench_dir);
        return;
    }
    if has("--speed-only") {
        // For profiling (`perf record rota-bench --speed-only`): only the speed missions.
        let only = value("--planner").and_then(|p| PlannerKind::from_name(&p));
        for s in speed(
            value("--reps").and_then(|v| v.parse().ok()).unwrap_or(3),
            only,
        ) {
            println!("{s}");
        }
        return;
    }
    let pictures = (!has("--no-pictures") && !quick).then(|| {
        let _ = std::fs::create_dir_all(&pictures_dir);
        pictures_dir.as_path()
    });
    let t0 = Instant::now();
    let load_start = loadavg();
    // Speed first, alone, before the parallel sets load the machine.
    eprintln!("speed: thesis worlds, each mission alone");
    let speed = speed(if quick { 1 } else { 3 }, None);
    let mut sets: Vec<(&str, Vec<Case>)> = Vec::new();
    eprintln!("loading world sets");
    sets.push(("shipped", shipped(quick)));
    let (movingai_cases, movingai_skipped) = movingai(quick);
    sets.push(("movingai", movingai_cases));
    sets.push(("barn", barn(quick)));
    sets.push(("generated", generated(quick)));
    let mut all: Vec<Mission> = Vec::new();
    let mut jsonl = String::new();
    for (_, cases) in &sets {
        let missions = run_all(cases, threads, pictures);
        for m in &missions {
            let _ = writeln!(jsonl, "{}", m.json());
        }
        all.extend(missions);
    }
    let _ = std::fs::write(bench_dir.join("missions.jsonl"), &jsonl);
    let mut tables = Vec::new();
    for (set, _) in &sets {
        for planner in PLANNERS {
            let ms: Vec<&Mission> = all
                .iter()
                .filter(|m| m.set == *set && m.planner == planner)
                .collect();
            if ms.is_empty() {
                continue;
            }
            let mut row = summarise(&ms);
            row["set"] = json!(set);
            row["planner"] = json!(planner.name());
            tables.push(row);
        }
    }
    let per_mission: Vec<Value> = all
        .iter()
        .filter(|m| m.set != "barn" || m.outcome != Outcome::Reached || m.collisions > 0)
        .map(Mission::json)
        .collect();
    let movingai_cells: Vec<Value> = MOVINGAI
        .iter()
        .map(|(m, c, why)| json!({"map": m, "cell_m": c, "why": why}))
        .collect();
    let suite = json!({
        "quick": quick,
        "threads": threads,
        "total_wall_s": t0.elapsed().as_secs_f64().round(),
        "loadavg_start": load_start,
        "loadavg_end": loadavg(),
        "git": git_head(),
        "date": date(),
        "speed": speed,
        "tables": tables,
        "missions": per_mission,
        "movingai_cells": movingai_cells,
        "movingai_skipped": movingai_skipped,
        "pictures": pictures.is_some(),
    });
    let _ = std::fs::write(
        &suite_path,
        serde_json::to_string_pretty(&suite).unwrap_or_default(),
    );
    write_markdown(&out, &suite, &bench_dir);
    eprintln!(
        "wrote {}, {} and {} in {:.0} s",
        out.display(),
        suite_path.display(),
        bench_dir.join("missions.jsonl").display(),
        t0.elapsed().as_secs_f64()
    );
}

/// The machine's 1-minute load average (/proc/loadavg), to judge the wall-clock figures by.
fn loadavg() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

fn git_head() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .current_dir(root())
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}

fn date() -> String {
    std::process::Command::new("date")
        .args(["-u", "+%Y-%m-%d"])
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}

fn f(v: &Value, digits: usize) -> String {
    match v.as_f64() {
        Some(x) => format!("{x:.digits$}"),
        None => "—".into(),
    }
}

fn u(v: &Value) -> String {
    v.as_u64().map_or("—".into(), |x| x.to_string())
}

fn write_markdown(out: &Path, suite: &Value, bench_dir: &Path) {
    let mut md = String::new();
    let empty = Vec::new();
    let tables = suite["tables"].as_array().unwrap_or(&empty);
    let row = |set: &str, planner: &str| {
        tables
            .iter()
            .find(|t| t["set"] == set && t["planner"] == planner)
    };
    let _ = writeln!(
        md,
        "# Benchmarks\n\n\
        Generated by `make bench` (`cargo run --release -p rota-host-sim --bin rota-bench`) at `{}` on {}{}; \
        do not edit by hand. Whole simulated missions (no noise, seed 1, goal given as latitude/longitude, \
        {} s simulated at most), each world once per planner, {} missions at a time on the 2-core \
        development machine, which other engineers' builds share: wall-clock figures (speed) move by \
        ±30 % from run to run; per-scan work is CPU time, which that load does not inflate. The run took {} s. Every mission's figures and the \
        `rota-sim run` command that repeats it are in `target/bench/missions.jsonl`.\n",
        suite["git"].as_str().unwrap_or("?"),
        suite["date"].as_str().unwrap_or("?"),
        if suite["quick"] == true { " (BENCH_QUICK=1: a subset, not the published figures)" } else { "" },
        MAX_SIM_TIME_S,
        suite["threads"],
        suite["total_wall_s"],
    );
    if let (Some(a), Some(b)) = (
        suite["loadavg_start"].as_f64(),
        suite["loadavg_end"].as_f64(),
    ) {
        let _ = writeln!(
            md,
            "The machine's 1-minute load average was {a:.1} at the start and {b:.1} at the end \
            (2 cores): above 2, the wall-clock figures include time waiting for a core.\n"
        );
    }
    md.push_str(
        "**How to read the tables.** *Solvable* is decided by the bench with full knowledge: the \
        youBot's inscribed circle grown by 2 cm (radius 0.21 m, `world::shortest`) has a route from \
        start to goal on a 2 cm grid. *Reached* counts solvable goals reached; *impossible ✓* is a \
        correct \"impossible\" on an unsolvable goal, *impossible ✗* a false one on a solvable goal. \
        *Contacts* are touches of the true 0.58 x 0.38 m footprint (a contact ends the mission). \
        *Path ratio* is the driven length over the circle's known-map shortest path (any-angle, \
        Lazy Theta*), over reached missions; the circle is a lower bound on what the rectangle can \
        drive, so a ratio below 1 is possible only by grid rounding. *Time to goal* is simulated \
        seconds from the firmware's mission start (after the base's start-up) to arrival. *Per-scan \
        work* is the CPU time (the mission thread's own) of each `Controller::poll` that processed a scan (map update, route \
        check or re-plan, control), pooled over the set's missions: the budget is 5 % of the 100 ms \
        scan period at p99 (5 ms) and 20 ms at most. *x real time* is simulated over wall seconds per \
        mission (median and slowest of the set).\n\n",
    );
    md.push_str("## Planners side by side\n\n");
    md.push_str(
        "| set | planner | missions | reached (solvable) | impossible ✓ / ✗ | other outcomes | contacts | path ratio mean / worst | time to goal mean / worst (s) | per-scan p50 / p99 / max (µs) | x real time median / min |\n\
        |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for t in tables {
        let other: Vec<String> = t["outcomes"]
            .as_object()
            .map(|o| {
                o.iter()
                    .filter(|(k, _)| !matches!(k.as_str(), "reached" | "impossible"))
                    .map(|(k, v)| format!("{v} {k}"))
                    .collect()
            })
            .unwrap_or_default();
        let _ = writeln!(
            md,
            "| {} | `{}` | {} | {} / {} | {} / {} | {} | **{}** | {} / {} | {} / {} | {} / {} / {} | {} / {} |",
            t["set"].as_str().unwrap_or(""),
            t["planner"].as_str().unwrap_or(""),
            u(&t["missions"]),
            u(&t["reached_solvable"]),
            u(&t["solvable"]),
            u(&t["impossible_correct"]),
            u(&t["impossible_false"]),
            if other.is_empty() { "—".into() } else { other.join(", ") },
            u(&t["contacts"]),
            f(&t["path_ratio_mean"], 2),
            f(&t["path_ratio_worst"], 2),
            f(&t["time_to_goal_mean_s"], 1),
            f(&t["time_to_goal_worst_s"], 1),
            u(&t["scan_us_p50"]),
            u(&t["scan_us_p99"]),
            u(&t["scan_us_max"]),
            f(&t["x_real_time_median"], 0),
            f(&t["x_real_time_min"], 0),
        );
    }
    // Targets, stated plainly.
    md.push_str("\n### Targets\n\n");
    let contacts: u64 = tables.iter().filter_map(|t| t["contacts"].as_u64()).sum();
    let _ = writeln!(
        md,
        "- No contact on any mission: {}.",
        if contacts == 0 {
            "**met**".to_string()
        } else {
            format!("**missed** ({contacts} contacts; see the mission list)")
        }
    );
    if let Some(t) = row("barn", "clearway") {
        let (r, n) = (
            t["reached_solvable"].as_u64().unwrap_or(0),
            t["solvable"].as_u64().unwrap_or(0),
        );
        let misses: Vec<String> = suite["missions"]
            .as_array()
            .unwrap_or(&empty)
            .iter()
            .filter(|m| {
                m["set"] == "barn" && m["planner"] == "clearway" && m["outcome"] != "reached"
            })
            .map(|m| {
                format!(
                    "{} ({})",
                    m["mission"].as_str().unwrap_or(""),
                    m["outcome"].as_str().unwrap_or("")
                )
            })
            .collect();
        let _ = writeln!(
            md,
            "- Every BARN world reached by `clearway` (all are solvable): {}.",
            if r == n {
                "**met**".to_string()
            } else {
                format!("**missed**, {r} of {n}: {}", misses.join(", "))
            }
        );
    }
    let p99: Vec<u64> = tables
        .iter()
        .filter(|t| t["planner"] == "clearway")
        .filter_map(|t| t["scan_us_p99"].as_u64())
        .collect();
    let worst_p99 = p99.iter().copied().max().unwrap_or(0);
    let _ = writeln!(
        md,
        "- Per-scan work of `clearway` within 5 ms at p99 on every set: {}{}",
        if worst_p99 <= 5000 {
            "**met**"
        } else {
            "**not shown**"
        },
        if worst_p99 > 5000 {
            format!(" (worst set p99 {worst_p99} µs of the mission thread's CPU time).")
        } else {
            ".".to_string()
        }
    );
    let thesis_max = tables
        .iter()
        .filter(|t| t["planner"] == "thesis")
        .filter_map(|t| t["scan_us_max"].as_u64())
        .max()
        .unwrap_or(0);
    let _ = writeln!(
        md,
        "- The `thesis` planner's worst poll: {:.0} ms of CPU time (issue: ~350 ms before the slicing \
        work; not held to the budget). `thesis` declares many solvable goals impossible: its 0.35 m \
        dilation closes gaps the youBot fits through (the thesis's own limit), which is the \
        *impossible ✗* column.",
        thesis_max as f64 / 1000.0
    );
    md.push_str(
        "\nSets: **shipped** — `worlds/*.toml`, the thesis's three worlds and six more (doorway, dead \
        ends, cylinder forest, long and thin walls, wedge), each with its own start and goal. \
        **movingai** — `data/movingai/`, two scenarios per map straight from its `.scen` file \
        (`rota-sim run --scen FILE --index N`): among the scenarios whose optimal length is 5–12 m \
        at the map's cell size and whose start and goal leave 0.15 m round the footprint at every \
        heading, the ones a third and two thirds through the file; the world is the map cropped to \
        the start/goal box plus 3 m (`--bounds`), so the firmware's 1001-cell map keeps cells under \
        2 cm. **barn** — the 300 BARN worlds, (−2, 3) to (−2, 13) inside walls at x = −4.5, 0 and \
        y = 0, 14. **generated** — the 28 committed `worlds/generated/` worlds (8 walled in) plus 12 \
        drawn by `rota-sim generate --seed 300` (every kind once, and \
        scatter, maze, office and trap walled in).\n\n",
    );
    // Moving AI cell sizes.
    md.push_str("### How Moving AI cells are scaled\n\nA cell becomes M x M metres, x = (col + 0.5 − W/2)·M, y = (H/2 − row − 0.5)·M (docs/interfaces.md's `.map` rule; row 0 at the top). M per map, so that the narrowest passage is wider than the youBot's 0.38 m:\n\n| map | M (m) | why |\n|---|---|---|\n");
    for c in suite["movingai_cells"].as_array().unwrap_or(&empty) {
        let _ = writeln!(
            md,
            "| `{}` | {} | {} |",
            c["map"].as_str().unwrap_or(""),
            f(&c["cell_m"], 2),
            c["why"].as_str().unwrap_or("")
        );
    }
    let skipped: Vec<&str> = suite["movingai_skipped"]
        .as_array()
        .map(|v| v.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    if !skipped.is_empty() {
        let _ = writeln!(md, "\nLeft out: {}.", skipped.join("; "));
    }
    // BARN.
    md.push_str("\n## BARN metric\n\n");
    let barn_rows: Vec<String> = PLANNERS
        .iter()
        .filter_map(|p| {
            row("barn", p.name()).map(|t| {
                format!(
                    "| `{}` | {} | {} / {} | {} |",
                    p.name(),
                    f(&t["barn_score_mean"], 4),
                    u(&t["reached_solvable"]),
                    u(&t["solvable"]),
                    u(&t["contacts"]),
                )
            })
        })
        .collect();
    md.push_str(
        "The challenge's score per world (its `run.py`, see `data/README.md`): success x (L/2) / \
        clip(t, 2·L/2, 8·L/2), with L the reference path length and L/2 the time at the Jackal's \
        2 m/s; success is arriving without contact within 100 s; the figure is the mean over the \
        worlds run. Here L is `labels-youbot.tsv`'s known-map length for the youBot's 0.19 m disc \
        (`ref_019_m`), t the time to goal. The navigator drives at most 0.8 m/s (`NavConfig::max_speed_m_s`), \
        so a run at full speed along the reference path would take t = 1.25·L and score 0.4; the \
        score's ceiling of 0.5 needs 1 m/s on average. The figure is dominated by the robot's speed \
        limit, not by the path.\n\n\
        | planner | BARN metric (mean) | reached | contacts |\n|---|---|---|---|\n",
    );
    for r in barn_rows {
        let _ = writeln!(md, "{r}");
    }
    md.push_str(
        "\n**Published baselines: not available here.** The challenge's baselines (DWA, E-Band and \
        the teams' systems in Xiao et al., \"Autonomous Ground Navigation in Highly Constrained \
        Spaces: Lessons Learned From the BARN Challenge at ICRA 2022\", IEEE Robotics & Automation \
        Magazine 29(4), 2022, doi:10.1109/MRA.2022.3213466; the worlds: Perille et al., IEEE SSRR \
        2020) are not in the reference material this bench was written with, so no figure is quoted. \
        When comparing: they are for a Clearpath Jackal (0.508 x 0.430 m, 2 m/s) in Gazebo with its \
        own laser, not for this youBot, so they are not like for like.\n\n",
    );
    // Speed.
    md.push_str("## Simulator speed\n\nEach 10 m thesis world at 1 cm cells, each mission alone (the only simulation running), best and median of the repetitions' wall times, and the median CPU time (all of the process's threads: not inflated when other work shares the cores, so the steadier figure here):\n\n| world | planner | simulated s | wall s (best) | x real time best / median | CPU s | x CPU time |\n|---|---|---|---|---|---|---|\n");
    let mut best_clearway = Vec::new();
    for s in suite["speed"].as_array().unwrap_or(&empty) {
        if s["planner"] == "clearway" {
            if let Some(v) = s["x_cpu_time"].as_f64() {
                best_clearway.push(v);
            }
        }
        let _ = writeln!(
            md,
            "| `{}` | `{}` | {} | {} | {} / {} | {} | {} |",
            s["world"].as_str().unwrap_or(""),
            s["planner"].as_str().unwrap_or(""),
            f(&s["sim_time_s"], 1),
            f(&s["wall_best_s"], 3),
            f(&s["x_real_time_best"], 0),
            f(&s["x_real_time_median"], 0),
            f(&s["cpu_median_s"], 3),
            f(&s["x_cpu_time"], 0),
        );
    }
    let lo = best_clearway.iter().copied().fold(f64::INFINITY, f64::min);
    let _ = writeln!(
        md,
        "\nTarget: ≥ 200x on these worlds. {}\n",
        if lo.is_finite() && lo >= 200.0 {
            format!("**Met** (slowest clearway mission {lo:.0}x in CPU time).")
        } else if lo.is_finite() {
            format!(
                "**Missed**: the slowest clearway mission runs at {lo:.0}x in CPU time. Where the time goes is in \
                [Profile](#where-the-simulators-time-goes) below."
            )
        } else {
            "Not measured.".into()
        }
    );
    // Measured by hand (perf, callgrind), kept in its own file so a re-render picks it up.
    match std::fs::read_to_string(root().join("docs/benchmarks/profile.md")) {
        Ok(t) => md.push_str(&t),
        Err(_) => md.push_str("## Where the simulator's time goes\n\nNot profiled.\n"),
    }
    // The other engineer's benches.
    md.push_str("\n## Instructions per stage\n\n<!-- hook: rendered from target/bench/instructions.json = {\"stage name\": instructions, ...}, written by the instruction-count benches (iai-callgrind) that `make bench` runs first. -->\n\n");
    match read_json(&bench_dir.join("instructions.json")) {
        Some(Value::Object(stages)) => {
            md.push_str("| stage | instructions |\n|---|---|\n");
            for (k, v) in &stages {
                let _ = writeln!(md, "| {k} | {} |", u(v));
            }
        }
        _ => md.push_str("Not run (`target/bench/instructions.json` absent).\n"),
    }
    md.push_str("\n## Replanning vs from-scratch A*\n\n<!-- hook: rendered from target/bench/replan.json = {\"missions\":[{\"world\",\"updates\",\"clearway_instr_mean\",\"astar_instr_mean\",\"ratio_mean\",\"ratio_worst\"}], \"overall\": {...}}. -->\n\n");
    match read_json(&bench_dir.join("replan.json")) {
        Some(v) if v["missions"].is_array() => {
            md.push_str("| world | map updates | clearway instr (mean) | A* instr (mean) | ratio mean | ratio worst |\n|---|---|---|---|---|---|\n");
            for m in v["missions"].as_array().unwrap_or(&empty) {
                let _ = writeln!(
                    md,
                    "| {} | {} | {} | {} | {} | {} |",
                    m["world"]
                        .as_str()
                        .map_or_else(|| m["world"].to_string(), str::to_string),
                    u(&m["updates"]),
                    f(&m["clearway_instr_mean"], 0),
                    f(&m["astar_instr_mean"], 0),
                    f(&m["ratio_mean"], 2),
                    f(&m["ratio_worst"], 2),
                );
            }
            if let Some(o) = v["overall"].as_object() {
                md.push_str("\nOverall: ");
                let parts: Vec<String> = o.iter().map(|(k, v)| format!("{k} {v}")).collect();
                md.push_str(&parts.join(", "));
                md.push('\n');
            }
        }
        _ => md.push_str("Not run (`target/bench/replan.json` absent).\n"),
    }
    // Pictures.
    if suite["pictures"] == true {
        md.push_str("\n## Pictures\n\nThe true world (grey), the firmware's map at the end (black), the path driven (blue), waypoints (orange), the thesis planner's tree nodes (purple) and dead nodes (red), the footprint at the end.\n\n");
        let mut pics: Vec<String> = std::fs::read_dir(root().join("docs/benchmarks"))
            .map(|d| {
                d.flatten()
                    .map(|e| e.file_name().to_string_lossy().to_string())
                    .filter(|n| n.ends_with(".png"))
                    .collect()
            })
            .unwrap_or_default();
        pics.sort();
        for p in pics {
            let _ = writeln!(md, "![{p}](docs/benchmarks/{p})");
        }
    }
    // Missions worth a look.
    md.push_str("\n## Every mission that did not simply reach its goal\n\n(and every non-BARN mission; BARN's reached ones are only in `target/bench/missions.jsonl`)\n\n<details><summary>table</summary>\n\n| set | mission | planner | solvable | outcome | contacts | path ratio | time to goal s | x real time | per-scan p99 / max µs |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for m in suite["missions"].as_array().unwrap_or(&empty) {
        let _ = writeln!(
            md,
            "| {} | {} | `{}` | {} | {} | {} | {} | {} | {} | {} / {} |",
            m["set"].as_str().unwrap_or(""),
            m["mission"].as_str().unwrap_or(""),
            m["planner"].as_str().unwrap_or(""),
            if m["solvable"] == true { "yes" } else { "no" },
            m["outcome"].as_str().unwrap_or(""),
            u(&m["collisions"]),
            f(&m["path_ratio"], 2),
            f(&m["time_to_goal_s"], 1),
            f(&m["x_real_time"], 0),
            u(&m["cycle_us_p99"]),
            u(&m["cycle_us_max"]),
        );
    }
    md.push_str("\n</details>\n");
    if let Err(e) = std::fs::write(out, md) {
        eprintln!("{}: {e}", out.display());
        std::process::exit(1);
    }
}

fn read_json(p: &Path) -> Option<Value> {
    serde_json::from_str(&std::fs::read_to_string(p).ok()?).ok()
}
