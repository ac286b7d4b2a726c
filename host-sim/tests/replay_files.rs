//! `replay` reads only regular files of bounded size: the capture itself
//! (`read_capture_file`) and the world its parameters name (`world_matches`). A capture naming
//! `/dev/zero` or a FIFO as its world gets "cannot tell" at once, without reading it; a capture
//! path that is a device or a FIFO is refused the same way.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use rota_firmware::plan::PlannerKind;
use rota_host_sim::capture::{read_capture_file, Capture, CaptureError, CaptureParams, WORLD_HASH};
use rota_host_sim::noise::NoiseModel;
use rota_host_sim::replay::world_matches;
use rota_host_sim::world::WorldError;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rota-replay-files-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn mkfifo(p: &Path) {
    let _ = std::fs::remove_file(p);
    let c = std::ffi::CString::new(p.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
}

fn capture_naming(world_path: &str, world_hash: u64) -> Capture {
    Capture {
        params: CaptureParams {
            rota_sim_version: "test".into(),
            world_path: world_path.into(),
            world_hash: Some(world_hash),
            cell_size_m: None,
            bounds: None,
            start: [0.0, 0.0, 0.0],
            goal: [1.0, 0.0],
            planner: PlannerKind::Clearway,
            noise: NoiseModel::None,
            seed: 1,
            goal_as_latlon: false,
            max_sim_time_s: 1.0,
            gp9_home: [0.0, 0.0],
            grid: [0.0, 0.0, 0.05],
            cycle_us: 10_000,
        },
        events: Vec::new(),
        end_time_us: 0,
        records: 1,
    }
}

/// Runs `f` on a thread; fails the test if it does not return within 5 s (a hang).
fn within_5s<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(5))
        .expect("did not return within 5 s (reading a FIFO or a device?)")
}

#[test]
fn a_regular_world_file_is_still_compared() {
    let p = scratch("world.toml");
    std::fs::write(&p, "bounds = [-1.0, -1.0, 1.0, 1.0]\n").unwrap();
    let hash = WORLD_HASH.checksum(b"bounds = [-1.0, -1.0, 1.0, 1.0]\n");
    let path = p.display().to_string();
    assert_eq!(
        world_matches(&capture_naming(&path, hash), Path::new(".")),
        Some(true)
    );
    assert_eq!(
        world_matches(&capture_naming(&path, hash ^ 1), Path::new(".")),
        Some(false)
    );
}

#[test]
fn dev_zero_as_the_world_is_not_read() {
    // Reading /dev/zero grows memory at 0.7 GB/s until it runs out.
    let t0 = Instant::now();
    let got = within_5s(|| world_matches(&capture_naming("/dev/zero", 0), Path::new(".")));
    assert_eq!(got, None);
    assert!(t0.elapsed() < Duration::from_secs(1), "{:?}", t0.elapsed());
}

#[test]
fn a_fifo_as_the_world_does_not_hang() {
    let p = scratch("world-fifo.toml");
    mkfifo(&p);
    let path = p.display().to_string();
    let got = within_5s(move || world_matches(&capture_naming(&path, 0), Path::new(".")));
    assert_eq!(got, None);
    // `--world` through World::load: the same refusal, named.
    let q = p.clone();
    let e =
        within_5s(move || rota_host_sim::world::World::load(&q, &Default::default()).map(|_| ()));
    assert!(matches!(e, Err(WorldError::File(_))), "{e:?}");
    std::fs::remove_file(&p).unwrap();
}

#[test]
fn a_capture_path_that_is_a_device_or_a_fifo_is_refused_unread() {
    let e = within_5s(|| read_capture_file(Path::new("/dev/zero")).map(|_| ()));
    assert_eq!(e, Err(CaptureError::NotRegularFile));
    let p = scratch("capture-fifo.rcap");
    mkfifo(&p);
    let q = p.clone();
    let e = within_5s(move || read_capture_file(&q).map(|_| ()));
    assert_eq!(e, Err(CaptureError::NotRegularFile));
    std::fs::remove_file(&p).unwrap();
    // A directory too, and a missing file is still an I/O error.
    let d = scratch("dir");
    std::fs::create_dir_all(&d).unwrap();
    assert_eq!(
        read_capture_file(&d).map(|_| ()),
        Err(CaptureError::NotRegularFile)
    );
    assert_eq!(
        read_capture_file(&scratch("missing.rcap")).map(|_| ()),
        Err(CaptureError::Io(std::io::ErrorKind::NotFound))
    );
}
