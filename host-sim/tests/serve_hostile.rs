//! `rota-sim serve` against hostile clients (issue 12): a TCP client flooding `GD` without
//! reading does not stall the others or grow serve's memory; a base-socket client that never
//! reads does not hold serve past SIGTERM; the base socket takes a bounded number of clients
//! and one owner of the wheels at a time; a second serve does not take over a live socket; an
//! absurd `--duration` is a usage error. Protocol bytes are re-declared here from docs/scip.md and
//! docs/base-socket.md, not imported.

mod common;

use common::{scratch, world, Served, SERVE};
use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::process::Command;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// docs/base-socket.md: connections served at once.
const MAX_BASE_CLIENTS: usize = 8;
/// docs/base-socket.md error codes.
const ERR_NOT_OWNER: u8 = 6;
const ERR_TOO_MANY_CLIENTS: u8 = 7;

/// serve's resident memory, kB (VmRSS in /proc/PID/status).
fn rss_kb(served: &Served) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{}/status", served.pid())).unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmRSS in /proc/PID/status")
}

/// Reads until the SCIP reply's closing empty line; None past `limit`.
fn read_reply(s: &mut TcpStream, limit: Duration) -> Option<Vec<u8>> {
    let t0 = Instant::now();
    let mut out = Vec::new();
    let mut b = [0u8; 4096];
    while !out.ends_with(b"\n\n") {
        if t0.elapsed() >= limit {
            return None;
        }
        match s.read(&mut b) {
            Ok(0) => return None,
            Ok(n) => out.extend_from_slice(&b[..n]),
            Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => {}
            Err(e) => panic!("read: {e}"),
        }
    }
    Some(out)
}

/// Floods `addr` with GD requests (after BM when `laser`), never reading, until `stop`; connects
/// again whenever serve drops it. Counts the connections serve dropped.
fn flood(addr: String, laser: bool, stop: Arc<AtomicBool>, dropped: Arc<AtomicU64>) {
    let burst = b"GD0044072501\n".repeat(5000);
    while !stop.load(Ordering::Relaxed) {
        let Ok(mut s) = TcpStream::connect(&addr) else {
            std::thread::sleep(Duration::from_millis(5));
            continue;
        };
        s.set_write_timeout(Some(Duration::from_millis(100)))
            .unwrap();
        if laser && s.write_all(b"BM\n").is_err() {
            continue;
        }
        loop {
            if stop.load(Ordering::Relaxed) {
                return;
            }
            match s.write(&burst) {
                Ok(0) => break,
                Ok(_) => {}
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(_) => break,
            }
        }
        dropped.fetch_add(1, Ordering::Relaxed);
    }
}

#[test]
fn a_gd_flood_on_tcp_does_not_stall_a_polite_client_or_grow_memory() {
    let served = Served::start(&["--urg-tcp", "127.0.0.1:0"], 1);
    let addr = served.address("urg-tcp");
    let rss_before = rss_kb(&served);

    // The polite client: laser on, then one GD at a time, waiting for each reply.
    let mut polite = TcpStream::connect(&addr).unwrap();
    polite
        .set_read_timeout(Some(Duration::from_millis(20)))
        .unwrap();
    polite.write_all(b"BM\n").unwrap();
    assert_eq!(
        read_reply(&mut polite, Duration::from_secs(2)).as_deref(),
        Some(&b"BM\n00P\n\n"[..])
    );

    // Two flooders: one with the laser off (every GD answered at once, with an error), one
    // with the laser on (every GD waits for a scan).
    let stop = Arc::new(AtomicBool::new(false));
    let dropped = [Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0))];
    let flooders: Vec<_> = [false, true]
        .into_iter()
        .zip(dropped.iter().cloned())
        .map(|(laser, d)| {
            let (addr, stop) = (addr.clone(), stop.clone());
            std::thread::spawn(move || flood(addr, laser, stop, d))
        })
        .collect();
    std::thread::sleep(Duration::from_millis(200));

    let t0 = Instant::now();
    let mut worst = Duration::ZERO;
    let mut replies = 0u32;
    let mut rss_max = 0u64;
    while t0.elapsed() < Duration::from_secs(4) {
        let asked = Instant::now();
        polite.write_all(b"GD0044072501\n").unwrap();
        let r = read_reply(&mut polite, Duration::from_secs(2));
        let took = asked.elapsed();
        let r = r.unwrap_or_else(|| panic!("the polite client got no reply within 2 s"));
        assert_eq!(r.len(), 2134, "{:?}", String::from_utf8_lossy(&r[..40]));
        assert!(r.starts_with(b"GD0044072501\n00P\n"));
        worst = worst.max(took);
        replies += 1;
        rss_max = rss_max.max(rss_kb(&served));
    }
    stop.store(true, Ordering::Relaxed);
    for f in flooders {
        f.join().unwrap();
    }
    let drops = [0, 1].map(|i| dropped[i].load(Ordering::Relaxed));
    eprintln!(
        "polite client: {replies} GD replies, worst {worst:?}; serve RSS {rss_before} kB before, \
         at most {rss_max} kB under the flood; flooders dropped {drops:?} times"
    );
    // A URG answers GD with the next whole scan: 100-200 ms (one 100 ms scan period per GD).
    assert!(
        worst < Duration::from_millis(400),
        "worst GD reply {worst:?}"
    );
    assert!(replies >= 15, "only {replies} replies in 4 s");
    assert!(rss_max < 100 * 1024, "serve's RSS reached {rss_max} kB");
    assert!(
        drops.iter().all(|&d| d >= 1),
        "a flooder that never reads is dropped: {drops:?}"
    );
    let (json, _) = served.stop_within(Duration::from_secs(2));
    assert_eq!(json["outcome"], "running");
}

fn exchange_request() -> Vec<u8> {
    let mut m = vec![0x01, 20, 0];
    m.extend_from_slice(&[0, 0, 0, 0, 2].repeat(4));
    m
}

/// Mailbox: wheel 0, TMCL 136 (firmware version).
fn mailbox_request() -> Vec<u8> {
    vec![0x02, 9, 0, 0, 0, 136, 0, 0, 0, 0, 0, 0]
}

/// One base-socket message: type and payload; None at end of stream.
fn read_message(s: &mut UnixStream) -> Option<(u8, Vec<u8>)> {
    let mut h = [0u8; 3];
    s.read_exact(&mut h).ok()?;
    let mut body = vec![0u8; usize::from(u16::from_le_bytes([h[1], h[2]]))];
    s.read_exact(&mut body).ok()?;
    Some((h[0], body))
}

fn base_client(path: &Path) -> UnixStream {
    let s = UnixStream::connect(path).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    s
}

fn ask(s: &mut UnixStream, request: &[u8]) -> (u8, Vec<u8>) {
    s.write_all(request).unwrap();
    read_message(s).expect("a reply")
}

/// Writes exchange requests as fast as the socket takes them, never reading, until `stop` or
/// serve closes the connection; true if serve closed it.
fn flood_base(mut s: UnixStream, stop: Arc<AtomicBool>) -> bool {
    let burst = exchange_request().repeat(1000);
    s.set_write_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    while !stop.load(Ordering::Relaxed) {
        match s.write(&burst) {
            Ok(0) => return true,
            Ok(_) => {}
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(_) => return true,
        }
    }
    false
}

#[test]
fn a_base_client_that_never_reads_does_not_hold_serve_past_sigterm() {
    let dir = scratch("hostile", "sigterm");
    let path = dir.join("base");
    let served = Served::start(&["--base-socket", path.to_str().unwrap()], 1);
    let stop = Arc::new(AtomicBool::new(false));
    let s = base_client(&path);
    let flooder = {
        let stop = stop.clone();
        std::thread::spawn(move || flood_base(s, stop))
    };
    // Long enough for both socket buffers to fill: serve's thread then waits to write.
    std::thread::sleep(Duration::from_millis(300));
    let (json, took) = served.stop_within(Duration::from_secs(2));
    stop.store(true, Ordering::Relaxed);
    flooder.join().unwrap();
    eprintln!("serve ended {took:?} after SIGTERM with a base client not reading");
    assert_eq!(json["outcome"], "running");
    assert!(!path.exists(), "the socket is removed on exit");
}

#[test]
fn a_base_client_that_never_reads_is_dropped_and_the_wheels_go_to_the_next() {
    let dir = scratch("hostile", "noread");
    let path = dir.join("base");
    let served = Served::start(&["--base-socket", path.to_str().unwrap()], 1);
    let stop = Arc::new(AtomicBool::new(false));
    let mut s = base_client(&path);
    // It owns the wheels first.
    assert_eq!(ask(&mut s, &exchange_request()).0, 0x81);
    let t0 = Instant::now();
    let flooder = {
        let stop = stop.clone();
        std::thread::spawn(move || flood_base(s, stop))
    };
    // serve drops it once a reply waits 0.5 s; the flood ends when its writes fail.
    let watchdog = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let t0 = Instant::now();
            while !stop.load(Ordering::Relaxed) && t0.elapsed() < Duration::from_secs(5) {
                std::thread::sleep(Duration::from_millis(10));
            }
            stop.store(true, Ordering::Relaxed);
        })
    };
    let closed = flooder.join().unwrap();
    let took = t0.elapsed();
    assert!(
        closed,
        "serve did not drop a base client that never reads in 5 s"
    );
    eprintln!("a base client that never reads was dropped after {took:?}");
    let mut next = base_client(&path);
    let (kind, body) = ask(&mut next, &exchange_request());
    assert_eq!((kind, body.len()), (0x81, 64), "{body:?}");
    stop.store(true, Ordering::Relaxed);
    watchdog.join().unwrap();
    served.stop_within(Duration::from_secs(2));
}

#[test]
fn base_clients_past_the_limit_are_refused_with_an_error_frame() {
    let dir = scratch("hostile", "limit");
    let path = dir.join("base");
    let served = Served::start(&["--base-socket", path.to_str().unwrap()], 1);
    let mut held: Vec<UnixStream> = (0..MAX_BASE_CLIENTS).map(|_| base_client(&path)).collect();
    // Each is served: a mailbox request from one that does not own the wheels still gets an
    // answer (the first to ask owns them).
    for (i, s) in held.iter_mut().enumerate() {
        let (kind, body) = ask(s, &mailbox_request());
        if i == 0 {
            assert_eq!((kind, &body[..]), (0x82, &b"1632V200"[..]));
        } else {
            assert_eq!(
                (kind, &body[..]),
                (0xFF, &[ERR_NOT_OWNER][..]),
                "client {i}"
            );
        }
    }
    let t0 = Instant::now();
    let mut extra = base_client(&path);
    assert_eq!(
        read_message(&mut extra),
        Some((0xFF, vec![ERR_TOO_MANY_CLIENTS])),
        "one more client is told why"
    );
    assert_eq!(read_message(&mut extra), None, "and closed");
    let refused_in = t0.elapsed();
    assert!(refused_in < Duration::from_millis(500), "{refused_in:?}");
    // Many more: each refused, and serve keeps answering the ones it has.
    for _ in 0..200 {
        let mut e = base_client(&path);
        assert_eq!(
            read_message(&mut e),
            Some((0xFF, vec![ERR_TOO_MANY_CLIENTS]))
        );
    }
    assert_eq!(ask(&mut held[0], &exchange_request()).0, 0x81);
    // One leaves: its place is free again.
    drop(held.pop());
    let t0 = Instant::now();
    loop {
        let mut again = base_client(&path);
        again.write_all(&mailbox_request()).unwrap();
        match read_message(&mut again) {
            Some((0xFF, b)) if b == [ERR_TOO_MANY_CLIENTS] => {
                assert!(
                    t0.elapsed() < Duration::from_secs(2),
                    "the freed place stays taken"
                );
                std::thread::sleep(Duration::from_millis(20));
            }
            Some((kind, body)) => {
                assert_eq!((kind, &body[..]), (0xFF, &[ERR_NOT_OWNER][..]));
                break;
            }
            None => panic!("closed without a reply"),
        }
    }
    eprintln!("past {MAX_BASE_CLIENTS} clients: refused in {refused_in:?}");
    drop(held);
    served.stop_within(Duration::from_secs(2));
}

#[test]
fn a_second_base_client_is_not_the_owner_while_the_first_is_connected() {
    let dir = scratch("hostile", "owner");
    let path = dir.join("base");
    let served = Served::start(&["--base-socket", path.to_str().unwrap()], 1);
    let mut first = base_client(&path);
    let mut second = base_client(&path);
    assert_eq!(ask(&mut first, &exchange_request()).0, 0x81);
    assert_eq!(
        ask(&mut second, &exchange_request()),
        (0xFF, vec![ERR_NOT_OWNER])
    );
    assert_eq!(
        ask(&mut second, &mailbox_request()),
        (0xFF, vec![ERR_NOT_OWNER])
    );
    // The owner is unaffected, and the second connection stays up.
    assert_eq!(ask(&mut first, &exchange_request()).0, 0x81);
    assert_eq!(
        ask(&mut second, &exchange_request()),
        (0xFF, vec![ERR_NOT_OWNER])
    );
    // Malformed requests still get their own errors: 1 unknown type.
    assert_eq!(ask(&mut second, &[0x07, 0, 0]), (0xFF, vec![1]));
    // The owner leaves: the next request takes the wheels, at once (serve sees the hang-up).
    drop(first);
    let (kind, body) = ask(&mut second, &exchange_request());
    assert_eq!((kind, body.len()), (0x81, 64), "{body:?}");
    let mut third = base_client(&path);
    assert_eq!(
        ask(&mut third, &exchange_request()),
        (0xFF, vec![ERR_NOT_OWNER])
    );
    served.stop_within(Duration::from_secs(2));
}

#[test]
fn a_second_serve_on_a_live_base_socket_is_refused_and_a_stale_one_replaced() {
    let dir = scratch("hostile", "twice");
    let path = dir.join("base");
    let p = path.to_str().unwrap();
    let served = Served::start(&["--base-socket", p], 1);
    let out = Command::new(SERVE)
        .arg("serve")
        .arg("--world")
        .arg(world())
        .args(["--base-socket", p, "--quiet", "--duration", "1"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.contains("in use"), "{err}");
    assert!(out.stdout.is_empty(), "nothing served");
    // The first serve still has its socket and answers on it.
    let mut s = base_client(&path);
    assert_eq!(ask(&mut s, &exchange_request()).0, 0x81);
    drop(s);
    served.stop_within(Duration::from_secs(2));

    // A socket file nobody listens on (a serve that was killed) is replaced.
    drop(std::os::unix::net::UnixListener::bind(&path).unwrap());
    assert!(path.exists());
    let served = Served::start(&["--base-socket", p], 1);
    let mut s = base_client(&path);
    assert_eq!(ask(&mut s, &exchange_request()).0, 0x81);
    served.stop_within(Duration::from_secs(2));
}

#[test]
fn an_absurd_duration_is_a_usage_error_not_a_panic() {
    for d in ["1e300", "inf", "NaN", "-1", "0", "1e20"] {
        let out = Command::new(SERVE)
            .arg("serve")
            .arg("--world")
            .arg(world())
            .args(["--urg-tcp", "127.0.0.1:0", "--quiet", "--duration", d])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "--duration {d}: {err}");
        assert_eq!(err.lines().count(), 1, "--duration {d}: {err}");
        assert!(err.contains("--duration"), "--duration {d}: {err}");
        assert!(!err.contains("panicked"), "--duration {d}: {err}");
    }
}
