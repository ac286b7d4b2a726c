//! `rota`: the navigation controller as a Linux program, for the youBot's onboard PC (or a
//! simulator serving the same devices, `rota-sim serve`).
//!
//! ```text
//! rota --urg DEV --gp9 DEV --base ethercat:IFACE|sim:PATH (--goal X,Y | --goal-latlon LAT,LON)
//!      [--planner clearway|thesis] [--config FILE] [--quiet|--verbose]
//! ```
//!
//! The URG and the GP9 are serial ports (115200 baud, raw); `--base sim:PATH` is the Unix socket
//! of `rota-sim serve --base-socket PATH` (docs/base-socket.md). `--base ethercat:IFACE` is the
//! real bus: that backend (ethercrab) is not built yet, and `rota` says so and exits 2.
//!
//! A monotonic clock feeds `Controller::poll` every cycle (5 ms by default). Exit status
//! (interfaces.md): 0 reached; 3 impossible and back at the start; 5 near the goal (the given goal is out
//! of reach, the robot stands at the reachable point nearest it within its uncertainty); 6 stuck
//! (wedged at one spot through every escape); 4 stopped by a fault that
//! lasted longer than `fault_exit_s` (10 s); 130 on SIGINT/SIGTERM (wheels stopped first); 1 when
//! a device is missing or silent at start-up; 2 for bad arguments. Errors are one line on stderr.
//!
//! `--config FILE`: `key = value` lines (`#` comments): `grid_centre = X,Y` and `grid_cell_m`
//! (the map's centre and cell size, metres; default the thesis's 1 cm map around the origin),
//! `cycle_ms`, `fault_exit_s`, `start_timeout_s`, `max_speed_m_s`, `urg_baud`, `gp9_baud`.

#[path = "rota/hostio.rs"]
mod hostio;
#[path = "rota/simbase.rs"]
mod simbase;

use hostio::PortIo;
use rota_firmware::controller::{Controller, ControllerConfig, FaultReason, Goal, Maps, Phase};
use rota_firmware::drivers::base::{BaseLink, BaseState, WHEELS};
use rota_firmware::drivers::gp9::GeoPoint;
use rota_firmware::geometry::Point2;
use rota_firmware::map::{ClearanceGrid, GridGeometry, OccupancyGrid};
use rota_firmware::nav::NavMode;
use rota_firmware::plan::clearway::{ClearwayConfig, ClearwayPlanner};
use rota_firmware::plan::thesis::{ThesisConfig, ThesisPlanner};
use rota_firmware::plan::{Planner, PlannerKind};
use rota_firmware::time::Instant;
use rota_protocol::youbot::{ControllerMode, WheelCommandRepr};
use simbase::SimBaseLink;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

const USAGE: &str = "\
rota — Rota's navigation controller for the youBot

USAGE:
  rota --urg DEV --gp9 DEV --base ethercat:IFACE|sim:PATH (--goal X,Y | --goal-latlon LAT,LON)
       [--planner clearway|thesis] [--config FILE] [--quiet|--verbose]

EXIT STATUS:
  0 reached, 3 impossible (back at the start), 4 stopped by a lasting fault,
  130 interrupted, 1 missing or silent device, 2 bad arguments
";

/// A one-line start-up error and its exit status.
struct Fail(u8, String);

fn bad(msg: impl Into<String>) -> Fail {
    Fail(2, msg.into())
}

/// Where the base is.
enum BaseArg {
    EtherCat(String),
    Sim(PathBuf),
}

/// Everything the command line and the config file set.
struct Options {
    urg: String,
    gp9: String,
    base: BaseArg,
    goal: Goal,
    planner: PlannerKind,
    quiet: bool,
    verbose: bool,
    grid: GridGeometry,
    cycle: Duration,
    fault_exit: Duration,
    start_timeout: Duration,
    max_speed_m_s: Option<f32>,
    urg_baud: u32,
    gp9_baud: u32,
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.is_empty() || args.iter().any(|a| a == "-h" || a == "--help") {
        print!("{USAGE}");
        return if args.is_empty() {
            ExitCode::from(2)
        } else {
            ExitCode::SUCCESS
        };
    }
    match parse(&args).and_then(run) {
        Ok(code) => ExitCode::from(code),
        Err(Fail(code, msg)) => {
            eprintln!("rota: {msg}");
            ExitCode::from(code)
        }
    }
}

fn numbers<const N: usize>(name: &str, s: &str) -> Result<[f64; N], Fail> {
    let parts: Vec<&str> = s.split(',').collect();
    let err = || {
        bad(format!(
            "{name} takes {N} comma-separated numbers, got `{s}`"
        ))
    };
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

fn positive(name: &str, s: &str) -> Result<f64, Fail> {
    s.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite() && *v > 0.0)
        .ok_or_else(|| bad(format!("{name} takes a positive number, got `{s}`")))
}

fn parse(args: &[String]) -> Result<Options, Fail> {
    let mut urg = None;
    let mut gp9 = None;
    let mut base = None;
    let mut goal = None;
    let mut planner = PlannerKind::default();
    let mut config = None;
    let mut quiet = false;
    let mut verbose = false;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "--quiet" {
            quiet = true;
            continue;
        }
        if a == "--verbose" {
            verbose = true;
            continue;
        }
        let mut value = || {
            it.next()
                .cloned()
                .ok_or_else(|| bad(format!("{a} needs a value")))
        };
        match a.as_str() {
            "--urg" => urg = Some(value()?),
            "--gp9" => gp9 = Some(value()?),
            "--base" => {
                let v = value()?;
                base = Some(if let Some(iface) = v.strip_prefix("ethercat:") {
                    BaseArg::EtherCat(iface.to_string())
                } else if let Some(path) = v.strip_prefix("sim:") {
                    BaseArg::Sim(PathBuf::from(path))
                } else {
                    return Err(bad(format!(
                        "--base takes ethercat:IFACE or sim:PATH, got `{v}`"
                    )));
                });
            }
            "--goal" => {
                let [x, y] = numbers::<2>("--goal", &value()?)?;
                goal = Some(Goal::Metres(Point2::new(x as f32, y as f32)));
            }
            "--goal-latlon" => {
                let [lat_deg, lon_deg] = numbers::<2>("--goal-latlon", &value()?)?;
                if lat_deg.abs() > 90.0 || lon_deg.abs() > 180.0 {
                    return Err(bad("--goal-latlon: latitude within ±90, longitude ±180"));
                }
                goal = Some(Goal::LatLon(GeoPoint { lat_deg, lon_deg }));
            }
            "--planner" => {
                let v = value()?;
                planner = PlannerKind::from_name(&v)
                    .ok_or_else(|| bad(format!("unknown planner `{v}` (clearway, thesis)")))?;
            }
            "--config" => config = Some(value()?),
            other => return Err(bad(format!("unknown argument `{other}` (try --help)"))),
        }
    }
    let mut o = Options {
        urg: urg.ok_or_else(|| bad("--urg DEV is required"))?,
        gp9: gp9.ok_or_else(|| bad("--gp9 DEV is required"))?,
        base: base.ok_or_else(|| bad("--base ethercat:IFACE|sim:PATH is required"))?,
        goal: goal.ok_or_else(|| bad("--goal X,Y or --goal-latlon LAT,LON is required"))?,
        planner,
        quiet,
        verbose: verbose && !quiet,
        grid: GridGeometry::default(),
        cycle: Duration::from_millis(5),
        fault_exit: Duration::from_secs(10),
        start_timeout: Duration::from_secs(15),
        max_speed_m_s: None,
        urg_baud: 115_200,
        gp9_baud: 115_200,
    };
    if let Some(path) = config {
        let text = read_config(&path)?;
        apply_config(&mut o, &text).map_err(|Fail(c, m)| Fail(c, format!("{path}: {m}")))?;
    }
    Ok(o)
}

/// Longest duration a setting may give, seconds (a day).
const MAX_SETTING_S: f64 = 86_400.0;
/// Largest configuration file read, bytes.
const MAX_CONFIG_BYTES: u64 = 64 * 1024;

/// Reads a configuration file: a regular file of at most [`MAX_CONFIG_BYTES`] (not a device or a
/// FIFO, which could be endless or never answer).
fn read_config(path: &str) -> Result<String, Fail> {
    let meta = std::fs::metadata(path).map_err(|e| bad(format!("{path}: {e}")))?;
    if !meta.is_file() {
        return Err(bad(format!("{path}: not a regular file")));
    }
    if meta.len() > MAX_CONFIG_BYTES {
        return Err(bad(format!(
            "{path}: {} bytes, more than the {MAX_CONFIG_BYTES} a configuration may have",
            meta.len()
        )));
    }
    std::fs::read_to_string(path).map_err(|e| bad(format!("{path}: {e}")))
}

fn apply_config(o: &mut Options, text: &str) -> Result<(), Fail> {
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            return Err(bad(format!("line {}: expected `key = value`", n + 1)));
        };
        let (key, value) = (key.trim(), value.trim().trim_matches(['[', ']', '"']));
        // Every number is range-checked: a duration of 1e300 s is a typo, not a setting (and
        // would not fit a Duration).
        let within = |v: &str, max: f64, unit: &str| {
            positive(key, v).and_then(|x| {
                if x <= max {
                    Ok(x)
                } else {
                    Err(bad(format!(
                        "{key} must be at most {max} {unit}, got `{v}`"
                    )))
                }
            })
        };
        let secs = |v: &str| within(v, MAX_SETTING_S, "s").map(Duration::from_secs_f64);
        let baud = |v: &str| {
            v.parse::<u32>()
                .ok()
                .filter(|b| *b > 0)
                .ok_or_else(|| bad(format!("{key} takes a baud rate, got `{v}`")))
        };
        match key {
            "grid_centre" => {
                let [x, y] = numbers::<2>(key, value)?;
                o.grid.centre = Point2::new(x as f32, y as f32);
            }
            "grid_cell_m" => o.grid.resolution_m = within(value, 1.0, "m")? as f32,
            "cycle_ms" => o.cycle = Duration::from_secs_f64(within(value, 1000.0, "ms")? / 1000.0),
            "fault_exit_s" => o.fault_exit = secs(value)?,
            "start_timeout_s" => o.start_timeout = secs(value)?,
            "max_speed_m_s" => o.max_speed_m_s = Some(within(value, 0.8, "m/s")? as f32),
            "urg_baud" => o.urg_baud = baud(value)?,
            "gp9_baud" => o.gp9_baud = baud(value)?,
            other => return Err(bad(format!("line {}: unknown key `{other}`", n + 1))),
        }
    }
    Ok(())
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

fn run(o: Options) -> Result<u8, Fail> {
    let path = match &o.base {
        BaseArg::EtherCat(iface) => {
            return Err(bad(format!(
                "--base ethercat:{iface}: the EtherCAT backend is not built yet (ethercrab \
                 integration is future work); use --base sim:PATH with rota-sim serve"
            )))
        }
        BaseArg::Sim(p) => p.clone(),
    };
    let urg = open_serial("URG", &o.urg, o.urg_baud)?;
    let gp9 = open_serial("GP9", &o.gp9, o.gp9_baud)?;
    let base = SimBaseLink::connect(path.clone()).map_err(|e| {
        Fail(
            1,
            format!("cannot connect to the base socket {}: {e}", path.display()),
        )
    })?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, stop.clone())
            .map_err(|e| Fail(1, format!("cannot handle signal {signal}: {e}")))?;
    }
    // The maps and planner are megabytes: build them in Boxes, on a thread with a stack large
    // enough for their constructors' temporaries.
    std::thread::Builder::new()
        .name("rota".into())
        .stack_size(256 << 20)
        .spawn(move || {
            let mut io = Io { urg, gp9, base };
            mission(&o, &mut io, &stop)
        })
        .map_err(|e| Fail(1, format!("cannot start the control thread: {e}")))?
        .join()
        .unwrap_or_else(|e| std::panic::resume_unwind(e))
}

struct Io {
    urg: PortIo<serialport::TTYPort>,
    gp9: PortIo<serialport::TTYPort>,
    base: SimBaseLink,
}

fn mission(o: &Options, io: &mut Io, stop: &AtomicBool) -> Result<u8, Fail> {
    let mut maps = Box::new(Maps {
        grid: OccupancyGrid::new(o.grid),
        clearance: ClearanceGrid::new(),
    });
    maps.reset(o.grid);
    match o.planner {
        PlannerKind::Clearway => {
            let mut p = Box::new(ClearwayPlanner::new(ClearwayConfig::default()));
            drive(o, io, stop, &mut maps, &mut *p, NavMode::Omni)
        }
        PlannerKind::Thesis => {
            let mut p = Box::new(ThesisPlanner::new(ThesisConfig::default()));
            drive(o, io, stop, &mut maps, &mut *p, NavMode::Thesis)
        }
    }
}

fn drive<P: Planner>(
    o: &Options,
    io: &mut Io,
    stop: &AtomicBool,
    maps: &mut Maps,
    planner: &mut P,
    nav_mode: NavMode,
) -> Result<u8, Fail> {
    let mut config = ControllerConfig {
        nav_mode,
        ..Default::default()
    };
    if let Some(v) = o.max_speed_m_s {
        config.nav.max_speed_m_s = v;
    }
    let mut controller = Controller::new(config, maps, planner, o.goal);
    let clock = std::time::Instant::now();
    let mut fault_since: Option<std::time::Instant> = None;
    let mut last_phase = None;
    let mut next = clock;
    let log = |msg: String| {
        if !o.quiet {
            eprintln!("rota: {msg}");
        }
    };
    let code = loop {
        if stop.load(Ordering::Relaxed) {
            log("interrupted".into());
            break 130;
        }
        let now = Instant::from_micros(clock.elapsed().as_micros() as u64);
        let t0 = std::time::Instant::now();
        let report = controller.poll(now, &mut io.urg, &mut io.gp9, &mut io.base);
        if o.verbose && t0.elapsed() > Duration::from_millis(30) {
            log(format!(
                "slow cycle: {} ms (scan processed: {})",
                t0.elapsed().as_millis(),
                report.scan_processed
            ));
        }
        // Output leaves now, not when a driver happens to flush; a failing port shows up in
        // the drivers' own fault handling on the next read.
        let _ = io.urg.pump();
        let _ = io.gp9.pump();
        if last_phase != Some(report.phase) {
            last_phase = Some(report.phase);
            let at = report
                .pose
                .map(|p| format!(" at ({:.2}, {:.2})", p.position.x, p.position.y))
                .unwrap_or_default();
            log(format!(
                "{:.2} s: {:?}{at}",
                clock.elapsed().as_secs_f64(),
                report.phase
            ));
            if o.verbose {
                log(format!(
                    "urg {:?} {:?}; gp9 {:?} {:?}; base {:?}",
                    controller.urg().state(),
                    controller.urg().faults(),
                    controller.gp9().state(),
                    controller.gp9().faults(),
                    controller.base().state()
                ));
            }
        }
        match report.phase {
            Phase::Arrived => break 0,
            Phase::BackAtStart => break 3,
            Phase::NearGoal => break 5,
            Phase::Stuck => break 6,
            Phase::Starting => {
                if let BaseState::Fault(f) = controller.base().state() {
                    if !f.is_transient() {
                        stop_wheels(&mut io.base);
                        return Err(Fail(1, format!("base on the socket: {f:?}")));
                    }
                }
                if clock.elapsed() > o.start_timeout {
                    stop_wheels(&mut io.base);
                    return Err(Fail(1, silent_device(o, &controller, now)));
                }
            }
            Phase::Fault(reason) => {
                let since = *fault_since.get_or_insert_with(std::time::Instant::now);
                if since.elapsed() > o.fault_exit {
                    let what = match reason {
                        FaultReason::NoScan => format!("no laser scan from {}", o.urg),
                        FaultReason::StalePose => format!("no usable GP9 fix from {}", o.gp9),
                        FaultReason::Odometry => {
                            "no usable wheel odometry from the base".to_string()
                        }
                        FaultReason::Base => {
                            format!("base fault {:?}", controller.base().state())
                        }
                    };
                    eprintln!(
                        "rota: stopped: {what} for more than {:.0} s",
                        o.fault_exit.as_secs_f64()
                    );
                    break 4;
                }
            }
            _ => {}
        }
        if !matches!(report.phase, Phase::Fault(_)) {
            fault_since = None;
        }
        next += o.cycle;
        match next.checked_duration_since(std::time::Instant::now()) {
            Some(wait) => std::thread::sleep(wait),
            // Behind (a long planning step): do not try to catch up with a burst of cycles.
            None => next = std::time::Instant::now(),
        }
    };
    stop_wheels(&mut io.base);
    Ok(code)
}

/// Says which device kept the controller from starting.
fn silent_device<P: Planner>(o: &Options, c: &Controller<'_, P>, now: Instant) -> String {
    if c.scans() == 0 {
        format!(
            "no scan from the URG on {} (is it connected and on?)",
            o.urg
        )
    } else if c.gp9().fix(now).is_none() {
        format!(
            "no position from the GP9 on {} (silent, or no GPS lock)",
            o.gp9
        )
    } else if c.gp9().home().is_none() && matches!(o.goal, Goal::LatLon(_)) {
        format!("the GP9 on {} did not report its home position", o.gp9)
    } else {
        format!("the base did not become ready: {:?}", c.base().state())
    }
}

/// Velocity 0 on every wheel for a few cycles, so the controllers hold still (youbot.md §1.3)
/// before the link goes quiet and their own timeout takes over.
fn stop_wheels<B: BaseLink>(base: &mut B) {
    let zero = WheelCommandRepr {
        setpoint: 0,
        mode: ControllerMode::Velocity,
    }
    .to_bytes();
    let commands = [zero; WHEELS];
    let mut statuses = [[0u8; rota_firmware::drivers::base::STATUS_LEN]; WHEELS];
    for _ in 0..5 {
        let _ = base.exchange(&commands, &mut statuses);
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options() -> Options {
        let args: Vec<String> = [
            "--urg",
            "/dev/null",
            "--gp9",
            "/dev/null",
            "--base",
            "sim:/x",
        ]
        .iter()
        .chain(["--goal", "1,2"].iter())
        .map(|s| s.to_string())
        .collect();
        parse(&args).unwrap_or_else(|Fail(_, m)| panic!("{m}"))
    }

    #[test]
    fn absurd_settings_are_refused_not_panicked_on() {
        for bad_line in [
            "fault_exit_s = 1e300",
            "cycle_ms = 1e300",
            "start_timeout_s = 1e20",
            "grid_cell_m = 1e9",
            "max_speed_m_s = 5",
            "fault_exit_s = inf",
            "cycle_ms = -1",
        ] {
            let mut o = options();
            let r = apply_config(&mut o, bad_line);
            assert!(r.is_err(), "{bad_line} was taken");
        }
        let mut o = options();
        apply_config(&mut o, "fault_exit_s = 3\ncycle_ms = 10")
            .unwrap_or_else(|Fail(_, m)| panic!("{m}"));
        assert_eq!(o.fault_exit, Duration::from_secs(3));
        assert_eq!(o.cycle, Duration::from_millis(10));
    }

    #[test]
    fn only_a_small_regular_file_is_read_as_configuration() {
        assert!(read_config("/dev/zero").is_err());
        assert!(read_config("/").is_err());
        let dir = std::env::temp_dir().join(format!("rota-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let big = dir.join("big.conf");
        std::fs::write(&big, vec![b'#'; 100_000]).unwrap();
        assert!(read_config(big.to_str().unwrap()).is_err());
        let ok = dir.join("ok.conf");
        std::fs::write(&ok, "cycle_ms = 5\n").unwrap();
        assert_eq!(
            read_config(ok.to_str().unwrap()).ok().as_deref(),
            Some("cycle_ms = 5\n")
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
