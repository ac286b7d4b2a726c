//! `rota-sim serve`: the emulated devices in real time.

use super::args::{NoiseArgs, WorldArgs};
use super::CliError;
use clap::Args;
use rota_host_sim::serve::{serve, ServeSpec};
use std::io::Write as _;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

pub const AFTER_HELP: &str = "\
Prints one line per device (`urg-pty LINK -> /dev/pts/N`, `urg-tcp ADDR`, `gp9-pty LINK ->
/dev/pts/N`, `base-socket PATH`, `base-ethercat IFACE`), then serves until SIGINT/SIGTERM (or
--duration S), removes its links, and prints the `run --json` summary as its last line (outcome
reached|collision|running; with --base-ethercat also `base_ethercat`; fields in README.md).

A link or socket path another live serve uses is refused (exit 2): a --base-socket that answers
a connection, a pty link that points at an open pty. A stale one (its serve was killed) is
replaced. --base-ethercat IFACE needs CAP_NET_RAW: a master on the other end, e.g.
`rota --base ethercat:vethA` over a veth pair, brings the segment up as the robot.";

/// At most a year: the value becomes a Duration, and 1e300 s is a typo.
const MAX_DURATION_S: f64 = 3.2e7;

/// `rota-sim serve`'s flags.
#[derive(Debug, Args)]
pub struct ServeArgs {
    #[command(flatten)]
    world: WorldArgs,
    #[command(flatten)]
    noise: NoiseArgs,
    /// Serve the URG-04LX (SCIP 2.0) on a pty; LINK becomes a symlink to it.
    #[arg(long, value_name = "LINK")]
    urg_pty: Option<PathBuf>,
    /// Serve the URG-04LX on TCP at ADDRESS:PORT (port 0: any free port).
    #[arg(long, value_name = "ADDR", value_parser = parse_addr)]
    urg_tcp: Option<SocketAddr>,
    /// Serve the GP9 (binary packets) on a pty; LINK becomes a symlink to it.
    #[arg(long, value_name = "LINK")]
    gp9_pty: Option<PathBuf>,
    /// Serve the wheel controllers' process data on a Unix socket (docs/base-socket.md).
    #[arg(long, value_name = "PATH")]
    base_socket: Option<PathBuf>,
    /// Serve the wheel controllers as the youBot's EtherCAT segment on a network interface
    /// (raw socket, ethertype 0x88A4; needs CAP_NET_RAW).
    #[arg(long, value_name = "IFACE")]
    base_ethercat: Option<String>,
    /// Stop by itself after this many seconds of wall time (at most 3.2e7, a year).
    #[arg(long, value_name = "S", value_parser = parse_duration, allow_hyphen_values = true)]
    duration: Option<f64>,
    /// No progress on stderr.
    #[arg(long)]
    quiet: bool,
    /// Accepted for symmetry with `run`: the JSON summary is always printed.
    #[arg(long)]
    json: bool,
}

fn parse_addr(s: &str) -> Result<SocketAddr, String> {
    s.parse()
        .map_err(|_| format!("takes ADDRESS:PORT (e.g. 127.0.0.1:10940), got `{s}`"))
}

fn parse_duration(s: &str) -> Result<f64, String> {
    s.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite() && *v > 0.0 && *v <= MAX_DURATION_S)
        .ok_or_else(|| format!("takes seconds (at most {MAX_DURATION_S:e}, a year), got `{s}`"))
}

/// Refuses a pty link that points at an open pty: another serve (or a program given the pty)
/// is using it, and replacing the link would cut its clients off. A link to a pty that is gone
/// (its serve was killed) is stale and may be replaced.
fn check_link_free(flag: &str, link: &Path) -> Result<(), CliError> {
    use std::os::unix::fs::FileTypeExt;
    let Ok(m) = std::fs::symlink_metadata(link) else {
        return Ok(());
    };
    if !m.file_type().is_symlink() {
        // serve names this case itself.
        return Ok(());
    }
    match std::fs::metadata(link) {
        Ok(target) if target.file_type().is_char_device() => Err(CliError(format!(
            "{flag} {}: in use, it points at the open pty {} (another serve?); remove it if not",
            link.display(),
            std::fs::read_link(link)
                .map(|t| t.display().to_string())
                .unwrap_or_default()
        ))),
        _ => Ok(()),
    }
}

/// Serves until stopped and prints the summary.
pub fn run(a: ServeArgs) -> Result<ExitCode, CliError> {
    let loaded = a.world.load()?;
    let (noise, seed) = (a.noise.noise, a.noise.seed);
    if a.urg_pty.is_none()
        && a.urg_tcp.is_none()
        && a.gp9_pty.is_none()
        && a.base_socket.is_none()
        && a.base_ethercat.is_none()
    {
        return Err(CliError(
            "nothing to serve: give --urg-pty, --urg-tcp, --gp9-pty, --base-socket and/or \
             --base-ethercat"
                .into(),
        ));
    }
    if let Some(l) = &a.urg_pty {
        check_link_free("--urg-pty", l)?;
    }
    if let Some(l) = &a.gp9_pty {
        check_link_free("--gp9-pty", l)?;
    }
    let spec = ServeSpec {
        start: loaded.start,
        goal: loaded.goal,
        noise,
        seed,
        urg_pty: a.urg_pty,
        urg_tcp: a.urg_tcp,
        gp9_pty: a.gp9_pty,
        base_socket: a.base_socket,
        base_ethercat: a.base_ethercat,
        duration_s: a.duration,
        progress: !a.quiet,
    };
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, stop.clone())
            .map_err(|e| CliError(format!("cannot handle signal {signal}: {e}")))?;
    }
    let wall = std::time::Instant::now();
    let r = serve(&loaded.world, &spec, &stop, &mut |endpoint| {
        println!("{endpoint}");
        let _ = std::io::stdout().flush();
    })
    .map_err(|e| CliError(e.to_string()))?;
    let round3 = |v: f64| (v * 1000.0).round() / 1000.0;
    let summary = serde_json::json!({
        "outcome": r.outcome.name(),
        "returned_to_start": false,
        "path_length_m": round3(r.path_length_m),
        "sim_time_s": round3(r.sim_time_s),
        "wall_time_s": round3(wall.elapsed().as_secs_f64()),
        // As in `run`: one navigation cycle per scan served.
        "cycles": r.scans,
        "scans": r.scans,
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
        "world": loaded.path.display().to_string(),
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
