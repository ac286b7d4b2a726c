//! `rota-sim` as people expect a command line to behave: help and version, every flag of the
//! usage, repeated flags refused, and missions that make no sense in their world refused with
//! exit 2 and one line naming the problem (README "rota-sim").

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rota-sim"))
}

fn workspace(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(p)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rota-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn run(args: &[&str]) -> Output {
    sim().args(args).output().unwrap()
}

/// Asserts exit 2, nothing on stdout and one stderr line containing every one of `words`.
fn refused(out: &Output, words: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert_eq!(err.lines().count(), 1, "one line: {err:?}");
    assert!(err.starts_with("rota-sim: "), "{err}");
    for w in words {
        assert!(err.contains(w), "`{w}` missing from: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        out.stdout.is_empty(),
        "stdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
}

fn simple() -> String {
    workspace("worlds/thesis-simple.toml").display().to_string()
}

#[test]
fn run_help_lists_every_flag_with_the_default_time_limit() {
    for args in [&["run", "--help"][..], &["help", "run"][..]] {
        let out = run(args);
        assert!(out.status.success(), "{args:?}");
        let help = String::from_utf8_lossy(&out.stdout);
        for flag in [
            "--world",
            "--cell-size",
            "--bounds",
            "--start",
            "--goal",
            "--planner",
            "--seed",
            "--noise",
            "--max-sim-time",
            "--faults",
            "--base",
            "--goal-metres",
            "--capture",
            "--picture",
            "--json",
            "--quiet",
        ] {
            assert!(
                help.contains(flag),
                "{flag} missing from run --help:\n{help}"
            );
        }
        assert!(help.contains("[default: 900]"), "{help}");
        assert!(
            help.contains("KIND:FROM-TO"),
            "the --faults syntax:\n{help}"
        );
    }
}

#[test]
fn every_subcommand_has_help_and_the_program_a_version() {
    for sub in ["run", "serve", "replay", "map", "generate", "sizes"] {
        let out = run(&[sub, "--help"]);
        assert!(out.status.success(), "{sub} --help");
        assert!(String::from_utf8_lossy(&out.stdout).contains("Usage: rota-sim"));
    }
    let out = run(&["--version"]);
    assert!(out.status.success());
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        format!("rota-sim {}", env!("CARGO_PKG_VERSION"))
    );
}

#[test]
fn bad_arguments_are_one_line_errors() {
    let w = simple();
    refused(
        &run(&["run", "--world", &w, "--seed", "1", "--seed", "2"]),
        &["--seed"],
    );
    refused(
        &run(&["run", "--world", &w, "--json", "--json"]),
        &["--json"],
    );
    refused(
        &run(&["run", "--world", &w, "--frobnicate"]),
        &["--frobnicate"],
    );
    refused(&run(&["run"]), &["--world"]);
    refused(&run(&["run", "--world", &w, "--seed", "x"]), &["--seed"]);
    refused(
        &run(&["run", "--world", &w, "--max-sim-time", "1e300"]),
        &["--max-sim-time"],
    );
    refused(
        &run(&["run", "--world", &w, "--max-sim-time", "0"]),
        &["--max-sim-time"],
    );
    refused(
        &run(&["run", "--world", &w, "--faults", "nonsense:1-2"]),
        &["--faults"],
    );
    refused(
        &run(&["run", "--world", &w, "--picture", "x.jpg"]),
        &["--picture", ".png"],
    );
    refused(
        &run(&["run", "--world", &w, "--goal", "1,2,3"]),
        &["--goal"],
    );
    refused(&run(&["frobnicate"]), &["frobnicate"]);
    refused(
        &run(&[
            "serve",
            "--world",
            &w,
            "--urg-tcp",
            "127.0.0.1:0",
            "--quiet",
            "--quiet",
        ]),
        &["--quiet"],
    );
}

#[test]
fn a_goal_outside_the_world_is_refused() {
    // A BARN world without --bounds is the cylinders' box plus 1 m: y = 13 lies beyond it.
    let barn = workspace("data/barn/world_0_cylinders.csv")
        .display()
        .to_string();
    let out = run(&[
        "run",
        "--world",
        &barn,
        "--start",
        "-2,3,1.5708",
        "--goal",
        "-2,13",
    ]);
    refused(&out, &["goal (-2, 13)", "outside the world", "--bounds"]);
    // With the bounds scripts/barn.sh gives, the same mission is taken (it starts running).
    let out = run(&[
        "run",
        "--world",
        &barn,
        "--bounds",
        "-4.5,0,0,14",
        "--start",
        "-2,3,1.5708",
        "--goal",
        "-2,13",
        "--max-sim-time",
        "0.5",
        "--quiet",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let w = simple();
    refused(
        &run(&["run", "--world", &w, "--goal", "6,0"]),
        &["goal (6, 0)", "outside"],
    );
}

#[test]
fn a_goal_inside_an_obstacle_is_refused() {
    // thesis-simple's box: centre (0.5, 2.5), 1 x 2 m.
    refused(
        &run(&["run", "--world", &simple(), "--goal", "0.5,2.5"]),
        &["inside an obstacle"],
    );
}

#[test]
fn a_start_outside_the_world_or_in_an_obstacle_is_refused() {
    let w = simple();
    refused(
        &run(&["run", "--world", &w, "--start", "9,0,0"]),
        &["start (9, 0)", "outside"],
    );
    // The centre inside the box.
    refused(
        &run(&["run", "--world", &w, "--start", "0.5,2.5,0"]),
        &["start", "footprint"],
    );
    // The centre free, 0.2 m from the box's east face, but the 0.29 m half-length reaches in.
    refused(
        &run(&["run", "--world", &w, "--start", "1.2,2.5,0"]),
        &["start", "footprint"],
    );
    // The footprint through the world's edge (bounds at x = 5).
    refused(
        &run(&["run", "--world", &w, "--start", "4.8,0,0"]),
        &["start", "footprint"],
    );
    // serve checks the same start.
    refused(
        &run(&[
            "serve",
            "--world",
            &w,
            "--start",
            "0.5,2.5,0",
            "--urg-tcp",
            "127.0.0.1:0",
        ]),
        &["start", "footprint"],
    );
}

#[test]
fn cell_sizes_are_refused_where_they_mean_nothing_or_are_absurd() {
    let w = simple();
    refused(
        &run(&["run", "--world", &w, "--cell-size", "0.1"]),
        &["--cell-size", ".map"],
    );
    let map = workspace("data/movingai/arena.map").display().to_string();
    for m in ["1e-9", "100"] {
        refused(
            &run(&[
                "run",
                "--world",
                &map,
                "--cell-size",
                m,
                "--start",
                "0,0,0",
                "--goal",
                "1,1",
            ]),
            &["--cell-size", "out of range"],
        );
    }
    refused(
        &run(&["run", "--world", &map, "--cell-size", "-1"]),
        &["--cell-size"],
    );
    refused(&run(&["run", "--world", &w, "--seed", "-1"]), &["--seed"]);
    refused(
        &run(&["run", "--world", &w, "--max-sim-time", "-5"]),
        &["--max-sim-time"],
    );
}

#[test]
fn the_json_names_scans_and_control_cycles_and_a_pipe_gets_no_carriage_returns() {
    let capture = scratch("fields.rcap");
    let out = sim()
        .args([
            "run",
            "--world",
            &simple(),
            "--max-sim-time",
            "3",
            "--json",
            "--capture",
        ])
        .arg(&capture)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Progress was on (no --quiet) and stderr is a pipe here.
    assert!(!out.stderr.contains(&b'\r'), "carriage returns on a pipe");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let json: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    let scans = json["scans"].as_u64().unwrap();
    assert_eq!(
        json["cycles"].as_u64(),
        Some(scans),
        "docs/interfaces.md: cycles = scans"
    );
    // A scan every 100 ms, a control cycle every 10 ms, for 3 s (the first scans wait for the
    // URG's start-up).
    let control = json["control_cycles"].as_u64().unwrap();
    assert!((299..=301).contains(&control), "{json}");
    assert!(scans > 0 && scans <= 30, "{json}");
    // Without noise the GPS goal is the goal: how far short of it the robot stopped is its
    // distance from the goal.
    let short = json["gps_goal_error_m"].as_f64().unwrap();
    let final_error = json["final_error_m"].as_f64().unwrap();
    assert!(
        final_error > 0.1,
        "the robot cannot be at the goal after 3 s: {json}"
    );
    assert!((short - final_error).abs() <= 0.002, "{json}");

    let out = sim()
        .arg("replay")
        .arg(&capture)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["verdict"], "identical", "{r}");
    assert_eq!(r["scans"].as_u64(), Some(scans), "{r}");
    assert_eq!(r["control_cycles"].as_u64(), Some(control), "{r}");
    let out = sim().arg("replay").arg(&capture).output().unwrap();
    let line = String::from_utf8_lossy(&out.stdout);
    assert!(line.starts_with("identical:"), "{line}");
    assert!(
        line.contains(&format!("{control} control cycles of 10 ms, {scans} scans")),
        "{line}"
    );
}

#[test]
fn serve_refuses_a_pty_link_a_live_serve_uses() {
    let link = scratch("urg-link");
    let _ = std::fs::remove_file(&link);
    let mut first = sim()
        .args([
            "serve",
            "--world",
            &simple(),
            "--quiet",
            "--duration",
            "20",
            "--urg-pty",
        ])
        .arg(&link)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // It prints its link once the pty is open.
    let mut stdout = std::io::BufReader::new(first.stdout.take().unwrap());
    let mut line = String::new();
    std::io::BufRead::read_line(&mut stdout, &mut line).unwrap();
    assert!(line.starts_with("urg-pty "), "{line}");
    let target = std::fs::read_link(&link).unwrap();
    let out = sim()
        .args([
            "serve",
            "--world",
            &simple(),
            "--quiet",
            "--duration",
            "1",
            "--urg-pty",
        ])
        .arg(&link)
        .output()
        .unwrap();
    refused(&out, &["--urg-pty", "in use"]);
    assert_eq!(
        std::fs::read_link(&link).unwrap(),
        target,
        "the first serve keeps its link"
    );
    // SIGTERM: it removes its link as it ends.
    let pid = first.id().to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
    assert!(first.wait().unwrap().success());
    assert!(
        std::fs::symlink_metadata(&link).is_err(),
        "the link is removed"
    );
}
