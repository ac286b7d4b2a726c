//! `rota`: the navigation controller as a Linux program, for the youBot's onboard PC (or a
//! simulator serving the same devices, `rota-sim serve`). `rota --help` lists every flag.
//!
//! The URG and the GP9 are serial ports (115200 baud, raw); `--base sim:PATH` is the Unix socket
//! of `rota-sim serve --base-socket PATH` (docs/base-socket.md); `--base ethercat:IFACE` is the
//! real bus (docs/ethercat.md).

use clap::Parser;
use log::LevelFilter;
use rota::config::Config;
use rota::ethercat::link::Transport;
use rota::ethercat::EthercatBase;
use rota::hostio::PortIo;
use rota::mission::{self, Fail, Io, Mission};
use rota::simbase::SimBaseLink;
use rota_firmware::controller::Goal;
use rota_firmware::drivers::gp9::GeoPoint;
use rota_firmware::geometry::Point2;
use rota_firmware::plan::PlannerKind;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

const EXIT_CODES: &str = "\
EXIT STATUS:
  0 reached; 3 impossible (back at the start); 5 near the goal (the given goal is out of reach,
  the robot stands at the reachable point nearest it within its uncertainty); 6 stuck (wedged at
  one spot through every escape); 4 stopped by a fault that lasted longer than fault_exit_s;
  130 interrupted by SIGINT/SIGTERM (wheels stopped first); 1 a device missing or silent at
  start-up; 2 bad arguments or configuration. Errors are one line on stderr.";

/// Rota's navigation controller for the youBot: drives to a goal through an unknown world with a
/// URG-04LX laser and a GP9 GPS/AHRS.
#[derive(Debug, Parser)]
#[command(version, after_help = EXIT_CODES)]
struct Cli {
    /// The URG-04LX's serial device (SCIP 2.0), e.g. /dev/ttyACM0.
    #[arg(long, value_name = "DEV", required_unless_present = "print_config")]
    urg: Option<String>,
    /// The GP9's serial device (binary packets), e.g. /dev/ttyUSB0.
    #[arg(long, value_name = "DEV", required_unless_present = "print_config")]
    gp9: Option<String>,
    /// Where the base is: `ethercat:IFACE` (the real youBot on a network interface) or
    /// `sim:PATH` (the Unix socket of `rota-sim serve --base-socket PATH`).
    #[arg(long, value_name = "ethercat:IFACE|sim:PATH", value_parser = parse_base,
          required_unless_present = "print_config")]
    base: Option<BaseArg>,
    /// The goal in the world frame, metres east and north of the GPS origin.
    #[arg(long, value_name = "X,Y", value_parser = parse_xy, conflicts_with = "goal_latlon",
          required_unless_present_any = ["goal_latlon", "print_config"], allow_hyphen_values = true)]
    goal: Option<Point2>,
    /// The goal as latitude and longitude, degrees.
    #[arg(long, value_name = "LAT,LON", value_parser = parse_latlon, allow_hyphen_values = true)]
    goal_latlon: Option<GeoPoint>,
    /// The planner: clearway (default) or thesis.
    #[arg(long, value_name = "NAME", value_parser = parse_planner, default_value = "clearway")]
    planner: PlannerKind,
    /// A TOML configuration file (README "Configuration"; `--print-config` shows every key).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Print the effective configuration (defaults and --config) as TOML and exit.
    #[arg(long)]
    print_config: bool,
    /// Only warnings and errors.
    #[arg(long, conflicts_with = "verbose")]
    quiet: bool,
    /// Also debug lines (device states on every phase change, slow cycles).
    #[arg(long)]
    verbose: bool,
}

/// Where the base is.
#[derive(Debug, Clone)]
enum BaseArg {
    EtherCat(String),
    Sim(PathBuf),
}

fn parse_base(v: &str) -> Result<BaseArg, String> {
    if let Some(iface) = v.strip_prefix("ethercat:").filter(|i| !i.is_empty()) {
        Ok(BaseArg::EtherCat(iface.to_string()))
    } else if let Some(path) = v.strip_prefix("sim:").filter(|p| !p.is_empty()) {
        Ok(BaseArg::Sim(PathBuf::from(path)))
    } else {
        Err(format!("takes ethercat:IFACE or sim:PATH, got `{v}`"))
    }
}

fn numbers<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let err = || format!("takes {N} comma-separated numbers, got `{s}`");
    if parts.len() != N {
        return Err(err());
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p.trim().parse::<f64>().map_err(|_| err())?;
        if !o.is_finite() {
            return Err(err());
        }
    }
    Ok(out)
}

/// The largest goal coordinate taken, metres (the GPS frame is local).
const MAX_GOAL_M: f64 = 100_000.0;

fn parse_xy(s: &str) -> Result<Point2, String> {
    let [x, y] = numbers::<2>(s)?;
    if x.abs() > MAX_GOAL_M || y.abs() > MAX_GOAL_M {
        return Err(format!("coordinates within ±{MAX_GOAL_M} m, got `{s}`"));
    }
    Ok(Point2::new(x as f32, y as f32))
}

fn parse_latlon(s: &str) -> Result<GeoPoint, String> {
    let [lat_deg, lon_deg] = numbers::<2>(s)?;
    if lat_deg.abs() > 90.0 || lon_deg.abs() > 180.0 {
        return Err("latitude within ±90, longitude within ±180".into());
    }
    Ok(GeoPoint { lat_deg, lon_deg })
}

fn parse_planner(s: &str) -> Result<PlannerKind, String> {
    PlannerKind::from_name(s).ok_or_else(|| format!("unknown planner `{s}` (clearway, thesis)"))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let level = if cli.quiet {
        LevelFilter::Warn
    } else if cli.verbose {
        LevelFilter::Debug
    } else {
        LevelFilter::Info
    };
    rota::logger::init(level);
    match start(cli) {
        Ok(code) => ExitCode::from(code),
        Err(Fail(code, msg)) => {
            eprintln!("rota: {msg}");
            ExitCode::from(code)
        }
    }
}

fn start(cli: Cli) -> Result<u8, Fail> {
    let config = match &cli.config {
        Some(path) => Config::load(path).map_err(|e| Fail(2, e.to_string()))?,
        None => Config::default(),
    };
    if cli.print_config {
        print!("{}", config.to_toml());
        return Ok(0);
    }
    let missing = |what: &str| Fail(2, format!("{what} is required"));
    let urg = cli.urg.ok_or_else(|| missing("--urg DEV"))?;
    let gp9 = cli.gp9.ok_or_else(|| missing("--gp9 DEV"))?;
    let base = cli
        .base
        .ok_or_else(|| missing("--base ethercat:IFACE|sim:PATH"))?;
    let goal = match (cli.goal, cli.goal_latlon) {
        (Some(p), _) => Goal::Metres(p),
        (None, Some(g)) => Goal::LatLon(g),
        (None, None) => return Err(missing("--goal X,Y or --goal-latlon LAT,LON")),
    };
    let m = Mission {
        urg_name: urg.clone(),
        gp9_name: gp9.clone(),
        goal,
        planner: cli.planner,
    };
    let stop = stop_flag()?;
    match base {
        BaseArg::EtherCat(iface) => {
            log::warn!(
                "bringing up the youBot base on {iface}: the wheels turn during initialisation \
                 (commutation) unless they already ran; lift the robot the first time"
            );
            // The bus first: a missing capability or interface is the likeliest set-up error.
            let base = EthercatBase::start(Transport::Interface(iface), &config.ethercat)
                .map_err(|e| Fail(1, e.to_string()))?;
            let urg_port = open_serial("URG", &urg, config.urg_baud)?;
            let gp9_port = open_serial("GP9", &gp9, config.gp9_baud)?;
            on_big_stack(move || {
                let mut io = Io {
                    urg: urg_port,
                    gp9: gp9_port,
                    base,
                };
                mission::run(&m, &config, &mut io, &stop)
            })
        }
        BaseArg::Sim(path) => {
            let urg_port = open_serial("URG", &urg, config.urg_baud)?;
            let gp9_port = open_serial("GP9", &gp9, config.gp9_baud)?;
            let base = SimBaseLink::connect(path.clone()).map_err(|e| {
                Fail(
                    1,
                    format!("cannot connect to the base socket {}: {e}", path.display()),
                )
            })?;
            on_big_stack(move || {
                let mut io = Io {
                    urg: urg_port,
                    gp9: gp9_port,
                    base,
                };
                mission::run(&m, &config, &mut io, &stop)
            })
        }
    }
}

/// A flag SIGINT and SIGTERM set; the loop stops the wheels and exits 130 when it sees it.
fn stop_flag() -> Result<Arc<AtomicBool>, Fail> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, stop.clone())
            .map_err(|e| Fail(1, format!("cannot handle signal {signal}: {e}")))?;
    }
    Ok(stop)
}

/// Runs `f` on a thread with a stack large enough for the maps' and planners' constructors'
/// temporaries (they are megabytes; the values themselves live in Boxes).
fn on_big_stack<F>(f: F) -> Result<u8, Fail>
where
    F: FnOnce() -> Result<u8, Fail> + Send + 'static,
{
    std::thread::Builder::new()
        .name("rota".into())
        .stack_size(256 << 20)
        .spawn(f)
        .map_err(|e| Fail(1, format!("cannot start the control thread: {e}")))?
        .join()
        .unwrap_or_else(|e| std::panic::resume_unwind(e))
}

fn open_serial(what: &str, dev: &str, baud: u32) -> Result<PortIo<serialport::TTYPort>, Fail> {
    use serialport::SerialPort;
    let mut port = serialport::new(dev, baud)
        .timeout(Duration::ZERO)
        .open_native()
        .map_err(|e| Fail(1, format!("cannot open the {what} on {dev}: {e}")))?;
    // Leave the port openable by others (a restarted rota, a diagnostic tool).
    let _ = port.set_exclusive(false);
    let _ = port.clear(serialport::ClearBuffer::All);
    Ok(PortIo::new(port))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }

    fn parse(args: &[&str]) -> Result<Cli, clap::Error> {
        Cli::try_parse_from(std::iter::once("rota").chain(args.iter().copied()))
    }

    #[test]
    fn a_full_command_line_parses_and_bad_values_are_usage_errors() {
        let base = ["--urg", "/dev/a", "--gp9", "/dev/b", "--base", "sim:/x"];
        let ok = parse(&[&base[..], &["--goal", "-1.5,2"]].concat()).unwrap();
        assert_eq!(ok.goal, Some(Point2::new(-1.5, 2.0)));
        for bad in [
            &["--goal", "1,2,3"][..],
            &["--goal", "nan,1"],
            &["--goal", "1e9,0"],
            &["--goal-latlon", "91,0"],
            &["--goal", "1,2", "--goal-latlon", "1,2"],
            &["--goal", "1,2", "--planner", "astar"],
            &["--goal", "1,2", "--goal", "3,4"],
            &[],
        ] {
            let e = parse(&[&base[..], bad].concat()).err();
            assert_eq!(e.map(|e| e.exit_code()), Some(2), "{bad:?} was taken");
        }
        let e = parse(&[
            "--urg", "a", "--gp9", "b", "--base", "usb:x", "--goal", "1,2",
        ])
        .err();
        assert_eq!(e.map(|e| e.exit_code()), Some(2));
        assert!(parse(&["--print-config"]).is_ok());
    }
}
