//! Helpers shared by the `rota-sim serve` test targets (`serve.rs`, `serve_ethercat.rs`,
//! `serve_hostile.rs`): starting serve, reading its endpoint lines, stopping it, building the
//! `rota` program.

// Each test target uses its own subset of these helpers.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The `rota-sim` binary under test.
pub const SERVE: &str = env!("CARGO_BIN_EXE_rota-sim");

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The world every serve test serves.
pub fn world() -> PathBuf {
    workspace().join("worlds/thesis-simple.toml")
}

/// An empty directory of its own for one test: `rota-<target>-<pid>-<name>` in the temp dir.
pub fn scratch(target: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rota-{target}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A running `rota-sim serve`, killed if the test fails before it ends it.
pub struct Served {
    child: Child,
    stdout: BufReader<ChildStdout>,
    /// The endpoint lines, in order.
    pub lines: Vec<String>,
}

impl Served {
    /// Starts `rota-sim serve --world <thesis-simple> ARGS --quiet --duration 600` and waits
    /// for its `endpoints` lines.
    pub fn start(args: &[&str], endpoints: usize) -> Self {
        let mut child = Command::new(SERVE)
            .arg("serve")
            .arg("--world")
            .arg(world())
            .args(args)
            .args(["--quiet", "--duration", "600"])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start rota-sim serve");
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut lines = Vec::new();
        for _ in 0..endpoints {
            let mut l = String::new();
            stdout.read_line(&mut l).unwrap();
            assert!(!l.is_empty(), "serve ended before announcing its devices");
            lines.push(l.trim().to_string());
        }
        Self {
            child,
            stdout,
            lines,
        }
    }

    /// The endpoint line starting with `kind` (`urg-tcp`, `base-socket`, ...).
    pub fn line(&self, kind: &str) -> &str {
        self.lines
            .iter()
            .find(|l| l.starts_with(kind))
            .unwrap_or_else(|| panic!("no `{kind}` line in {:?}", self.lines))
    }

    /// The address of the endpoint `kind`: its line's second word.
    pub fn address(&self, kind: &str) -> String {
        self.line(kind)
            .split_whitespace()
            .nth(1)
            .expect("an address after the kind")
            .to_string()
    }

    /// serve's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// SIGTERM, then the last stdout line as JSON.
    pub fn stop(self) -> serde_json::Value {
        self.stop_within(Duration::from_secs(600)).0
    }

    /// SIGTERM; waits at most `limit` for serve to end. The last stdout line as JSON, and how
    /// long serve took to end.
    pub fn stop_within(mut self, limit: Duration) -> (serde_json::Value, Duration) {
        let t0 = Instant::now();
        let status = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status()
            .unwrap();
        assert!(status.success());
        let code = loop {
            if let Some(code) = self.child.try_wait().unwrap() {
                break code;
            }
            assert!(
                t0.elapsed() < limit,
                "serve still running {limit:?} after SIGTERM"
            );
            std::thread::sleep(Duration::from_millis(10));
        };
        let took = t0.elapsed();
        assert!(code.success(), "serve exited with {code:?}");
        let mut rest = String::new();
        self.stdout.read_to_string(&mut rest).unwrap();
        let last = rest.lines().last().unwrap_or("").to_string();
        let json =
            serde_json::from_str(&last).unwrap_or_else(|e| panic!("last line `{last}`: {e}"));
        (json, took)
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Runs `cargo build ARGS --quiet` in the workspace; panics if it fails.
pub fn cargo_build(args: &[&str]) {
    let status = Command::new(env!("CARGO"))
        .current_dir(workspace())
        .arg("build")
        .args(args)
        .arg("--quiet")
        .status()
        .expect("run cargo build");
    assert!(status.success(), "cargo build {args:?} failed");
}

/// Builds the `rota` program (same profile as this test) and returns its path.
pub fn build_rota() -> PathBuf {
    let mut args = vec!["-p", "rota", "--bin", "rota"];
    if !cfg!(debug_assertions) {
        args.push("--release");
    }
    cargo_build(&args);
    let bin = Path::new(SERVE).with_file_name("rota");
    assert!(bin.exists(), "{} not built", bin.display());
    bin
}

/// Waits for `child` at most `limit`; past that kills it and panics with `what()` (its log,
/// say).
pub fn wait_for(child: &mut Child, limit: Duration, what: impl FnOnce() -> String) -> ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("rota still running after {limit:?}{}", what());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}
