//! `rota-sim serve`: the emulated URG, GP9 and wheel controllers in real time, for programs
//! outside this process (the `rota` program, hokuyolx, rsl-comm-py, urg_c, ...).
//!
//! One thread owns the world, the true robot pose and the serial devices. Every loop (about
//! every [`IO_TICK`]) it reads what clients wrote, lets the physics catch up with the wall clock
//! in fixed [`CYCLE_US`] steps (the runner's physics: the base emulator's `advance`, the mecanum
//! forward kinematics through [`integrate`](crate::physics::integrate), the swept footprint
//! check), lets the URG and GP9 emulators advance to the wall clock, and writes their output.
//! Replies therefore leave within a few milliseconds, well inside the 140 ms that
//! urg_c/urg_library allow for QT, PP and VV (docs/scip.md §5, §7), and the GP9 keeps broadcasting,
//! which rsl-comm-py needs (docs/gp9.md §4).
//!
//! - URG on a pseudo-terminal (`--urg-pty LINK`) and/or TCP (`--urg-tcp ADDR`); every TCP
//!   connection gets its own emulated sensor, as if each client had its own unit. The loop
//!   never waits for a client: it reads at most [`MAX_READ_PER_TICK`] bytes from each per loop,
//!   and drops a TCP client that lets [`MAX_PENDING`] bytes of output pile up (it does not
//!   read) or that overflows its sensor's request queue
//!   ([`MAX_QUEUED_REQUESTS`](crate::devices::urg::MAX_QUEUED_REQUESTS) waiting for a scan: it
//!   writes GD faster than a URG answers); past [`MAX_TCP_CLIENTS`] a new connection is closed.
//! - GP9 on a pseudo-terminal (`--gp9-pty LINK`).
//! - Wheel controllers on a Unix stream socket (`--base-socket PATH`), one thread per client,
//!   framing in [`base_socket`] (docs/base-socket.md). The socket threads answer at once, under a
//!   lock shared with the physics; the simulated controllers' own EtherCAT timeout (docs/youbot.md
//!   §1.8) stops the wheels when a client goes quiet. At most [`MAX_BASE_CLIENTS`] clients, one
//!   owner of the wheels at a time, and a client that does not take its reply within
//!   [`BASE_WRITE_LIMIT`] is dropped. A live server's socket is never replaced.
//! - The same wheel controllers as an EtherCAT segment on a network interface
//!   (`--base-ethercat IFACE`): one thread with a raw socket answers every EtherCAT frame a
//!   master sends there with the emulated youBot segment's reply ([`crate::ethercat::raw`]), so
//!   the `rota` program's master (`--base ethercat:IFACE`) runs against it over a real wire, e.g.
//!   a veth pair. Needs `CAP_NET_RAW`.
//!
//! Both base endpoints reach one [`YoubotSegment`]: the socket clients call its wheels
//! ([`YoubotSegment::base_mut`]) directly, EtherCAT frames go through its ESCs to the same
//! wheels, and the physics advances them. A client of either therefore drives the one robot.
//!
//! pty handling (docs/platform-notes.md, docs/scip.md §7): the pair from `TTYPort::pair` has a raw slave;
//! the slave stays open for the whole session so the master never reads EIO while no client has
//! the device open; a symlink at the requested path points at `/dev/pts/N` and is removed on exit.
//! Output a client does not read piles up in the pty until the kernel buffer is full; past that,
//! and past [`MAX_PENDING`] bytes of our own queue, output is dropped, as a real serial line
//! drops it when nobody listens.

mod base_server;
pub mod base_socket;
mod devices;
mod endpoints;
mod error;
mod ethercat;
mod limits;
mod nonblocking;
mod outcome;
mod pty;
mod sim;
mod spec;

pub use error::{IoStep, PtyError, ServeError};
pub use limits::{
    BASE_WRITE_LIMIT, GOAL_RADIUS_M, IO_TICK, MAX_BASE_CLIENTS, MAX_PENDING, MAX_READ_PER_TICK,
    MAX_TCP_CLIENTS,
};
pub use outcome::{EthercatServed, ServeOutcome, ServeResult};
pub use spec::{Endpoint, ServeSpec};

use crate::devices::base::SimBaseConfig;
use crate::ethercat::YoubotSegment;
use crate::progress::Progress;
use crate::rig::CYCLE_US;
use crate::world::World;
use base_server::BaseServer;
use devices::Devices;
use endpoints::Opened;
use ethercat::EthercatResponder;
use sim::Sim;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Serves the devices of `spec` in `world` until `stop` is set (or `spec.duration_s` passes).
///
/// `ready` is called once per endpoint, in the order URG pty, URG TCP, GP9 pty, base socket,
/// base EtherCAT, after all of them are open and before the first byte is served.
pub fn serve(
    world: &World,
    spec: &ServeSpec,
    stop: &AtomicBool,
    ready: &mut dyn FnMut(&Endpoint),
) -> Result<ServeResult, ServeError> {
    // Checked before anything is opened (from_secs_f64 would panic on 1e300 or NaN).
    let deadline = deadline(spec.duration_s)?;
    let segment = Arc::new(Mutex::new(YoubotSegment::new(SimBaseConfig {
        slip: spec.noise.wheel_slip(),
        grip_bias: spec.noise.wheel_grip_bias(),
        seed: spec.seed,
        ..Default::default()
    })));
    let Opened {
        endpoints,
        mut devices,
        base_listener,
        raw_socket,
        cleanup,
    } = Opened::open(world, spec)?;
    for e in &endpoints {
        ready(e);
    }
    // One flag stops every socket thread, the EtherCAT responder's and the base clients'.
    let socket_stop = Arc::new(AtomicBool::new(false));
    let mut base = BaseServer::new(base_listener, &segment, &socket_stop);
    let responder = raw_socket
        .map(|socket| EthercatResponder::start(socket, &segment, &socket_stop))
        .transpose()?;
    let mut sim = Sim::new(world, segment, spec);
    let sim_us = run(stop, deadline, spec, &mut sim, &mut devices, &mut base);

    socket_stop.store(true, Ordering::Relaxed);
    let raw = responder.map(EthercatResponder::join);
    base.join();
    // Links and the socket go before the summary is printed (the caller prints it).
    devices.close_ptys();
    drop(cleanup);
    Ok(outcome::summarise(spec, &sim, sim_us, raw.as_deref()))
}

/// The session's wall-clock limit, if any; an error for seconds a `Duration` cannot hold.
fn deadline(duration_s: Option<f64>) -> Result<Option<Duration>, ServeError> {
    duration_s
        .map(|seconds| {
            Duration::try_from_secs_f64(seconds).map_err(|_| ServeError::BadDuration { seconds })
        })
        .transpose()
}

/// The device loop, until `stop` is set or `deadline` passes: about every [`IO_TICK`] one
/// [`tick`]. Returns the simulated time served, µs.
fn run(
    stop: &AtomicBool,
    deadline: Option<Duration>,
    spec: &ServeSpec,
    sim: &mut Sim<'_>,
    devices: &mut Devices,
    base: &mut BaseServer,
) -> u64 {
    let start = Instant::now();
    let mut sim_us = 0u64;
    let mut last_progress = start;
    let mut progress = spec.progress.then(|| Progress::stderr(spec.duration_s));
    while !stop.load(Ordering::Relaxed) {
        let now = start.elapsed();
        if deadline.is_some_and(|d| now >= d) {
            break;
        }
        let now_us = now.as_micros() as u64;
        tick(now_us, &mut sim_us, sim, devices, base);
        if let Some(p) = progress.as_mut() {
            if last_progress.elapsed() >= Duration::from_secs(1) {
                last_progress = Instant::now();
                report_progress(p, now, sim);
            }
        }
        let next = start + Duration::from_micros(now_us) + IO_TICK;
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    if let Some(p) = progress {
        p.finish();
    }
    sim_us
}

/// One loop at wall time `now_us` (µs since the start): new clients, bytes from clients, the
/// physics catching up with the wall clock from `sim_us` in [`CYCLE_US`] steps, devices
/// answering.
fn tick(
    now_us: u64,
    sim_us: &mut u64,
    sim: &mut Sim<'_>,
    devices: &mut Devices,
    base: &mut BaseServer,
) {
    devices.accept();
    base.accept();
    devices.read(now_us);
    while *sim_us + CYCLE_US <= now_us {
        sim.step();
        *sim_us += CYCLE_US;
    }
    devices.answer(sim, now_us);
}

/// One progress line: the true pose, scans served, a collision.
fn report_progress(p: &mut Progress, now: Duration, sim: &Sim<'_>) {
    let what = format!(
        "served  ({:.2}, {:.2}, {:.2})  {} scans{}",
        sim.robot.pose.x,
        sim.robot.pose.y,
        sim.robot.pose.theta,
        sim.scans,
        if sim.collided { "  COLLISION" } else { "" }
    );
    p.update(now.as_secs_f64(), &what);
}

#[cfg(test)]
mod tests {
    use super::sim::lock;
    use super::*;
    use crate::noise::{Noise, NoiseModel};
    use crate::physics::TrueRobot;
    use crate::world::Pose;
    use rota_firmware::drivers::base::BaseLink;
    use std::path::Path;

    /// Motor-rpm commands in velocity mode that drive the base straight forward (FR and BR
    /// turn forwards, FL and BL backwards: docs/youbot.md §2 wheel order and signs).
    fn forward(rpm: i32) -> [[u8; 5]; 4] {
        let mut c = [[0u8; 5]; 4];
        for (i, w) in c.iter_mut().enumerate() {
            let r = if i % 2 == 1 { rpm } else { -rpm };
            w[..4].copy_from_slice(&r.to_le_bytes());
            w[4] = 2;
        }
        c
    }

    #[test]
    fn a_duration_that_is_no_duration_is_an_error_not_a_panic() {
        use crate::world::WorldOptions;
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../worlds/thesis-simple.toml");
        let world = World::load(&path, &WorldOptions::default()).unwrap();
        for d in [1e300, f64::INFINITY, f64::NAN, -1.0] {
            let spec = ServeSpec {
                start: Pose {
                    x: 0.0,
                    y: 0.0,
                    theta: 0.0,
                },
                goal: None,
                noise: NoiseModel::None,
                seed: 0,
                urg_pty: None,
                urg_tcp: Some("127.0.0.1:0".parse().unwrap()),
                gp9_pty: None,
                base_socket: None,
                base_ethercat: None,
                duration_s: Some(d),
                progress: false,
            };
            let mut announced = 0;
            let r = serve(&world, &spec, &AtomicBool::new(false), &mut |_| {
                announced += 1
            });
            let e = r.expect_err("refused");
            assert!(matches!(e, ServeError::BadDuration { .. }), "{e}");
            assert!(e.to_string().contains("duration"), "{e}");
            assert_eq!(announced, 0, "refused before anything is served");
        }
    }

    #[test]
    fn a_robot_driven_into_a_box_stops_at_the_contact_and_stays_there() {
        use crate::world::WorldOptions;
        let dir = std::env::temp_dir().join(format!("rota-serve-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("wall-ahead.toml");
        // A thin box whose near face is at x = 1.4, straight ahead of a robot at the origin.
        std::fs::write(
            &path,
            "bounds = [-5.0, -5.0, 5.0, 5.0]\n[[box]]\ncentre = [1.5, 0.0]\nsize = [0.2, 2.0]\n",
        )
        .unwrap();
        let world = World::load(&path, &WorldOptions::default()).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        let segment = Arc::new(Mutex::new(YoubotSegment::new(SimBaseConfig::default())));
        let mut sim = Sim {
            world: &world,
            segment: segment.clone(),
            noise: Noise::new(NoiseModel::None, 0),
            robot: TrueRobot::new(Pose {
                x: 0.0,
                y: 0.0,
                theta: 0.0,
            }),
            gps_error: (0.0, 0.0),
            collided: false,
            scans: 0,
        };
        let mut statuses = [[0u8; 16]; 4];
        for _ in 0..2000 {
            lock(&segment)
                .base_mut()
                .exchange(&forward(3000), &mut statuses)
                .unwrap();
            sim.step();
            if sim.collided {
                break;
            }
        }
        assert!(sim.collided, "never reached the box: {:?}", sim.robot.pose);
        assert!(sim.speed() == 0.0);
        let front = sim.robot.pose.x + crate::truth::body::BODY_HALF_LENGTH_M;
        assert!(
            front <= 1.4 + 1e-9 && front > 1.3,
            "front at {front}, box face at 1.4"
        );
        assert!(sim.robot.path_length_m > 0.9 && sim.robot.path_length_m < 1.2);
        assert_eq!(sim.robot.min_clearance_m, 0.0);
        let frozen = sim.robot.pose;
        for _ in 0..50 {
            lock(&segment)
                .base_mut()
                .exchange(&forward(3000), &mut statuses)
                .unwrap();
            sim.step();
        }
        assert_eq!((sim.robot.pose.x, sim.robot.pose.y), (frozen.x, frozen.y));
    }
}
