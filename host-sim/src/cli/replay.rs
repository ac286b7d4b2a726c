//! `rota-sim replay CAPTURE`.

use super::CliError;
use clap::Args;
use rota_host_sim::capture::read_capture_file;
use rota_host_sim::replay::{replay, world_matches, ReplayOutcome};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

pub const AFTER_HELP: &str = "\
Exit 0 and a line starting `identical` when every byte matches; 1 and the first difference (link,
offset, expected, got) when one does not; 2 for a damaged or unreadable capture. With --json the
line is one JSON object (fields in README.md): `control_cycles` counts the 10 ms control cycles
stepped, `scans` the laser scans the firmware processed (`run --json`'s `cycles`).";

/// `rota-sim replay`'s arguments.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The capture file (`run --capture`).
    #[arg(value_name = "CAPTURE")]
    capture: PathBuf,
    /// Print the verdict as one JSON object.
    #[arg(long)]
    json: bool,
}

/// Replays the capture and prints the verdict.
pub fn run(a: ReplayArgs) -> Result<ExitCode, CliError> {
    let path = &a.capture;
    let capture = read_capture_file(path).map_err(|e| CliError::file(path, e))?;
    if world_matches(&capture, Path::new(".")) == Some(false) {
        eprintln!(
            "rota-sim: note: {} differs from the captured world (replay does not need it)",
            capture.params.world_path
        );
    }
    let sim_time_s = capture.end_time_us as f64 * 1e-6;
    match replay(&capture).map_err(|e| CliError::file(path, e))? {
        ReplayOutcome::Identical(s) => {
            if a.json {
                println!(
                    "{}",
                    serde_json::json!({
                        "verdict": "identical",
                        "control_cycles": s.cycles,
                        "scans": s.scans,
                        "sim_time_s": (sim_time_s * 1000.0).round() / 1000.0,
                        "urg_bytes": s.urg_bytes,
                        "gp9_bytes": s.gp9_bytes,
                        "exchanges": s.exchanges,
                        "mailbox": s.mailbox,
                        "fed_bytes": s.fed_bytes,
                        "difference": null,
                    })
                );
            } else {
                println!(
                    "identical: {} control cycles of 10 ms, {} scans ({:.2} s simulated); the firmware sent {} URG bytes, {} GP9 bytes, {} base exchanges and {} mailbox transactions, all as recorded",
                    s.cycles,
                    s.scans,
                    sim_time_s,
                    s.urg_bytes,
                    s.gp9_bytes,
                    s.exchanges,
                    s.mailbox
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        ReplayOutcome::Different(d) => {
            if a.json {
                println!(
                    "{}",
                    serde_json::json!({ "verdict": "different", "difference": d.to_string() })
                );
            } else {
                println!("{d}");
            }
            Ok(ExitCode::from(1))
        }
    }
}
