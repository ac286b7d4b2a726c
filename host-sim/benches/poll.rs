//! A whole `Controller::poll` with a scan, counted in instructions: the number the per-stage
//! benches (`instructions.rs`) add up to, with the drivers, the estimator, the safety checks and
//! the navigator around them, at the firmware's real sizes.
//!
//! `make bench-poll` (needs valgrind). The bench runs real missions in the simulator and re-runs
//! itself under `valgrind --tool=callgrind --instr-atstart=no`: instrumentation is switched on
//! just before the first poll after every [`EVERY`]-th processed scan and off after it, and the
//! counters of the polls that did process a scan are dumped, one callgrind part each. Only the
//! firmware's poll is counted, never the simulator around it. The mean, median and worst per world
//! and planner go to stdout and are merged into `target/bench/instructions.json` as
//! `controller poll with a scan (mean)` and `... (worst)`.
//!
//! Without valgrind it says so and writes nothing.

#[path = "common/callgrind.rs"]
mod callgrind;

use rota_firmware::controller::Report;
use rota_firmware::plan::PlannerKind;
use rota_host_sim::runner::{
    run_mission_observed, MissionObserver, MissionSpec, Outcome, Snapshot,
};
use rota_host_sim::world::{World, WorldOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Polls measured: the first that processes a scan after every `EVERY` scans.
const EVERY: u32 = 10;

/// The missions measured: the thesis's worlds and a generated maze, with the planner each is
/// meant for.
const CASES: &[(&str, PlannerKind)] = &[
    ("worlds/thesis-simple.toml", PlannerKind::Clearway),
    ("worlds/thesis-complex.toml", PlannerKind::Clearway),
    ("worlds/thesis-complex.toml", PlannerKind::Thesis),
    ("worlds/generated/maze-1.toml", PlannerKind::Clearway),
];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Switches callgrind on for the polls to measure and dumps those that processed a scan.
struct PollCounter {
    /// Scans processed when the last measurement began (none yet: `None`).
    armed_at: Option<u32>,
    measuring: bool,
    /// Polls dumped (each processed a scan).
    dumps: u32,
}

impl MissionObserver for PollCounter {
    fn period_us(&self) -> Option<u64> {
        None
    }

    fn observe(&mut self, _snapshot: &Snapshot<'_>) {}

    fn before_poll(&mut self, scans: u32) {
        let due = scans > 0 && scans % EVERY == 0 && self.armed_at.is_none_or(|a| a != scans);
        if due {
            self.armed_at = Some(scans);
            self.measuring = true;
        }
        if self.measuring {
            callgrind::start_instrumentation();
            callgrind::zero_stats();
        }
    }

    fn after_poll(&mut self, report: &Report) {
        if !self.measuring {
            return;
        }
        if report.scan_processed {
            callgrind::dump_stats();
            self.dumps += 1;
            self.measuring = false;
        }
        callgrind::stop_instrumentation();
    }
}

fn spec(planner: PlannerKind, world: &World) -> MissionSpec {
    MissionSpec {
        seed: 1,
        ..MissionSpec::new(
            world.start().expect("the world has a start"),
            world.goal().expect("the world has a goal"),
            planner,
        )
    }
}

/// The child: runs the missions, measuring as it goes; prints one line per mission with the
/// number of dumps it made.
fn child() {
    for (path, planner) in CASES {
        let world = World::load(&root().join(path), &WorldOptions::default())
            .unwrap_or_else(|e| panic!("{path}: {e}"));
        let mut counter = PollCounter {
            armed_at: None,
            measuring: false,
            dumps: 0,
        };
        let r = run_mission_observed(&world, &spec(*planner, &world), None, Some(&mut counter));
        assert_ne!(r.outcome, Outcome::Collision, "{path}");
        println!("{path}\t{}\t{}", planner.name(), counter.dumps);
    }
}

fn percentile_sorted(v: &[u64], p: f64) -> u64 {
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    if std::env::args().any(|a| a == "--child") {
        child();
        return;
    }
    if !callgrind::valgrind_available() {
        eprintln!("bench poll: valgrind not found; nothing measured");
        return;
    }
    let out = std::env::var_os("ROTA_BENCH_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target/bench"));
    let cg = out.join("poll-callgrind");
    let _ = std::fs::remove_dir_all(&cg);
    std::fs::create_dir_all(&cg).expect("create target/bench/poll-callgrind");
    let exe = std::env::current_exe().expect("own executable");
    let output = Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg("--instr-atstart=no")
        .arg(format!(
            "--callgrind-out-file={}",
            cg.join("cg.out").display()
        ))
        .arg(&exe)
        .arg("--child")
        .output()
        .expect("run valgrind");
    assert!(
        output.status.success(),
        "the missions under callgrind failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let counts = callgrind::read_dumps(&cg);
    let lines = String::from_utf8_lossy(&output.stdout);
    let mut next = counts.iter().copied();
    let mut all: Vec<u64> = Vec::new();
    println!("| mission | planner | polls measured | mean | median | worst |");
    println!("|---|---|---|---|---|---|");
    for line in lines.lines() {
        let f: Vec<&str> = line.split('\t').collect();
        let [path, planner, n] = f[..] else { continue };
        let n: usize = n.parse().expect("a count");
        let mut v: Vec<u64> = next.by_ref().take(n).collect();
        assert_eq!(v.len(), n, "one callgrind dump per measured poll");
        if v.is_empty() {
            continue;
        }
        all.extend(&v);
        v.sort_unstable();
        let mean = v.iter().sum::<u64>() / v.len() as u64;
        println!(
            "| {path} | {planner} | {n} | {mean} | {} | {} |",
            percentile_sorted(&v, 0.5),
            v[v.len() - 1]
        );
    }
    assert!(!all.is_empty(), "no poll was measured");
    all.sort_unstable();
    let mean = all.iter().sum::<u64>() / all.len() as u64;
    let worst = all[all.len() - 1];
    // Merged into the per-stage figures, which `make bench-instructions` writes first.
    let json_path = out.join("instructions.json");
    let mut stages: serde_json::Map<String, serde_json::Value> = std::fs::read(&json_path)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or_default();
    stages.insert("controller poll with a scan (mean)".into(), mean.into());
    stages.insert("controller poll with a scan (worst)".into(), worst.into());
    let text = serde_json::to_string_pretty(&stages).expect("JSON");
    std::fs::write(&json_path, text).expect("write instructions.json");
    println!(
        "poll: {} polls, mean {mean}, worst {worst} instructions -> {}",
        all.len(),
        json_path.display()
    );
}
