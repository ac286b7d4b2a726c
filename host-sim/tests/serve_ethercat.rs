//! `rota-sim serve --base-ethercat IFACE` from the outside: the real `rota` program's EtherCAT
//! master (ethercrab over a raw socket, `--base ethercat:IFACE`) brings the emulated youBot
//! segment up over a veth pair, drives thesis-simple to its goal, and stops the wheels on
//! SIGTERM. The static (musl) `rota` is the one driven to the goal when its target is installed.
//!
//! Needs root (CAP_NET_ADMIN for the veth pair, CAP_NET_RAW for both raw sockets) and `ip`;
//! without them the veth tests print why they are skipped and pass. The refusals at the end run
//! anywhere.

mod common;

use common::{build_rota, cargo_build, scratch, wait_for, workspace, Served, SERVE};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

const MUSL: &str = "x86_64-unknown-linux-musl";
/// thesis-simple's goal, as tests/serve.rs drives it.
const GOAL: &str = "-2,3";

/// One bus at a time: two rota programs and two segments on a 2-core machine would only test
/// the scheduler (ethercrab's PDU timeout in rota is 10 ms).
static BUS: Mutex<()> = Mutex::new(());

/// A veth pair, deleted when dropped (deleting one end removes both).
struct Veth {
    /// The master's end (`rota --base ethercat:a`).
    a: String,
    /// The segment's end (`serve --base-ethercat b`).
    b: String,
}

impl Veth {
    /// Creates and brings up `rv{tag}{pid}a`/`...b`; None (with the reason printed) when the
    /// machine does not let us.
    fn create(tag: char) -> Option<Self> {
        let n = std::process::id() % 100_000;
        let (a, b) = (format!("rv{tag}{n}a"), format!("rv{tag}{n}b"));
        assert!(a.len() < 16, "IFNAMSIZ");
        let out = Command::new("ip")
            .args(["link", "add", &a, "type", "veth", "peer", "name", &b])
            .output();
        match out {
            Ok(o) if o.status.success() => {}
            Ok(o) => {
                eprintln!(
                    "skipped: cannot create a veth pair (needs root/CAP_NET_ADMIN): {}",
                    String::from_utf8_lossy(&o.stderr).trim()
                );
                return None;
            }
            Err(e) => {
                eprintln!("skipped: cannot create a veth pair (needs root/CAP_NET_ADMIN): ip: {e}");
                return None;
            }
        }
        let veth = Self { a, b };
        for end in [&veth.a, &veth.b] {
            // No IPv6 on the pair: no router solicitations or MLD reports (other ethertypes,
            // filtered anyway, but they wake both raw sockets).
            let _ = Command::new("sysctl")
                .args(["-q", "-w", &format!("net.ipv6.conf.{end}.disable_ipv6=1")])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status();
            let up = Command::new("ip")
                .args(["link", "set", end, "up"])
                .status()
                .expect("ip link set up");
            assert!(up.success(), "ip link set {end} up");
        }
        Some(veth)
    }
}

impl Drop for Veth {
    fn drop(&mut self) {
        let _ = Command::new("ip")
            .args(["link", "del", &self.a])
            .stderr(Stdio::null())
            .status();
    }
}

/// serve with the URG and GP9 on ptys in `dir` and the wheels as an EtherCAT segment on
/// `iface`.
fn start_served(dir: &Path, iface: &str) -> Served {
    let (urg, gp9) = (dir.join("urg"), dir.join("gp9"));
    let served = Served::start(
        &[
            "--urg-pty",
            urg.to_str().unwrap(),
            "--gp9-pty",
            gp9.to_str().unwrap(),
            "--base-ethercat",
            iface,
        ],
        3,
    );
    assert_eq!(
        served.lines[2],
        format!("base-ethercat {iface}"),
        "{:?}",
        served.lines
    );
    served
}

/// The static `rota` (release, musl), if that target is installed.
fn build_static_rota() -> Option<PathBuf> {
    let installed = Command::new("rustup")
        .args(["target", "list", "--installed"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .any(|l| l.trim() == MUSL)
        })
        .unwrap_or(false);
    if !installed {
        eprintln!(
            "note: target {MUSL} is not installed (rustup target add {MUSL}); driving the \
             dynamically linked rota instead of the static one"
        );
        return None;
    }
    cargo_build(&["--release", "-p", "rota", "--bin", "rota", "--target", MUSL]);
    // SERVE is <target dir>/<profile>/rota-sim.
    let target_dir = Path::new(SERVE).parent()?.parent()?;
    let bin = target_dir.join(MUSL).join("release").join("rota");
    assert!(bin.exists(), "{} not built", bin.display());
    Some(bin)
}

/// `rota` with its devices behind `dir` and the base on `iface`; stderr to `dir/rota.err`.
fn rota_cmd(rota: &Path, dir: &Path, iface: &str) -> Command {
    let err = std::fs::File::create(dir.join("rota.err")).unwrap();
    let mut c = Command::new(rota);
    c.arg("--urg")
        .arg(dir.join("urg"))
        .arg("--gp9")
        .arg(dir.join("gp9"))
        .arg("--base")
        .arg(format!("ethercat:{iface}"))
        .args(["--goal", GOAL])
        .stdout(Stdio::null())
        .stderr(err);
    c
}

/// The last lines rota wrote to stderr, for failure messages.
fn rota_log(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("rota.err")).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    let tail = lines[lines.len().saturating_sub(25)..].join("\n");
    if text.contains("Failed to receive frame") {
        // ethercrab 0.7.1's tx_rx_task returns on a reply whose frame it no longer waits for
        // (it came after the PDU timeout, 10 ms in rota): the bus is gone for good.
        format!(
            "{tail}\nhint: a reply came after rota's PDU timeout (a loaded host?) and ended \
             ethercrab's transport task; see serve's base_ethercat.realtime"
        )
    } else {
        tail
    }
}

/// Checks what the EtherCAT endpoint reported: frames both ways, none refused, the wheels
/// cycled and the start-up's TMCL went through the mailboxes.
fn check_bus(json: &serde_json::Value, iface: &str) {
    let e = &json["base_ethercat"];
    assert_eq!(e["iface"], iface, "{json}");
    eprintln!(
        "serve answered {} frames; its responder ran real-time: {}",
        e["frames"], e["realtime"]
    );
    let frames = e["frames"].as_u64().unwrap();
    assert!(frames > 1000, "{json}");
    assert_eq!(e["replies"].as_u64().unwrap(), frames, "{json}");
    assert_eq!(e["dropped"], 0, "{json}");
    assert_eq!(e["io_errors"], 0, "{json}");
    assert!(e["pd_cycles"].as_u64().unwrap() > 1000, "{json}");
    assert!(e["mailbox_requests"].as_u64().unwrap() >= 1, "{json}");
}

#[test]
fn static_rota_drives_thesis_simple_to_the_goal_over_a_veth_pair() {
    let _bus = BUS.lock().unwrap_or_else(|p| p.into_inner());
    let Some(veth) = Veth::create('R') else {
        return;
    };
    let rota = build_static_rota().unwrap_or_else(build_rota);
    eprintln!("driving {}", rota.display());
    let dir = scratch("serve-ecat", "reach");
    let served = start_served(&dir, &veth.b);
    let t0 = Instant::now();
    let mut child = rota_cmd(&rota, &dir, &veth.a).spawn().unwrap();
    let status = wait_for(&mut child, Duration::from_secs(300), || {
        format!(":\n{}", rota_log(&dir))
    });
    assert_eq!(
        status.code(),
        Some(0),
        "rota: {status:?}\n{}",
        rota_log(&dir)
    );
    eprintln!("reached in {:.1} s", t0.elapsed().as_secs_f64());
    // Let the wheels come to rest on the simulator's side.
    std::thread::sleep(Duration::from_secs(1));
    let json = served.stop();
    assert_eq!(json["outcome"], "reached", "{json}");
    assert_eq!(json["collisions"], 0, "{json}");
    assert!(json["final_error_m"].as_f64().unwrap() < 0.15, "{json}");
    assert!(json["path_length_m"].as_f64().unwrap() > 5.0, "{json}");
    check_bus(&json, &veth.b);
}

#[test]
fn rota_over_a_veth_pair_stops_the_wheels_on_sigterm_with_130() {
    let _bus = BUS.lock().unwrap_or_else(|p| p.into_inner());
    let Some(veth) = Veth::create('T') else {
        return;
    };
    let rota = build_rota();
    let dir = scratch("serve-ecat", "sigterm");
    let served = start_served(&dir, &veth.b);
    let mut child = rota_cmd(&rota, &dir, &veth.a)
        .arg("--quiet")
        .spawn()
        .unwrap();
    // Bring-up takes well under a second; by 4 s the robot is turning or driving.
    std::thread::sleep(Duration::from_secs(4));
    assert!(
        child.try_wait().unwrap().is_none(),
        "rota ended early:\n{}",
        rota_log(&dir)
    );
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    let status = wait_for(&mut child, Duration::from_secs(10), || {
        format!(":\n{}", rota_log(&dir))
    });
    assert_eq!(status.code(), Some(130), "{}", rota_log(&dir));
    // The motors ramp down at their acceleration limit (well under a second from top speed).
    std::thread::sleep(Duration::from_secs(1));
    let json = served.stop();
    assert_eq!(json["final_speed_m_s"], 0.0, "wheels stopped: {json}");
    assert_eq!(json["collisions"], 0, "{json}");
    // At 4 s it may still be turning on the spot to face the goal: the wheels moved it either way.
    let turned = json["final_pose"][2].as_f64().unwrap().abs() > 0.1;
    let drove = json["path_length_m"].as_f64().unwrap() > 0.0;
    assert!(turned || drove, "the wheels moved the robot: {json}");
    check_bus(&json, &veth.b);
}

#[test]
fn serve_refuses_a_missing_interface_and_a_missing_capability_clearly() {
    let out = Command::new(SERVE)
        .arg("serve")
        .arg("--world")
        .arg(workspace().join("worlds/thesis-simple.toml"))
        .args(["--base-ethercat", "rvnosuch0", "--duration", "1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no network interface `rvnosuch0`"), "{err}");
    assert!(out.stdout.is_empty(), "nothing announced: {out:?}");

    // Without CAP_NET_RAW (lo always exists): only testable where setpriv can drop it.
    let dropped = Command::new("setpriv")
        .args(["--inh-caps=-all", "--bounding-set=-net_raw", "--"])
        .arg(SERVE)
        .arg("serve")
        .arg("--world")
        .arg(workspace().join("worlds/thesis-simple.toml"))
        .args(["--base-ethercat", "lo", "--duration", "1"])
        .output();
    match dropped {
        Ok(out) if out.status.code() == Some(2) => {
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(err.contains("needs CAP_NET_RAW"), "{err}");
        }
        Ok(out) => eprintln!(
            "note: could not run serve without CAP_NET_RAW through setpriv ({:?}: {}); \
             that refusal is untested here",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ),
        Err(e) => eprintln!("note: no setpriv ({e}); the CAP_NET_RAW refusal is untested here"),
    }
}
