//! `rota-sim`: run simulated missions, serve the emulated devices, replay captures.
//! The command line is Rota's contract (`interfaces.md`); see `rota-sim --help`.

// The run summary is one large `json!` object.
#![recursion_limit = "256"]

use rota_firmware::plan::clearway::ClearwayConfig;
use rota_firmware::plan::thesis::ThesisConfig;
use rota_firmware::plan::{MarkerKind, PlannerKind};
use rota_host_sim::capture::{read_capture_file, CaptureParams, CaptureWriter};
use rota_host_sim::noise::NoiseModel;
use rota_host_sim::picture::{write_picture, PictureInput};
use rota_host_sim::replay::{replay, world_matches, ReplayOutcome};
use rota_host_sim::runner::{percentile, run_mission, BaseBus, MissionSpec, Outage, Outcome};
use rota_host_sim::world::generate::{generate, Kind};
use rota_host_sim::world::shortest::{
    goal_reachable, polyline_length_m, DiscGrid, ROBOT_RADIUS_M, SHORTEST_CELL_M,
};
use rota_host_sim::world::{Pose, World, WorldOptions};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

const USAGE: &str = "\
rota-sim — Rota's simulator

USAGE:
  rota-sim sizes                 print the firmware's fixed memory (bytes)
  rota-sim run --world PATH [--cell-size M] [--bounds X0,Y0,X1,Y1]
               (or --scen FILE.scen --index N instead of --world: Moving AI scenario N,
               0-based after the `version 1` line; its map, start cell facing the goal
               and goal cell, at --cell-size metres per cell)
               [--start X,Y,THETA] [--goal X,Y] [--planner clearway|thesis]
               [--seed N] [--noise none|datasheet|harsh] [--max-sim-time S (900)]
               [--faults SPEC] [--base direct|ethercat]
               [--goal-metres] [--capture PATH] [--picture PATH.png|.svg] [--json] [--quiet]
               (--base ethercat: the rota program's EtherCAT master drives an emulated
               EtherCAT segment of the youBot's wheel controllers, in process)
               --faults: comma-separated KIND:FROM-TO[=VALUE], simulated seconds. KIND:
               urg, gp9 (silent); urg-/gp9-flip, -drop (=rate per byte), -garbage, -dup
               (=rate per cycle), -delay (=max ms), -reset (off, then power-on state);
               gpsfix (=metres), nofix, heading-freeze; ticks, overcurrent, i2t, latch,
               wheel-silent, frames (=rate), safeop
  rota-sim replay CAPTURE
  rota-sim map LOG [--picture PATH.png] [--json]
  rota-sim generate --kind KIND --seed N [--walled-in] [--out PATH]

  rota-sim serve --world PATH [--cell-size M] [--bounds X0,Y0,X1,Y1] [--start X,Y,THETA]
                 [--goal X,Y] [--seed N] [--noise none|datasheet|harsh]
                 [--urg-pty LINK] [--urg-tcp ADDR] [--gp9-pty LINK] [--base-socket PATH]
                 [--base-ethercat IFACE] [--duration S] [--quiet]

  serve           the emulated devices in real time until SIGINT/SIGTERM (or --duration S);
                  prints one line per device (`urg-pty LINK -> /dev/pts/N`, `urg-tcp ADDR`,
                  `gp9-pty LINK -> /dev/pts/N`, `base-socket PATH`, `base-ethercat IFACE`),
                  then, when stopped, the `run --json` summary as its last line (outcome
                  reached|collision|running; with --base-ethercat also `base_ethercat`: iface,
                  frames, replies, dropped, io_errors, pd_cycles, mailbox_requests, realtime)
  --base-ethercat IFACE
                  serve the wheel controllers as the youBot's EtherCAT segment on network
                  interface IFACE (raw socket, ethertype 0x88A4; needs CAP_NET_RAW): a master
                  on the other end, e.g. `rota --base ethercat:vethA` over a veth pair
                  (ip link add vethA type veth peer name vethB), brings it up as the robot.
                  The same wheels as --base-socket. The responder thread asks for SCHED_FIFO
                  (CAP_SYS_NICE) so replies do not wait for a loaded scheduler (`realtime`)
  --goal-metres   give the firmware the goal in metres instead of latitude/longitude
                  (by default it gets latitude/longitude through the GP9 home, as on the robot)
  --capture PATH  record every byte on every link, with its simulated time, and the run's
                  parameters (format: docs/capture-format.md)
  --json          print one JSON summary line last (fields in README.md, rota-sim), among them
                  pose_error_m_max/_p95 (m) and heading_error_deg_max/_p95 (deg): the estimate's
                  error with the start offset left out; map_quality (0-1): share of occupied map
                  cells within 0.03 m of a true surface; map_occupied_cells
  shortest_path_m the known-map shortest path (m) for the robot's inscribed circle (0.19 m +
                  2 cm), a lower bound on what the footprint can drive; null if none.
                  path_ratio = path_length_m / shortest_path_m for reached missions, else null
  gps_goal        [x, y] (m, true frame): the given goal carried from the firmware's frame into
                  the true one (where the firmware really heads under GPS error);
                  gps_goal_reachable: the inscribed circle (as shortest_path_m) has a known-map
                  route to stand within the planner's goal tolerance (0.05 m) of it; false
                  outside the bounds or inside an obstacle; gps_goal_offset_m (m): its distance
                  from the given goal. All null without an estimate
  generate        write a seeded 10 x 10 m .toml world (stdout or --out PATH); KIND is scatter,
                  forest, maze, longwall, corridor, office, trap or empty; --walled-in encloses
                  the goal in a closed wall ring (no route). Solvable worlds are checked for the
                  0.58 x 0.38 m footprint + 2 cm and re-drawn until they pass
  replay          feed a capture's device bytes into the firmware and compare every byte it
                  sends; exit 0 `identical`, 1 the first difference, 2 a damaged capture
  map             map a real URG-04LX log (data/urg-logs/*.dat format) the robot's way: each
                  scan as SCIP 2.0 MD bytes from the emulated URG into the firmware's URG driver,
                  mapped by the firmware's occupancy grid from differential-drive odometry;
                  prints the map's sharpness figures (occupied cells, wall thickness,
                  first-half/second-half consistency), with --json as one JSON line; --picture
                  draws the odometry-only map beside the (pending) scan-matched one
";

/// A one-line error for the user; exit status 2.
struct CliError(String);

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("run") => cmd_run(&args[1..]),
        Some("sizes") => {
            print_sizes();
            return ExitCode::SUCCESS;
        }
        Some("serve") => cmd_serve(&args[1..]),
        Some("replay") => cmd_replay(&args[1..]),
        Some("map") => cmd_map(&args[1..]),
        Some("generate") => cmd_generate(&args[1..]),
        Some("-h") | Some("--help") | Some("help") | None => {
            print!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Some(other) => Err(CliError(format!("unknown command `{other}` (try --help)"))),
    };
    match result {
        Ok(code) => code,
        Err(CliError(msg)) => {
            eprintln!("rota-sim: {msg}");
            ExitCode::from(2)
        }
    }
}

/// Splits `--flag value` pairs; flags without a value are listed in `switches`.
struct Args {
    pairs: Vec<(String, Option<String>)>,
}

impl Args {
    fn parse(args: &[String], switches: &[&str], valued: &[&str]) -> Result<Self, CliError> {
        let mut pairs = Vec::new();
        let mut it = args.iter();
        while let Some(a) = it.next() {
            if switches.contains(&a.as_str()) {
                pairs.push((a.clone(), None));
            } else if valued.contains(&a.as_str()) {
                let v = it
                    .next()
                    .ok_or_else(|| CliError(format!("{a} needs a value")))?;
                pairs.push((a.clone(), Some(v.clone())));
            } else {
                return Err(CliError(format!("unknown argument `{a}` (try --help)")));
            }
        }
        Ok(Self { pairs })
    }

    fn value(&self, name: &str) -> Option<&str> {
        self.pairs
            .iter()
            .rev()
            .find(|(k, _)| k == name)
            .and_then(|(_, v)| v.as_deref())
    }

    fn flag(&self, name: &str) -> bool {
        self.pairs.iter().any(|(k, _)| k == name)
    }
}

fn numbers<const N: usize>(name: &str, s: &str) -> Result<[f64; N], CliError> {
    let parts: Vec<&str> = s.split(',').collect();
    let bad = || {
        CliError(format!(
            "{name} takes {N} comma-separated numbers, got `{s}`"
        ))
    };
    if parts.len() != N {
        return Err(bad());
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p.trim().parse::<f64>().map_err(|_| bad())?;
        if !o.is_finite() {
            return Err(bad());
        }
    }
    Ok(out)
}

fn cmd_run(args: &[String]) -> Result<ExitCode, CliError> {
    let a = Args::parse(
        args,
        &["--json", "--quiet", "--goal-metres"],
        &[
            "--world",
            "--cell-size",
            "--bounds",
            "--start",
            "--goal",
            "--planner",
            "--seed",
            "--noise",
            "--faults",
            "--base",
            "--max-sim-time",
            "--capture",
            "--picture",
            "--scen",
            "--index",
        ],
    )?;
    let WorldArgs {
        path: world_path,
        options,
        world,
        start,
        goal,
    } = world_args(&a)?;
    let goal = goal.ok_or_else(|| CliError("--goal X,Y is required for this world".into()))?;
    let planner = match a.value("--planner") {
        Some(name) => PlannerKind::from_name(name)
            .ok_or_else(|| CliError(format!("unknown planner `{name}` (clearway, thesis)")))?,
        None => PlannerKind::default(),
    };
    let (noise, seed) = noise_args(&a)?;
    let max_sim_time_s = match a.value("--max-sim-time") {
        Some(s) => s
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v > 0.0)
            .ok_or_else(|| CliError(format!("--max-sim-time takes seconds, got `{s}`")))?,
        None => 900.0,
    };
    let faults = match a.value("--faults") {
        Some(f) => Outage::parse_list(f).map_err(CliError)?,
        None => Vec::new(),
    };
    let base = match a.value("--base") {
        Some(name) => BaseBus::from_name(name)
            .ok_or_else(|| CliError(format!("unknown --base `{name}` (direct, ethercat)")))?,
        None => BaseBus::Direct,
    };
    // A picture that cannot be written is refused before the mission runs, not after.
    if let Some(p) = a.value("--picture") {
        let ext = Path::new(p)
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if !matches!(ext.as_deref(), Some("png") | Some("svg")) {
            return Err(CliError(format!(
                "--picture `{p}`: the file name must end in .png or .svg"
            )));
        }
    }
    let spec = MissionSpec {
        start,
        goal,
        planner,
        noise,
        seed,
        max_sim_time_s,
        goal_as_latlon: !a.flag("--goal-metres"),
        progress: !a.flag("--quiet"),
        faults,
        base,
    };
    let capture = match a.value("--capture") {
        Some(p) => {
            // Only a regular file of bounded size (as `World::load` read it just before).
            let world_bytes = rota_host_sim::files::read_regular_file(
                &world_path,
                rota_host_sim::world::limits::MAX_WORLD_FILE_LEN,
            )
            .ok();
            let params = CaptureParams::for_mission(
                &world_path,
                world_bytes.as_deref(),
                options.cell_size_m,
                options.bounds,
                &world,
                &spec,
            );
            let w = CaptureWriter::create(Path::new(p), &params)
                .map_err(|e| CliError(format!("{p}: {e}")))?;
            Some((p, w))
        }
        None => None,
    };
    let wall = std::time::Instant::now();
    let r = run_mission(&world, &spec, capture.as_ref().map(|(_, w)| w.taps()));
    let wall_time_s = wall.elapsed().as_secs_f64();
    if let Some((p, w)) = capture {
        w.finish().map_err(|e| CliError(format!("{p}: {e}")))?;
    }

    if let Some(p) = a.value("--picture") {
        let pick = |k: MarkerKind| -> Vec<(f64, f64)> {
            r.markers
                .iter()
                .filter(|(_, m)| *m == k)
                .map(|(p, _)| *p)
                .collect()
        };
        let title = format!(
            "{} — {} — {}",
            world_path.display(),
            planner.name(),
            r.outcome.name()
        );
        let input = PictureInput {
            world: &world,
            map_occupied: &r.map_occupied,
            map_cell_m: r.map_cell_m,
            trajectory: &r.trajectory,
            waypoints: &pick(MarkerKind::Waypoint),
            tree_nodes: &pick(MarkerKind::TreeNode),
            dead_nodes: &pick(MarkerKind::DeadNode),
            start: (start.x, start.y),
            goal,
            footprint_at_end: Some(r.final_pose),
            title: &title,
        };
        let path = PathBuf::from(p);
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| CliError(format!("{}: {e}", dir.display())))?;
        }
        write_picture(&path, &input).map_err(|e| CliError(format!("{p}: {e}")))?;
    }

    // One known-map grid for shortest_path_m and gps_goal_reachable (same inflation).
    let disc = DiscGrid::new(&world, SHORTEST_CELL_M, ROBOT_RADIUS_M);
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
        .map(|g| goal_reachable(&world, &disc, (start.x, start.y), g, tolerance_m));
    let gps_goal_offset_m = r
        .gps_goal
        .map(|(x, y)| round3((x - goal.0).hypot(y - goal.1)));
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
        "cycles": r.cycles,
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
        "base": base.name(),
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
        "world": world_path.display().to_string(),
    });
    if a.flag("--json") {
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

/// `--noise` (default none) and `--seed` (default 0).
fn noise_args(a: &Args) -> Result<(NoiseModel, u64), CliError> {
    let noise = match a.value("--noise") {
        Some(name) => NoiseModel::from_name(name)
            .ok_or_else(|| CliError(format!("unknown noise `{name}` (none, datasheet, harsh)")))?,
        None => NoiseModel::None,
    };
    let seed = match a.value("--seed") {
        Some(s) => s
            .parse::<u64>()
            .map_err(|_| CliError(format!("--seed takes a whole number, got `{s}`")))?,
        None => 0,
    };
    Ok((noise, seed))
}

/// What `--world`, `--cell-size`, `--bounds`, `--start` and `--goal` describe.
struct WorldArgs {
    path: PathBuf,
    options: WorldOptions,
    world: World,
    start: Pose,
    goal: Option<(f64, f64)>,
}

/// Loads the world and reads the start (required) and goal (from the flags or the world file).
fn world_args(a: &Args) -> Result<WorldArgs, CliError> {
    // `--scen FILE --index N` (run only) names the map and gives the start and goal.
    let scenario = match a.value("--scen") {
        Some(f) => {
            let index = a
                .value("--index")
                .unwrap_or("0")
                .parse::<usize>()
                .map_err(|_| CliError("--index takes a whole number".into()))?;
            let s = rota_host_sim::world::scen::load_index(Path::new(f), index)
                .map_err(|e| CliError(format!("{f}: {e}")))?;
            Some((s.map_path(Path::new(f)), s))
        }
        None => None,
    };
    let path = match (&scenario, a.value("--world")) {
        (Some((p, _)), _) => p.clone(),
        (None, Some(w)) => PathBuf::from(w),
        (None, None) => return Err(CliError("--world PATH is required".into())),
    };
    let mut options = WorldOptions::default();
    if let Some(s) = a.value("--cell-size") {
        let m: f64 = s
            .parse()
            .ok()
            .filter(|m: &f64| m.is_finite() && *m > 0.0)
            .ok_or_else(|| CliError(format!("--cell-size takes a positive number, got `{s}`")))?;
        options.cell_size_m = Some(m);
    }
    if let Some(s) = a.value("--bounds") {
        options.bounds = Some(numbers::<4>("--bounds", s)?);
    }
    let world =
        World::load(&path, &options).map_err(|e| CliError(format!("{}: {e}", path.display())))?;
    let cell_m = options
        .cell_size_m
        .unwrap_or(rota_host_sim::world::DEFAULT_CELL_SIZE_M);
    let start = match (a.value("--start"), &scenario) {
        (Some(s), _) => {
            let [x, y, theta] = numbers::<3>("--start", s)?;
            Pose { x, y, theta }
        }
        (None, Some((_, s))) => {
            let (x, y) = s.start_m(cell_m);
            Pose {
                x,
                y,
                theta: s.start_heading_rad(),
            }
        }
        (None, None) => world
            .start()
            .ok_or_else(|| CliError("--start X,Y,THETA is required for this world".into()))?,
    };
    let goal = match (a.value("--goal"), &scenario) {
        (Some(s), _) => {
            let [x, y] = numbers::<2>("--goal", s)?;
            Some((x, y))
        }
        (None, Some((_, s))) => Some(s.goal_m(cell_m)),
        (None, None) => world.goal(),
    };
    Ok(WorldArgs {
        path,
        options,
        world,
        start,
        goal,
    })
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

fn cmd_serve(args: &[String]) -> Result<ExitCode, CliError> {
    use rota_host_sim::serve::{serve, ServeSpec};
    use std::io::Write as _;
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;
    let a = Args::parse(
        args,
        &["--quiet", "--json"],
        &[
            "--world",
            "--cell-size",
            "--bounds",
            "--start",
            "--goal",
            "--seed",
            "--noise",
            "--urg-pty",
            "--urg-tcp",
            "--gp9-pty",
            "--base-socket",
            "--base-ethercat",
            "--duration",
        ],
    )?;
    let WorldArgs {
        path: world_path,
        world,
        start,
        goal,
        ..
    } = world_args(&a)?;
    let (noise, seed) = noise_args(&a)?;
    let urg_tcp = match a.value("--urg-tcp") {
        Some(s) => Some(s.parse::<std::net::SocketAddr>().map_err(|_| {
            CliError(format!(
                "--urg-tcp takes ADDRESS:PORT (e.g. 127.0.0.1:10940), got `{s}`"
            ))
        })?),
        None => None,
    };
    let duration_s = match a.value("--duration") {
        // At most a year: the value becomes a Duration, and 1e300 s is a typo.
        Some(s) => Some(
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0 && *v <= 3.2e7)
                .ok_or_else(|| {
                    CliError(format!(
                        "--duration takes seconds (at most 3.2e7, a year), got `{s}`"
                    ))
                })?,
        ),
        None => None,
    };
    let spec = ServeSpec {
        start,
        goal,
        noise,
        seed,
        urg_pty: a.value("--urg-pty").map(PathBuf::from),
        urg_tcp,
        gp9_pty: a.value("--gp9-pty").map(PathBuf::from),
        base_socket: a.value("--base-socket").map(PathBuf::from),
        base_ethercat: a.value("--base-ethercat").map(String::from),
        duration_s,
        progress: !a.flag("--quiet"),
    };
    if spec.urg_pty.is_none()
        && spec.urg_tcp.is_none()
        && spec.gp9_pty.is_none()
        && spec.base_socket.is_none()
        && spec.base_ethercat.is_none()
    {
        return Err(CliError(
            "nothing to serve: give --urg-pty, --urg-tcp, --gp9-pty, --base-socket and/or \
             --base-ethercat"
                .into(),
        ));
    }
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, stop.clone())
            .map_err(|e| CliError(format!("cannot handle signal {signal}: {e}")))?;
    }
    let wall = std::time::Instant::now();
    let r = serve(&world, &spec, &stop, &mut |endpoint| {
        println!("{endpoint}");
        let _ = std::io::stdout().flush();
    })
    .map_err(|e| CliError(e.to_string()))?;
    let summary = serde_json::json!({
        "outcome": r.outcome.name(),
        "returned_to_start": false,
        "path_length_m": round3(r.path_length_m),
        "sim_time_s": round3(r.sim_time_s),
        "wall_time_s": round3(wall.elapsed().as_secs_f64()),
        "cycles": r.scans,
        "collisions": r.collisions,
        "min_clearance_m": round3(r.min_clearance_m),
        "final_error_m": round3(r.final_error_m),
        "cycle_us_p50": 0,
        "cycle_us_p99": 0,
        "cycle_us_max": 0,
        "noise": noise.name(),
        "seed": seed,
        "final_pose": [round3(r.final_pose.x), round3(r.final_pose.y), round3(r.final_pose.theta)],
        "final_speed_m_s": round3(r.final_speed_m_s),
        "world": world_path.display().to_string(),
        "base_ethercat": r.ethercat.as_ref().map(|e| serde_json::json!({
            "iface": e.iface,
            "frames": e.frames,
            "replies": e.replies,
            "dropped": e.dropped,
            "io_errors": e.io_errors,
            "realtime": e.realtime,
            "pd_cycles": e.pd_cycles,
            "mailbox_requests": e.mailbox_requests,
        })),
    });
    println!("{summary}");
    Ok(ExitCode::SUCCESS)
}

fn cmd_generate(args: &[String]) -> Result<ExitCode, CliError> {
    let a = Args::parse(args, &["--walled-in"], &["--kind", "--seed", "--out"])?;
    let names: Vec<&str> = Kind::ALL.iter().map(|k| k.name()).collect();
    let kind = match a.value("--kind") {
        Some(k) => Kind::from_name(k)
            .ok_or_else(|| CliError(format!("unknown kind `{k}` ({})", names.join(", "))))?,
        None => {
            return Err(CliError(format!(
                "--kind is required ({})",
                names.join(", ")
            )))
        }
    };
    let seed = match a.value("--seed") {
        Some(s) => s
            .parse::<u64>()
            .map_err(|_| CliError(format!("--seed takes a whole number, got `{s}`")))?,
        None => return Err(CliError("--seed N is required".into())),
    };
    let g = generate(kind, seed, a.flag("--walled-in")).map_err(|e| CliError(e.to_string()))?;
    match a.value("--out") {
        Some(p) => {
            let path = PathBuf::from(p);
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .map_err(|e| CliError(format!("{}: {e}", dir.display())))?;
            }
            std::fs::write(&path, &g.text).map_err(|e| CliError(format!("{p}: {e}")))?;
        }
        None => print!("{}", g.text),
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_replay(args: &[String]) -> Result<ExitCode, CliError> {
    let mut path = None;
    for a in args {
        if a == "-h" || a == "--help" {
            print!("{USAGE}");
            return Ok(ExitCode::SUCCESS);
        }
        if a.starts_with("--") || path.replace(a.as_str()).is_some() {
            return Err(CliError(format!(
                "unexpected argument `{a}` (usage: rota-sim replay CAPTURE)"
            )));
        }
    }
    let path = path.ok_or_else(|| CliError("usage: rota-sim replay CAPTURE".into()))?;
    let capture =
        read_capture_file(Path::new(path)).map_err(|e| CliError(format!("{path}: {e}")))?;
    if world_matches(&capture, Path::new(".")) == Some(false) {
        eprintln!(
            "rota-sim: note: {} differs from the captured world (replay does not need it)",
            capture.params.world_path
        );
    }
    match replay(&capture).map_err(|e| CliError(format!("{path}: {e}")))? {
        ReplayOutcome::Identical(s) => {
            println!(
                "identical: {} cycles ({:.2} s simulated); the firmware sent {} URG bytes, {} GP9 bytes, {} base exchanges and {} mailbox transactions, all as recorded",
                s.cycles,
                capture.end_time_us as f64 * 1e-6,
                s.urg_bytes,
                s.gp9_bytes,
                s.exchanges,
                s.mailbox
            );
            Ok(ExitCode::SUCCESS)
        }
        ReplayOutcome::Different(d) => {
            println!("{d}");
            Ok(ExitCode::from(1))
        }
    }
}

/// `rota-sim sizes`: the firmware's fixed memory, as laid out by this build (bytes).
fn print_sizes() {
    use rota_firmware::controller::{Controller, Maps};
    use rota_firmware::plan::clearway::ClearwayPlanner;
    use rota_firmware::plan::thesis::ThesisPlanner;
    use std::mem::size_of;
    let rows = [
        (
            "Maps (occupancy grid 1001x1001 + clearance grid 251x251)",
            size_of::<Maps>(),
        ),
        (
            "ClearwayPlanner (A* state, route)",
            size_of::<ClearwayPlanner>(),
        ),
        (
            "ThesisPlanner (dilation, tree, skeleton window)",
            size_of::<ThesisPlanner>(),
        ),
        (
            "Controller (drivers, estimator, navigator; borrows the above)",
            size_of::<Controller<'static, ClearwayPlanner>>(),
        ),
    ];
    for (name, bytes) in rows {
        println!("{bytes:>10}  {name}");
    }
    let total = size_of::<Maps>()
        + size_of::<ClearwayPlanner>()
        + size_of::<Controller<'static, ClearwayPlanner>>();
    println!("{total:>10}  total with the default (clearway) planner");
}

fn cmd_map(args: &[String]) -> Result<ExitCode, CliError> {
    use rota_host_sim::urglog::parse::UrgLog;
    use rota_host_sim::urglog::picture::write_map_picture;
    use rota_host_sim::urglog::pipeline::{map_log, PipelineConfig};
    use rota_host_sim::urglog::sharpness::Sharpness;
    use rota_host_sim::urglog::{LogEstimator, LogFilter};
    if args.iter().any(|a| a == "-h" || a == "--help") {
        print!("{USAGE}");
        return Ok(ExitCode::SUCCESS);
    }
    let (log_path, rest) = match args.split_first() {
        Some((p, rest)) if !p.starts_with("--") => (p.as_str(), rest),
        _ => {
            return Err(CliError(
                "usage: rota-sim map LOG [--picture PATH.png] [--json]".into(),
            ))
        }
    };
    let a = Args::parse(rest, &["--json"], &["--picture"])?;
    let log = UrgLog::read(Path::new(log_path)).map_err(CliError)?;
    let estimators: Vec<Box<dyn LogEstimator + Send>> = vec![
        Box::new(LogFilter::odometry_only()),
        Box::new(LogFilter::matched()),
    ];
    let m = map_log(&log, &PipelineConfig::default(), estimators);
    if let Some(p) = a.value("--picture") {
        let path = PathBuf::from(p);
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| CliError(format!("{}: {e}", dir.display())))?;
        }
        write_map_picture(&path, log_path, &m).map_err(|e| CliError(format!("{p}: {e}")))?;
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
    if a.flag("--json") {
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

fn round4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}
