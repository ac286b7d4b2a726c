//! `rota-sim run`: one simulated mission in lockstep.

use super::args::{parse_positive, NoiseArgs, WorldArgs};
use super::CliError;
use clap::Args;
use rota_firmware::plan::clearway::ClearwayConfig;
use rota_firmware::plan::thesis::ThesisConfig;
use rota_firmware::plan::PlannerKind;
use rota_host_sim::capture::{CaptureParams, CaptureWriter};
use rota_host_sim::faults::Outage;
use rota_host_sim::picture::{Caption, FrameSpec, MissionPictures, PictureError};
use rota_host_sim::runner::{percentile, run_mission_observed, BaseBus, MissionSpec, Outcome};
use rota_host_sim::world::shortest::{
    goal_reachable, polyline_length_m, DiscGrid, ROBOT_RADIUS_M, SHORTEST_CELL_M,
};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

pub const AFTER_HELP: &str = "\
--faults SPEC: comma-separated KIND:FROM-TO[=VALUE], simulated seconds. KIND: urg, gp9 (silent);
  urg-/gp9-flip, -drop (=rate per byte), -garbage, -dup (=rate per cycle), -delay (=max ms),
  -reset (off, then power-on state); gpsfix (=metres), nofix, heading-freeze; ticks,
  overcurrent, i2t, latch, wheel-silent, frames (=rate), safeop. E.g. urg:4-6,gp9-flip:0-60=0.01

--json: one JSON object as the last stdout line; every field is described in README.md
  (`rota-sim`). `cycles` and `scans` both count navigation cycles (one per laser scan);
  `control_cycles` counts the 10 ms control cycles.

Refused with exit 2 before anything runs: a start outside the world or with the robot's
0.58 x 0.38 m footprint in an obstacle, a goal outside the world or inside an obstacle,
--cell-size for a world that is not a .map, or a cell size outside 0.001-5 m.
Progress goes to stderr: a bar on a terminal, a plain line every 10 s otherwise (--quiet: none).";

/// The longest --max-sim-time taken, seconds (115 days: past that it is a typo).
const MAX_SIM_TIME_S: f64 = 1e7;

/// `rota-sim run`'s flags.
#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    world: WorldArgs,
    /// The planner: clearway (the default, the best one) or thesis (the thesis's own).
    #[arg(long, value_name = "clearway|thesis", value_parser = parse_planner,
          default_value = "clearway")]
    planner: PlannerKind,
    #[command(flatten)]
    noise: NoiseArgs,
    /// Longest simulated time before the run ends as `timeout`, seconds.
    #[arg(long, value_name = "S", value_parser = parse_max_sim_time, default_value_t = 900.0,
          allow_hyphen_values = true)]
    max_sim_time: f64,
    /// Faults to inject (see below).
    #[arg(long, value_name = "SPEC", value_parser = parse_faults)]
    faults: Option<Faults>,
    /// How the firmware reaches the wheel controllers: direct, or ethercat (the rota program's
    /// EtherCAT master against an emulated EtherCAT segment, in process).
    #[arg(long, value_name = "direct|ethercat", value_parser = parse_base, default_value = "direct")]
    base: BaseBus,
    /// Give the firmware the goal in metres instead of latitude/longitude (by default it gets
    /// latitude/longitude through the GP9 home, as on the robot).
    #[arg(long)]
    goal_metres: bool,
    /// Record every byte on every link, with its simulated time, and the run's parameters
    /// (docs/capture-format.md).
    #[arg(long, value_name = "PATH")]
    capture: Option<PathBuf>,
    /// Draw the world, the firmware's map and the trajectory (.png or .svg).
    #[arg(long, value_name = "PATH.png|.svg", value_parser = parse_picture)]
    picture: Option<PathBuf>,
    /// Also write PNG frames every S simulated seconds while the mission runs, named after
    /// --picture: PATH-0001.png, PATH-0002.png, ... (needs --picture).
    #[arg(long, value_name = "S")]
    picture_every: Option<String>,
    /// Print one JSON summary line last (fields in README.md).
    #[arg(long)]
    json: bool,
    /// No progress on stderr.
    #[arg(long)]
    quiet: bool,
}

/// A parsed `--faults` list (a newtype: clap would take a bare `Vec` for repeated values).
#[derive(Debug, Clone)]
struct Faults(Vec<Outage>);

fn parse_faults(s: &str) -> Result<Faults, String> {
    Outage::parse_list(s).map(Faults)
}

fn parse_planner(s: &str) -> Result<PlannerKind, String> {
    PlannerKind::from_name(s).ok_or_else(|| format!("unknown planner `{s}` (clearway, thesis)"))
}

fn parse_base(s: &str) -> Result<BaseBus, String> {
    BaseBus::from_name(s).ok_or_else(|| format!("unknown base `{s}` (direct, ethercat)"))
}

fn parse_max_sim_time(s: &str) -> Result<f64, String> {
    parse_positive(s)
        .ok()
        .filter(|v| *v <= MAX_SIM_TIME_S)
        .ok_or_else(|| format!("takes seconds above 0, at most {MAX_SIM_TIME_S:e}, got `{s}`"))
}

/// A picture that cannot be written is refused before the mission runs, not after.
fn parse_picture(s: &str) -> Result<PathBuf, String> {
    let ext = Path::new(s)
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if matches!(ext.as_deref(), Some("png") | Some("svg")) {
        Ok(PathBuf::from(s))
    } else {
        Err(format!("`{s}`: the file name must end in .png or .svg"))
    }
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// Runs the mission and prints its summary.
pub fn run(a: RunArgs) -> Result<ExitCode, CliError> {
    let loaded = a.world.load()?;
    let (world_path, world, start) = (&loaded.path, &loaded.world, loaded.start);
    let goal = loaded
        .goal
        .ok_or_else(|| CliError::file(world_path, "the world has no goal: give --goal X,Y"))?;
    let (noise, seed) = (a.noise.noise, a.noise.seed);
    let planner = a.planner;
    let spec = MissionSpec {
        start,
        goal,
        planner,
        noise,
        seed,
        max_sim_time_s: a.max_sim_time,
        goal_as_latlon: !a.goal_metres,
        progress: !a.quiet,
        faults: a.faults.map(|f| f.0).unwrap_or_default(),
        base: a.base,
    };
    // Pictures that cannot be written are refused before the mission runs, not after.
    let picture_error = |e: PictureError| CliError(e.to_string());
    let frames = a
        .picture_every
        .as_deref()
        .map(|s| FrameSpec::parse(s, a.picture.as_deref()))
        .transpose()
        .map_err(picture_error)?;
    let caption = Caption {
        world: world_path.file_name().map_or_else(
            || world_path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        ),
        planner: planner.name().to_string(),
        noise: noise.name().to_string(),
        seed,
        outcome: None,
        sim_time_s: 0.0,
        frame: None,
    };
    let mut pictures = MissionPictures::new(
        world,
        caption,
        (start.x, start.y),
        goal,
        a.picture.clone(),
        frames,
    )
    .map_err(picture_error)?;
    let capture = match &a.capture {
        Some(p) => {
            // Only a regular file of bounded size (as `World::load` read it just before).
            let world_bytes = rota_host_sim::files::read_regular_file(
                world_path,
                rota_host_sim::world::limits::MAX_WORLD_FILE_LEN,
            )
            .ok();
            let params = CaptureParams::for_mission(
                world_path,
                world_bytes.as_deref(),
                loaded.options.cell_size_m,
                loaded.options.bounds,
                world,
                &spec,
            );
            let w = CaptureWriter::create(p, &params).map_err(|e| CliError::file(p, e))?;
            Some((p, w))
        }
        None => None,
    };
    let wall = std::time::Instant::now();
    let taps = capture.as_ref().map(|(_, w)| w.taps());
    let r = run_mission_observed(world, &spec, taps, Some(&mut pictures));
    let wall_time_s = wall.elapsed().as_secs_f64();
    if let Some((p, w)) = capture {
        w.finish().map_err(|e| CliError::file(p, e))?;
    }
    pictures.finish().map_err(picture_error)?;

    // One known-map grid for shortest_path_m and gps_goal_reachable (same inflation).
    let disc = DiscGrid::new(world, SHORTEST_CELL_M, ROBOT_RADIUS_M);
    let shortest = disc
        .route((start.x, start.y), goal)
        .map(|p| polyline_length_m(&p));
    // Reachable: the disc can stand within the planner's arrival tolerance of the GPS goal.
    let tolerance_m = f64::from(match planner {
        PlannerKind::Clearway => ClearwayConfig::default().goal_tolerance_m,
        PlannerKind::Thesis => ThesisConfig::default().reach_tolerance_m,
    });
    let gps_goal_reachable = r
        .gps_goal
        .map(|g| goal_reachable(world, &disc, (start.x, start.y), g, tolerance_m));
    let gps_goal_offset_m = r
        .gps_goal
        .map(|(x, y)| round3((x - goal.0).hypot(y - goal.1)));
    // How far from where it was sent the robot stopped (a `near_goal`'s shortfall).
    let gps_goal_error_m = r
        .gps_goal
        .map(|(x, y)| round3((x - r.final_pose.x).hypot(y - r.final_pose.y)));
    let path_ratio = match (r.outcome, shortest) {
        (Outcome::Reached, Some(d)) if d > 0.0 => Some(round3(r.path_length_m / d)),
        _ => None,
    };
    let summary = serde_json::json!({
        "outcome": r.outcome.name(),
        "returned_to_start": r.returned_to_start,
        "path_length_m": round3(r.path_length_m),
        "sim_time_s": round3(r.sim_time_s),
        "wall_time_s": round3(wall_time_s),
        // docs/interfaces.md: `cycles` = navigation cycles, one per scan; `scans` says so by name.
        "cycles": r.cycles,
        "scans": r.cycles,
        "control_cycles": r.control_cycles,
        "collisions": r.collisions,
        "min_clearance_m": round3(r.min_clearance_m),
        "final_error_m": round3(r.final_error_m),
        "cycle_us_p50": percentile(&r.cycle_us, 50.0),
        "cycle_us_p99": percentile(&r.cycle_us, 99.0),
        "cycle_us_max": r.cycle_us.iter().copied().max().unwrap_or(0),
        "planner": planner.name(),
        "noise": noise.name(),
        "seed": seed,
        "declared_impossible": r.declared_impossible,
        "safety_interventions": r.safety_interventions,
        "scan_matches": r.estimator.scan_matches,
        "match_rejects": r.estimator.match_rejects,
        "fix_rejects": r.estimator.fix_rejects,
        "heading_rejects": r.estimator.heading_rejects,
        "odometry_rejects": r.estimator.odometry_rejects,
        "base": a.base.name(),
        "faults_injected": r.faults_injected,
        "device_resets": r.device_resets,
        "resyncs": r.resyncs,
        "stops_for_data_loss": r.stops_for_data_loss,
        "dropped_scans": r.dropped_scans,
        "bad_packets": r.bad_packets,
        "fault_cycles": r.fault_cycles,
        "base_ready_s": r.base_ready_s.map(round3),
        "mission_start_s": r.mission_start_s.map(round3),
        "pose_error_m_max": r.pose_error_m_max.map(round3),
        "pose_error_m_p95": r.pose_error_m_p95.map(round3),
        "heading_error_deg_max": r.heading_error_deg_max.map(round3),
        "heading_error_deg_p95": r.heading_error_deg_p95.map(round3),
        "map_quality": r.map_quality.map(round3),
        "map_occupied_cells": r.map_occupied_cells,
        "shortest_path_m": shortest.map(round3),
        "path_ratio": path_ratio,
        "gps_goal": r.gps_goal.map(|(x, y)| [round3(x), round3(y)]),
        "gps_goal_reachable": gps_goal_reachable,
        "gps_goal_offset_m": gps_goal_offset_m,
        "gps_goal_error_m": gps_goal_error_m,
        "world": world_path.display().to_string(),
    });
    if a.json {
        println!("{summary}");
    } else {
        println!(
            "{}: {} after {:.1} s simulated ({:.2} s wall), {:.2} m driven, final error {:.3} m, min clearance {:.3} m",
            world_path.display(),
            r.outcome.name(),
            r.sim_time_s,
            wall_time_s,
            r.path_length_m,
            r.final_error_m,
            r.min_clearance_m
        );
    }
    Ok(ExitCode::SUCCESS)
}
