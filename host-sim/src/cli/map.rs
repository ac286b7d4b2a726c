//! `rota-sim map LOG`: a real URG-04LX log through the firmware's driver and grid.

use super::CliError;
use clap::Args;
use rota_host_sim::urglog::parse::UrgLog;
use rota_host_sim::urglog::picture::write_map_picture;
use rota_host_sim::urglog::pipeline::{map_log, PipelineConfig};
use rota_host_sim::urglog::sharpness::Sharpness;
use rota_host_sim::urglog::{LogEstimator, LogFilter};
use std::path::PathBuf;
use std::process::ExitCode;

pub const AFTER_HELP: &str = "\
Each scan goes as SCIP 2.0 MD bytes from the emulated URG into the firmware's URG driver and is
mapped by the firmware's occupancy grid from differential-drive odometry; prints the map's
sharpness figures (occupied cells, wall thickness, first-half/second-half consistency), with
--json as one JSON line (fields in README.md); --picture draws the odometry-only map beside the
scan-matched one.";

/// `rota-sim map`'s arguments.
#[derive(Debug, Args)]
pub struct MapArgs {
    /// The log (data/urg-logs/*.dat format).
    #[arg(value_name = "LOG")]
    log: PathBuf,
    /// Draw the maps side by side (.png).
    #[arg(long, value_name = "PATH.png")]
    picture: Option<PathBuf>,
    /// Print the figures as one JSON object.
    #[arg(long)]
    json: bool,
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

fn round4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

/// Maps the log and prints the figures.
pub fn run(a: MapArgs) -> Result<ExitCode, CliError> {
    let log_path = a.log.to_string_lossy().into_owned();
    let log = UrgLog::read(&a.log).map_err(CliError)?;
    let estimators: Vec<Box<dyn LogEstimator + Send>> = vec![
        Box::new(LogFilter::odometry_only()),
        Box::new(LogFilter::matched()),
    ];
    let m = map_log(&log, &PipelineConfig::default(), estimators);
    if let Some(path) = &a.picture {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| CliError::file(dir, e))?;
        }
        write_map_picture(path, &log_path, &m).map_err(|e| CliError::file(path, e))?;
    }
    let figures = |s: &Sharpness| {
        serde_json::json!({
            "occupied_cells": s.occupied_cells,
            "wall_thickness_mean_m": round4(s.walls.mean_m),
            "wall_thickness_median_m": round4(s.walls.median_m),
            "wall_cells_measured": s.walls.cells_measured,
            "consistency_3cm": s.consistency.fraction.map(round4),
            "consistency_cells_compared": s.consistency.cells_compared,
        })
    };
    let run_json = |name: &str| {
        m.runs.iter().find(|r| r.name == name).map(|r| {
            let last = r.trajectory.last().copied().unwrap_or_default();
            let mut v = figures(&r.sharpness);
            v["final_pose"] = serde_json::json!([
                round3(f64::from(last.position.x)),
                round3(f64::from(last.position.y)),
                round3(f64::from(last.theta))
            ]);
            v
        })
    };
    let f = &m.driver_faults;
    let summary = serde_json::json!({
        "log": log_path,
        "scans_in_log": m.scans_in_log,
        "scans_sent": m.scans_sent,
        "scans_mapped": m.scans_mapped,
        "dropped_lines": m.dropped_lines,
        "driver_faults": f.checksum + f.wrong_echo + f.error_status + f.silence + f.framing
            + f.bad_length + f.bad_parameters + f.serial + f.reconnects,
        "sim_time_s": round3(m.sim_time_s),
        "odometry_path_m": round3(m.odometry_path_m),
        "cell_m": round4(f64::from(m.geometry.resolution_m)),
        "grid_centre_m": [round3(f64::from(m.geometry.centre.x)), round3(f64::from(m.geometry.centre.y))],
        "odometry": run_json("odometry"),
        "matched": run_json("matched"),
    });
    if a.json {
        println!("{summary}");
    } else {
        println!(
            "{log_path}: {} of {} scans mapped through the URG driver, {:.1} m of odometry, {:.1} cm cells",
            m.scans_mapped,
            m.scans_in_log,
            m.odometry_path_m,
            100.0 * m.geometry.resolution_m
        );
        for r in &m.runs {
            println!(
                "  {}: {}",
                r.name,
                rota_host_sim::urglog::picture::caption(&r.sharpness)
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
