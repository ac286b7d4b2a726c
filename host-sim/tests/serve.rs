//! `rota-sim serve` from the outside, as other programs see it: SCIP on a pty within the
//! 140 ms handshake budget, the URG over TCP against the world's geometry, a clean SIGTERM, and
//! the `rota` program driving the served robot to the goal of worlds/thesis-simple.toml in real
//! time. Protocol bytes are re-declared here from docs/scip.md, not imported.

mod common;

use common::{build_rota, scratch, wait_for, Served};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// SCIP 2.0 sum: the low 6 bits of the byte sum, plus 0x30 (docs/scip.md §1).
fn sum(bytes: &[u8]) -> u8 {
    (bytes.iter().map(|&b| u32::from(b)).sum::<u32>() & 0x3F) as u8 + 0x30
}

/// Reads until the reply's closing empty line ("\n\n"); panics after `limit`.
fn read_reply<R: Read>(r: &mut R, limit: Duration) -> (Vec<u8>, Duration) {
    let t0 = Instant::now();
    let mut out = Vec::new();
    let mut b = [0u8; 512];
    while !out.ends_with(b"\n\n") {
        assert!(
            t0.elapsed() < limit,
            "no complete reply within {limit:?}: {:?}",
            String::from_utf8_lossy(&out)
        );
        match r.read(&mut b) {
            Ok(n) => out.extend_from_slice(&b[..n]),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock
                ) => {}
            Err(e) => panic!("read: {e}"),
        }
    }
    (out, t0.elapsed())
}

fn open_pty(link: &str) -> serialport::TTYPort {
    serialport::new(link, 115_200)
        .timeout(Duration::from_millis(5))
        .open_native()
        .unwrap_or_else(|e| panic!("open {link}: {e}"))
}

#[test]
fn pty_answers_qt_pp_vv_well_within_140_ms_and_serve_cleans_up() {
    let dir = scratch("serve", "pty");
    let link = dir.join("urg");
    let served = Served::start(&["--urg-pty", link.to_str().unwrap()], 1);
    assert!(served.line("urg-pty").contains("/dev/pts/"));
    let target = std::fs::read_link(&link).expect("the link points at the pty");
    assert!(target.to_str().unwrap().starts_with("/dev/pts/"));
    let mut port = open_pty(link.to_str().unwrap());
    for (request, lines) in [("QT", 1usize), ("PP", 8), ("VV", 5), ("PP", 8)] {
        port.write_all(format!("{request}\n").as_bytes()).unwrap();
        let (reply, took) = read_reply(&mut port, Duration::from_secs(2));
        assert!(took < Duration::from_millis(140), "{request} took {took:?}");
        let text = String::from_utf8(reply).unwrap();
        let expected_head = format!("{request}\n00P\n");
        assert!(text.starts_with(&expected_head), "{request}: {text:?}");
        let body: Vec<&str> = text[expected_head.len()..]
            .trim_end_matches('\n')
            .split('\n')
            .filter(|l| !l.is_empty())
            .collect();
        if request == "QT" {
            assert!(body.is_empty(), "QT carries no data: {text:?}");
            continue;
        }
        assert_eq!(body.len(), lines, "{request} info lines: {text:?}");
        for l in &body {
            // NAME:value;S with the sum over everything before the `;` (docs/scip.md §7).
            let (data, s) = l.split_at(l.len() - 1);
            let data = data.strip_suffix(';').expect("info line ends in ;sum");
            assert_eq!(sum(data.as_bytes()), s.as_bytes()[0], "sum of {l:?}");
        }
        if request == "PP" {
            assert!(text.contains("AMIN:44;"), "{text:?}");
            assert!(text.contains("AMAX:725;"), "{text:?}");
            assert!(text.contains("AFRT:384;"), "{text:?}");
        }
    }
    let json = served.stop();
    assert_eq!(json["outcome"], "running", "{json}");
    assert_eq!(json["collisions"], 0);
    assert!(
        std::fs::symlink_metadata(&link).is_err(),
        "the link is removed on exit"
    );
}

/// Decodes the 3-character values of a GD/MD data block (docs/scip.md §1: 64 data bytes + sum per
/// line), checking each line's sum.
fn decode_ranges(block: &[&str]) -> Vec<u32> {
    let mut joined = Vec::new();
    for l in block {
        let (data, s) = l.as_bytes().split_at(l.len() - 1);
        assert_eq!(sum(data), s[0], "data line sum: {l:?}");
        joined.extend_from_slice(data);
    }
    assert_eq!(joined.len() % 3, 0);
    joined
        .chunks(3)
        .map(|c| c.iter().fold(0u32, |v, &b| (v << 6) | u32::from(b - 0x30)))
        .collect()
}

#[test]
fn tcp_urg_scans_match_the_world() {
    let served = Served::start(&["--urg-tcp", "127.0.0.1:0"], 1);
    let addr = served
        .line("urg-tcp")
        .split_whitespace()
        .nth(1)
        .unwrap()
        .to_string();
    assert!(addr.starts_with("127.0.0.1:"));
    let mut s = TcpStream::connect(&addr).unwrap();
    s.set_read_timeout(Some(Duration::from_millis(20))).unwrap();

    // GD with the laser off: status 10 (docs/scip.md §7).
    s.write_all(b"GD0044072501\n").unwrap();
    let (r, _) = read_reply(&mut s, Duration::from_secs(2));
    assert!(
        r.starts_with(b"GD0044072501\n10"),
        "{:?}",
        String::from_utf8_lossy(&r)
    );
    s.write_all(b"BM\n").unwrap();
    let (r, _) = read_reply(&mut s, Duration::from_secs(2));
    assert_eq!(r, b"BM\n00P\n\n");
    s.write_all(b"BM\n").unwrap();
    let (r, _) = read_reply(&mut s, Duration::from_secs(2));
    assert_eq!(r, format!("BM\n02{}\n\n", sum(b"02") as char).as_bytes());

    s.write_all(b"GD0044072501\n").unwrap();
    let (r, _) = read_reply(&mut s, Duration::from_secs(2));
    assert_eq!(
        r.len(),
        2134,
        "GD0044072501 is 2134 bytes (docs/scip.md §7)"
    );
    let text = String::from_utf8(r).unwrap();
    let lines: Vec<&str> = text.trim_end_matches('\n').split('\n').collect();
    assert_eq!(lines[0], "GD0044072501");
    assert_eq!(lines[1], "00P");
    let ranges = decode_ranges(&lines[3..]);
    assert_eq!(ranges.len(), 725 - 44 + 1);
    // The robot starts at (3.5, 2.0) facing east; the scanner sits 0.3005 m ahead of the
    // centre (docs/interfaces.md), so straight ahead (step 384) the world's east bound x = 5 is
    // 1.1995 m away; 90° to the left (step 640) the north bound y = 5 is 3 m away.
    let ahead = ranges[384 - 44];
    assert!((ahead as i64 - 1200).abs() <= 5, "ahead: {ahead} mm");
    let left = ranges[640 - 44];
    assert!((left as i64 - 3000).abs() <= 5, "left: {left} mm");

    // A second client gets its own sensor: its laser is off.
    let mut t = TcpStream::connect(&addr).unwrap();
    t.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
    t.write_all(b"GD0044072501\n").unwrap();
    let (r, _) = read_reply(&mut t, Duration::from_secs(2));
    assert!(r.starts_with(b"GD0044072501\n10"));
    let json = served.stop();
    assert_eq!(json["outcome"], "running");
    assert!(json["cycles"].as_u64().unwrap() >= 1, "{json}");
}

fn full_serve(dir: &Path) -> Served {
    Served::start(
        &[
            "--urg-pty",
            dir.join("urg").to_str().unwrap(),
            "--gp9-pty",
            dir.join("gp9").to_str().unwrap(),
            "--base-socket",
            dir.join("base").to_str().unwrap(),
        ],
        3,
    )
}

fn rota_cmd(rota: &Path, dir: &Path) -> Command {
    let mut c = Command::new(rota);
    c.arg("--urg")
        .arg(dir.join("urg"))
        .arg("--gp9")
        .arg(dir.join("gp9"))
        .arg("--base")
        .arg(format!("sim:{}", dir.join("base").display()));
    c
}

#[test]
fn rota_drives_the_served_robot_to_the_goal_in_real_time() {
    let rota = build_rota();
    let dir = scratch("serve", "mission");
    let served = full_serve(&dir);
    // thesis-simple's goal is (-2, 3).
    let mut child = rota_cmd(&rota, &dir)
        .args(["--goal", "-2,3"])
        .spawn()
        .unwrap();
    let status = wait_for(&mut child, Duration::from_secs(300), String::new);
    assert_eq!(status.code(), Some(0), "rota: {status:?}");
    // Let the wheels come to rest on the simulator's side.
    std::thread::sleep(Duration::from_secs(1));
    let json = served.stop();
    assert_eq!(json["outcome"], "reached", "{json}");
    assert_eq!(json["collisions"], 0, "{json}");
    assert!(json["final_error_m"].as_f64().unwrap() < 0.15, "{json}");
    assert!(json["path_length_m"].as_f64().unwrap() > 5.0, "{json}");
}

#[test]
fn rota_stops_on_sigterm_with_130_and_refuses_what_it_cannot_do() {
    let rota = build_rota();
    let dir = scratch("serve", "signals");
    let served = full_serve(&dir);

    // A second --base is a usage error (exit 2), not "the last one wins".
    let out = rota_cmd(&rota, &dir)
        .args(["--goal", "-2,3"])
        .args(["--base", "ethercat:eth0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));

    // A device that is not there: exit 1.
    let out = Command::new(&rota)
        .args(["--urg", "/nonexistent/urg", "--gp9"])
        .arg(dir.join("gp9"))
        .arg("--base")
        .arg(format!("sim:{}", dir.join("base").display()))
        .args(["--goal", "1,1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));

    // No goal: bad arguments, exit 2.
    let out = rota_cmd(&rota, &dir).output().unwrap();
    assert_eq!(out.status.code(), Some(2));

    // Interrupted while driving: 130, and the wheels are stopped.
    let mut child = rota_cmd(&rota, &dir)
        .args(["--goal", "-2,3", "--quiet"])
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(4));
    assert!(child.try_wait().unwrap().is_none(), "rota ended early");
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    let status = wait_for(&mut child, Duration::from_secs(10), String::new);
    assert_eq!(status.code(), Some(130));
    // The motors ramp down at their acceleration limit (well under a second from top speed).
    std::thread::sleep(Duration::from_secs(1));
    let json = served.stop();
    assert_eq!(json["final_speed_m_s"], 0.0, "wheels stopped: {json}");
}
