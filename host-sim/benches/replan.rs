//! Replanning against from-scratch A*: clearway's incremental route check and re-plan against
//! the `pathfinding` crate's A* on the same clearance grid, counted in instructions.
//!
//! `cargo bench -p rota-host-sim --bench replan` (or `make bench-replan`):
//! 1. runs real simulated missions (both thesis worlds, a generated world, a BARN world, a Moving
//!    AI map) and records every scan they processed (`common/recording.rs`);
//! 2. re-runs itself under `valgrind --tool=callgrind` to replay those scans in one process: every
//!    scan updates the fine grid and the clearance grid (not counted), then clearway's
//!    `Planner::step` runs (counted: its route check, and the re-plan when the check fails), and
//!    at every update that invalidated clearway's route the `pathfinding` A* searches the same
//!    grid from scratch (counted). Callgrind collects only inside the two measured functions and
//!    dumps its counters after each call, so every figure is one call's instructions;
//! 3. writes `target/bench/replan.json` and prints a table.
//!
//! Without valgrind it falls back to wall-clock nanoseconds of the same calls (single runs; the
//! JSON says which `method` was used).
//!
//! What the baseline shares with clearway's A* (`firmware/src/plan/clearway/astar.rs`): the grid
//! (the same `ClearanceGrid` state at the same update), 8-connectivity without corner cutting,
//! passability (clearance ≥ pass radius, or the start's escape disc), the step cost
//! `len·(1 + w·shortfall²)`, the octile heuristic, start and goal cells. What differs: costs are
//! integers (×10⁴, steps rounded up, heuristic down: `pathfinding` needs `Ord` costs), ties break
//! differently, the baseline allocates (its open list and node map), and clearway's figure also
//! includes its route check and the string pulling of the route it found, which the baseline
//! does not do.

#[path = "common/callgrind.rs"]
mod callgrind;
#[path = "common/recording.rs"]
mod recording;

use pathfinding::directed::astar::astar;
use recording::Recording;
use rota_firmware::geometry::{Point2, Pose2};
use rota_firmware::map::{ClearanceGrid, OccupancyGrid};
use rota_firmware::plan::clearway::astar::NEIGHBOURS;
use rota_firmware::plan::clearway::{ClearwayConfig, ClearwayPlanner, ESCAPE_RADIUS_M};
use rota_firmware::plan::{Decision, MapView, Planner};
use serde_json::json;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Fixed-point scale of the baseline's integer costs (cells × 10⁴).
const COST_SCALE: f32 = 1e4;

/// What one measured call was.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Kind {
    Clearway,
    Astar,
}

/// One measured call, in call order (the order of callgrind's dumps).
#[derive(Clone, Debug)]
struct Call {
    mission: usize,
    update: usize,
    kind: Kind,
    /// The scan changed the grid.
    changed: bool,
    /// Clearway's route check failed at this update and it re-planned.
    invalidating: bool,
    /// Wall time of the call, nanoseconds (meaningless under valgrind).
    ns: u64,
}

/// Clearway's per-scan work: the route check, and a search when the route is blocked.
#[inline(never)]
fn measure_clearway(planner: &mut ClearwayPlanner, view: &MapView<'_>, pose: &Pose2) -> Decision {
    planner.step(view, pose)
}

/// A from-scratch A* with the `pathfinding` crate over the same grid (see the module docs);
/// returns the route's length in cells, if one was found.
#[inline(never)]
fn measure_astar(
    grid: &ClearanceGrid,
    from: Point2,
    to: Point2,
    config: &ClearwayConfig,
) -> Option<usize> {
    let (Some(s), Some(g)) = (grid.cell_at(from), grid.cell_at(to)) else {
        return None;
    };
    let (w, h) = grid.dims();
    let pass = config.pass_radius_m();
    let pref = config.preferred_clearance_m;
    let weight = config.clearance_weight;
    let span = (pref - pass).max(1e-3);
    let escape = ESCAPE_RADIUS_M / grid.cell_size_m();
    let start_clearance = grid.clearance(s.0, s.1);
    let passable = |c: i32, r: i32| {
        if c < 0 || r < 0 || c as usize >= w || r as usize >= h {
            return false;
        }
        let d = grid.clearance(c as usize, r as usize);
        if d >= pass {
            return true;
        }
        let (dc, dr) = (c as f32 - s.0 as f32, r as f32 - s.1 as f32);
        dc * dc + dr * dr <= escape * escape && d >= start_clearance * 0.9
    };
    let goal = (g.0 as i32, g.1 as i32);
    let goal_ok = passable(goal.0, goal.1);
    let found = astar(
        &(s.0 as i32, s.1 as i32),
        |&(c, r)| {
            let mut next: Vec<((i32, i32), u64)> = Vec::with_capacity(8);
            for &(dc, dr, len) in NEIGHBOURS.iter() {
                let (nc, nr) = (c + dc, r + dr);
                if !passable(nc, nr)
                    || (dc != 0 && dr != 0 && (!passable(nc, r) || !passable(c, nr)))
                {
                    continue;
                }
                let d = grid.clearance(nc as usize, nr as usize);
                let shortfall = ((pref - d) / span).max(0.0);
                let step = len * (1.0 + weight * shortfall * shortfall);
                next.push(((nc, nr), (step * COST_SCALE).ceil() as u64));
            }
            next
        },
        |&(c, r)| {
            let dx = (c - goal.0).abs() as f32;
            let dy = (r - goal.1).abs() as f32;
            let octile = dx.max(dy) + (core::f32::consts::SQRT_2 - 1.0) * dx.min(dy);
            (octile * COST_SCALE).floor() as u64
        },
        |&n| goal_ok && n == goal,
    );
    black_box(found).map(|(path, _)| path.len())
}

/// Replays `recordings` (see the module docs); returns the calls made, in order.
fn replay(recordings: &[Recording]) -> Vec<Call> {
    // Whole searches, as the baseline's are (slicing only spreads the same work over steps).
    let config = ClearwayConfig {
        search_slices: 1,
        ..ClearwayConfig::default()
    };
    let mut calls = Vec::new();
    for (m, rec) in recordings.iter().enumerate() {
        let Some(first) = rec.frames.first() else {
            continue;
        };
        let mut grid = Box::new(OccupancyGrid::new(rec.geometry));
        let mut clearance = Box::new(ClearanceGrid::new());
        clearance.reset(&grid);
        let mut planner = Box::new(ClearwayPlanner::new(config));
        let start = first.pose.position;
        planner.begin(start, rec.goal);
        for (u, frame) in rec.frames.iter().enumerate() {
            let scan = frame.scan();
            grid.integrate_scan(&frame.sensor(), scan.rays(), 4.0);
            clearance.apply_changes(&grid);
            let changed = !grid.changes().is_empty();
            let before = planner.stats();
            let view = MapView {
                grid: &grid,
                clearance: &clearance,
            };
            let t = Instant::now();
            let decision =
                callgrind::measure(|| measure_clearway(&mut planner, &view, &frame.pose));
            let ns = t.elapsed().as_nanos() as u64;
            let invalidating = planner.stats().replans > before.replans;
            calls.push(Call {
                mission: m,
                update: u,
                kind: Kind::Clearway,
                changed,
                invalidating,
                ns,
            });
            if invalidating {
                let returning = matches!(
                    decision,
                    Decision::Drive {
                        returning: true,
                        ..
                    }
                );
                let to = if returning { start } else { rec.goal };
                let t = Instant::now();
                black_box(callgrind::measure(|| {
                    measure_astar(&clearance, frame.pose.position, to, &config)
                }));
                calls.push(Call {
                    mission: m,
                    update: u,
                    kind: Kind::Astar,
                    changed,
                    invalidating,
                    ns: t.elapsed().as_nanos() as u64,
                });
            }
            grid.clear_changes();
            if matches!(
                decision,
                Decision::Arrived | Decision::BackAtStart | Decision::NearGoal { .. }
            ) {
                break;
            }
        }
    }
    calls
}

fn out_dir() -> PathBuf {
    std::env::var_os("ROTA_BENCH_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|| recording::root().join("target/bench"))
}

fn write_log(path: &Path, calls: &[Call]) {
    let text: String = calls
        .iter()
        .map(|c| {
            format!(
                "{} {} {} {} {} {}\n",
                c.mission,
                c.update,
                if c.kind == Kind::Clearway {
                    "cw"
                } else {
                    "astar"
                },
                c.changed as u8,
                c.invalidating as u8,
                c.ns
            )
        })
        .collect();
    std::fs::write(path, text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}

fn read_log(path: &Path) -> Vec<Call> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split(' ').collect();
            Some(Call {
                mission: f.first()?.parse().ok()?,
                update: f.get(1)?.parse().ok()?,
                kind: if *f.get(2)? == "cw" {
                    Kind::Clearway
                } else {
                    Kind::Astar
                },
                changed: *f.get(3)? == "1",
                invalidating: *f.get(4)? == "1",
                ns: f.get(5)?.parse().ok()?,
            })
        })
        .collect()
}

/// Runs the replay of `record` under callgrind; returns the calls with their instruction counts.
fn replay_under_callgrind(record: &Path, dir: &Path) -> Vec<(Call, u64)> {
    let cg = dir.join("callgrind");
    let _ = std::fs::remove_dir_all(&cg);
    std::fs::create_dir_all(&cg).expect("create the callgrind directory");
    let log = dir.join("replan-calls.txt");
    let exe = std::env::current_exe().expect("own executable");
    let status = Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg("--instr-atstart=no")
        .arg("--compress-strings=no")
        .arg(format!(
            "--callgrind-out-file={}",
            cg.join("cg.out").display()
        ))
        .arg(&exe)
        .arg("--replay")
        .arg(record)
        .arg(&log)
        .status()
        .expect("run valgrind");
    assert!(
        status.success(),
        "the replay under callgrind failed: {status}"
    );
    let calls = read_log(&log);
    let counts = callgrind::read_dumps(&cg);
    assert_eq!(
        calls.len(),
        counts.len(),
        "one callgrind dump per measured call"
    );
    calls.into_iter().zip(counts).collect()
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Per-mission figures over the updates that invalidated clearway's route.
fn summarise(name: &str, outcome: &str, measured: &[(Call, u64)]) -> serde_json::Value {
    let cw: Vec<&(Call, u64)> = measured
        .iter()
        .filter(|(c, _)| c.kind == Kind::Clearway)
        .collect();
    let pairs: Vec<(f64, f64)> = measured
        .iter()
        .filter(|(c, _)| c.kind == Kind::Astar)
        .filter_map(|(a, n)| {
            cw.iter()
                .find(|(c, _)| c.update == a.update)
                .map(|(_, m)| (*m as f64, *n as f64))
        })
        .collect();
    let cw_inv: Vec<f64> = pairs.iter().map(|p| p.0).collect();
    let astar: Vec<f64> = pairs.iter().map(|p| p.1).collect();
    let ratios: Vec<f64> = pairs.iter().map(|(c, a)| a / c.max(1.0)).collect();
    let worst = ratios.iter().copied().fold(f64::INFINITY, f64::min);
    let changed: Vec<f64> = cw
        .iter()
        .filter(|(c, _)| c.changed)
        .map(|(_, n)| *n as f64)
        .collect();
    let all_cw: Vec<f64> = cw.iter().map(|(_, n)| *n as f64).collect();
    let (cm, am) = (mean(&cw_inv), mean(&astar));
    // If a from-scratch planner searched at every scan that changed the map (it has no cheap way
    // to tell whether its route survived), at the mean cost of its searches measured here.
    let every_ratio = if mean(&changed) > 0.0 {
        am / mean(&changed)
    } else {
        0.0
    };
    json!({
        "world": name,
        "outcome": outcome,
        "scans": cw.len(),
        "map_updates": changed.len(),
        "updates": pairs.len(),
        "clearway_instr_mean": cm.round(),
        "astar_instr_mean": am.round(),
        "ratio_mean": if cm > 0.0 { am / cm } else { 0.0 },
        "ratio_worst": if worst.is_finite() { worst } else { 0.0 },
        "ratio_median": median(&ratios),
        "clearway_instr_max": cw_inv.iter().copied().fold(0.0, f64::max),
        "astar_instr_max": astar.iter().copied().fold(0.0, f64::max),
        "clearway_instr_mean_per_scan": mean(&all_cw).round(),
        "clearway_instr_mean_per_map_update": mean(&changed).round(),
        "ratio_if_astar_at_every_map_update": every_ratio,
    })
}

fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    s[s.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--replay") {
        let (Some(record), Some(log)) = (args.get(i + 1), args.get(i + 2)) else {
            eprintln!("usage: replan --replay RECORD LOG");
            std::process::exit(2);
        };
        let bytes = std::fs::read(record).unwrap_or_else(|e| panic!("{record}: {e}"));
        let recordings = recording::read(&bytes).expect("a recording file");
        let calls = big_stack(move || replay(&recordings));
        write_log(Path::new(log), &calls);
        return;
    }
    if args.iter().any(|a| a == "--write-fixture") {
        write_fixture();
        return;
    }
    // `cargo bench` passes --bench; a filter argument selects missions by substring.
    let filter: Option<String> = args.iter().skip(1).find(|a| !a.starts_with("--")).cloned();
    let dir = out_dir();
    std::fs::create_dir_all(&dir).expect("create target/bench");
    let t = Instant::now();
    let recordings: Vec<Recording> = recording::cases()
        .iter()
        .filter(|c| filter.as_deref().is_none_or(|f| c.name.contains(f)))
        .map(recording::record)
        .collect();
    eprintln!(
        "replan: recorded {} missions ({} scans) in {:.1} s",
        recordings.len(),
        recordings.iter().map(|r| r.frames.len()).sum::<usize>(),
        t.elapsed().as_secs_f64()
    );
    let record = dir.join("replan-record.bin");
    recording::write(&record, &recordings).expect("write the recording");
    let t = Instant::now();
    let (method, measured): (&str, Vec<(Call, u64)>) = if callgrind::valgrind_available() {
        (
            "callgrind instructions per call",
            replay_under_callgrind(&record, &dir),
        )
    } else {
        eprintln!("replan: valgrind not found, counting wall-clock nanoseconds instead");
        let calls = big_stack({
            let recordings = recording::read(&std::fs::read(&record).expect("read back"))
                .expect("own recording");
            move || replay(&recordings)
        });
        (
            "wall-clock ns per call (no valgrind)",
            calls
                .into_iter()
                .map(|c| {
                    let n = c.ns;
                    (c, n)
                })
                .collect(),
        )
    };
    eprintln!("replan: replay took {:.1} s", t.elapsed().as_secs_f64());
    // Every call's figure, for profiling a mission by hand.
    let detail: String = measured
        .iter()
        .map(|(c, n)| {
            let kind = if c.kind == Kind::Clearway {
                "cw"
            } else {
                "astar"
            };
            let flags = (c.changed as u8, c.invalidating as u8);
            format!(
                "{} {} {kind} {} {} {n}\n",
                c.mission, c.update, flags.0, flags.1
            )
        })
        .collect();
    let _ = std::fs::write(dir.join("replan-calls-measured.txt"), detail);
    let mut missions = Vec::new();
    let mut everything: Vec<(Call, u64)> = Vec::new();
    for (m, rec) in recordings.iter().enumerate() {
        let mine: Vec<(Call, u64)> = measured
            .iter()
            .filter(|(c, _)| c.mission == m)
            .cloned()
            .collect();
        missions.push(summarise(&rec.name, &rec.outcome, &mine));
        // Distinct update numbers across missions for the overall summary.
        everything.extend(mine.into_iter().map(|(mut c, n)| {
            c.update += m * 1_000_000;
            (c, n)
        }));
    }
    let overall = summarise("all", "", &everything);
    println!("method: {method}");
    println!("| mission | outcome | scans | map updates | invalidating | clearway mean | A* mean | ratio mean | ratio worst | if A* every map update |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for v in missions.iter().chain(std::iter::once(&overall)) {
        println!(
            "| {} | {} | {} | {} | {} | {} | {} | {:.1} | {:.1} | {:.0} |",
            v["world"].as_str().unwrap_or(""),
            v["outcome"].as_str().unwrap_or(""),
            v["scans"],
            v["map_updates"],
            v["updates"],
            v["clearway_instr_mean"],
            v["astar_instr_mean"],
            v["ratio_mean"].as_f64().unwrap_or(0.0),
            v["ratio_worst"].as_f64().unwrap_or(0.0),
            v["ratio_if_astar_at_every_map_update"]
                .as_f64()
                .unwrap_or(0.0),
        );
    }
    let out = json!({
        "method": method,
        "missions": missions,
        "overall": overall,
    });
    let path = dir.join("replan.json");
    std::fs::write(&path, serde_json::to_string_pretty(&out).expect("json"))
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    println!("wrote {}", path.display());
}

/// Scans of the fixture `benches/instructions.rs` reads (the first of the thesis's complex mission).
const FIXTURE_SCANS: usize = 40;

/// Records the thesis's complex world's mission and writes its first scans to
/// `host-sim/benches/fixtures/thesis-complex.rec` (the input of the instruction benches).
fn write_fixture() {
    let case = recording::cases()
        .into_iter()
        .find(|c| c.name == "thesis-complex")
        .expect("the thesis-complex case");
    let mut rec = recording::record(&case);
    rec.frames.truncate(FIXTURE_SCANS);
    let path = recording::root().join("host-sim/benches/fixtures/thesis-complex.rec");
    recording::write(&path, &[rec]).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    println!("wrote {}", path.display());
}

/// Runs `f` on a thread with a 256 MB stack (the maps and planner are built by value first).
fn big_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new()
        .stack_size(256 << 20)
        .spawn(f)
        .expect("spawn")
        .join()
        .unwrap_or_else(|e| std::panic::resume_unwind(e))
}
