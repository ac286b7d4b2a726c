//! The `rota` program's EtherCAT master (`rota::ethercat`, over ethercrab) against the emulated
//! youBot segment (`rota_host_sim::ethercat`), in process: no NIC, no root. This is the code
//! path `rota --base ethercat:IFACE` runs on the robot, with frames through an emulated bus
//! instead of a network card; the emulated devices follow youbot_driver's documented behaviour
//! and our assumed SII (docs/ethercat-emulation.md), not a dumped real base.

use rota::config::EthercatSettings;
use rota::ethercat::link::Transport;
use rota::ethercat::{EthercatBase, LockstepBase};
use rota_firmware::drivers::base::{
    BaseFault, BaseLink, BaseState, Wheel, YoubotBase, YoubotBaseConfig,
};
use rota_firmware::geometry::BodyVelocity;
use rota_firmware::time::Instant;
use rota_host_sim::devices::base::SimBaseConfig;
use rota_host_sim::ethercat::wire::SharedSegment;
use rota_host_sim::ethercat::{wheel_device, YoubotSegment};
use std::sync::{Arc, Mutex};
use std::time::Duration;

const DT_MS: u64 = 10;

fn lockstep() -> LockstepBase<YoubotSegment> {
    LockstepBase::bring_up(
        YoubotSegment::new(SimBaseConfig::default()),
        &EthercatSettings::default(),
    )
    .unwrap_or_else(|e| panic!("bring-up: {e}"))
}

/// Runs the firmware's base driver over `link` for `cycles` cycles of 10 ms, the wheels' time
/// advancing with it; returns the states seen (deduplicated) and the final time.
fn drive(
    base: &mut YoubotBase,
    link: &mut LockstepBase<YoubotSegment>,
    t_ms: &mut u64,
    cycles: u64,
    v: BodyVelocity,
) -> Vec<BaseState> {
    let mut seen = Vec::new();
    for _ in 0..cycles {
        let now = Instant::from_micros(*t_ms * 1000);
        base.command(now, v);
        let _ = base.poll(now, link);
        link.wire_mut().base_mut().advance(DT_MS as f64 * 1e-3);
        *t_ms += DT_MS;
        if seen.last() != Some(&base.state()) {
            seen.push(base.state());
        }
    }
    seen
}

#[test]
fn the_master_finds_a_youbot_base_and_brings_it_to_op() {
    let link = lockstep();
    let info = link.bus().info();
    assert_eq!(
        info.names,
        ["KR-845", "TMCM-1632", "TMCM-1632", "TMCM-1632", "TMCM-1632"]
    );
    assert!(info.power_board);
    // LRW: 1 for the inputs and 2 for the outputs of each of the four wheels.
    assert_eq!(info.expected_wkc, 12);
    let addresses: Vec<u16> = info.wheels.iter().map(|w| w.address).collect();
    assert_eq!(addresses.len(), 4);
    for w in &info.wheels {
        assert!(w.mailbox_out.1 >= 8 && w.mailbox_in.1 >= 8, "{w:?}");
    }
}

#[test]
fn the_youbot_start_up_runs_over_ethercat_and_the_wheels_follow_setpoints() {
    let mut link = lockstep();
    let mut base = YoubotBase::new(YoubotBaseConfig::default());
    let mut t = 0;
    // Firmware check (TMCL 136 over the mailbox), clear the timeout flags (SAP 158),
    // commutation (the wheels turn), then Ready.
    let states = drive(&mut base, &mut link, &mut t, 200, BodyVelocity::default());
    assert_eq!(states.last(), Some(&BaseState::Ready), "{states:?}");
    assert!(
        !states.iter().any(|s| matches!(s, BaseState::Fault(_))),
        "{states:?}"
    );
    // Forward at 0.3 m/s for a second: the emulated wheels carry the base forward.
    let x0 = base.odometry().pose.position.x;
    drive(
        &mut base,
        &mut link,
        &mut t,
        100,
        BodyVelocity::new(0.3, 0.0, 0.0),
    );
    let (vx, vy, w) = link.wire().base().body_velocity();
    assert!((vx - 0.3).abs() < 0.02, "true vx {vx}");
    assert!(vy.abs() < 0.01 && w.abs() < 0.01, "{vy} {w}");
    let dx = base.odometry().pose.position.x - x0;
    assert!((0.2..0.35).contains(&dx), "odometry moved {dx} m");
    let counters = link.wire().counters();
    assert_eq!(counters.bad_frames, 0);
}

/// A Ready base, driving forward.
fn ready() -> (YoubotBase, LockstepBase<YoubotSegment>, u64) {
    let mut link = lockstep();
    let mut base = YoubotBase::new(YoubotBaseConfig::default());
    let mut t = 0;
    drive(&mut base, &mut link, &mut t, 200, BodyVelocity::default());
    drive(
        &mut base,
        &mut link,
        &mut t,
        50,
        BodyVelocity::new(0.3, 0.0, 0.0),
    );
    assert_eq!(base.state(), BaseState::Ready);
    (base, link, t)
}

#[test]
fn a_wheel_that_stops_answering_stops_the_base_within_one_cycle() {
    let (mut base, mut link, mut t) = ready();
    link.wire_mut()
        .set_silent(wheel_device(Wheel::BackLeft), true);
    let states = drive(
        &mut base,
        &mut link,
        &mut t,
        1,
        BodyVelocity::new(0.3, 0.0, 0.0),
    );
    assert_eq!(
        states,
        [BaseState::Fault(BaseFault::Segment {
            not_operational: false
        })]
    );
    // Back on the bus: the base drives again by itself.
    link.wire_mut()
        .set_silent(wheel_device(Wheel::BackLeft), false);
    let states = drive(
        &mut base,
        &mut link,
        &mut t,
        5,
        BodyVelocity::new(0.3, 0.0, 0.0),
    );
    assert_eq!(states.last(), Some(&BaseState::Ready), "{states:?}");
}

#[test]
fn a_drop_to_safe_op_stops_the_base_within_one_cycle_and_the_master_brings_it_back() {
    let (mut base, mut link, mut t) = ready();
    // AL status code 0x001B: sync manager watchdog.
    link.wire_mut()
        .force_safe_op(wheel_device(Wheel::FrontRight), 0x001B);
    let states = drive(
        &mut base,
        &mut link,
        &mut t,
        3,
        BodyVelocity::new(0.3, 0.0, 0.0),
    );
    assert_eq!(
        states.first(),
        Some(&BaseState::Fault(BaseFault::Segment {
            not_operational: true
        })),
        "{states:?}"
    );
    // The master asks the SubDevice back to OP (acknowledging its error): the base drives
    // again by itself.
    let states = drive(
        &mut base,
        &mut link,
        &mut t,
        20,
        BodyVelocity::new(0.3, 0.0, 0.0),
    );
    assert_eq!(states.last(), Some(&BaseState::Ready), "{states:?}");
}

#[test]
fn a_lost_frame_is_sent_again() {
    let (mut base, mut link, mut t) = ready();
    let before = link.wire().counters();
    link.wire_mut().lose_frames(1);
    let states = drive(
        &mut base,
        &mut link,
        &mut t,
        3,
        BodyVelocity::new(0.3, 0.0, 0.0),
    );
    assert_eq!(
        states,
        [BaseState::Ready],
        "one lost frame is retried, not a fault"
    );
    assert_eq!(link.wire().counters().lost_frames, before.lost_frames + 1);
}

#[test]
fn the_bus_thread_cycles_on_its_own_and_exchange_never_waits() {
    let segment = Arc::new(Mutex::new(YoubotSegment::new(SimBaseConfig {
        start_initialised: true,
        ..SimBaseConfig::default()
    })));
    let settings = EthercatSettings::default();
    let mut link = EthercatBase::start(
        Transport::InProcess(Box::new(SharedSegment(segment.clone()))),
        &settings,
    )
    .unwrap_or_else(|e| panic!("bring-up: {e}"));
    std::thread::sleep(Duration::from_millis(100));
    let cycles = link.good_cycles();
    // 2 ms cycles: about 50 in 100 ms; the machine is shared, so only a floor.
    assert!(cycles >= 10, "{cycles} cycles in 100 ms");
    let mut base = YoubotBase::new(YoubotBaseConfig::default());
    let t0 = std::time::Instant::now();
    let mut now_ms = 0;
    while base.state() != BaseState::Ready && t0.elapsed() < Duration::from_secs(5) {
        let _ = base.poll(Instant::from_micros(now_ms * 1000), &mut link);
        std::thread::sleep(Duration::from_millis(5));
        now_ms += 5;
    }
    assert_eq!(base.state(), BaseState::Ready);
    // A wheel off the bus shows through the thread's working-counter check.
    segment
        .lock()
        .unwrap()
        .set_silent(wheel_device(Wheel::FrontLeft), true);
    std::thread::sleep(Duration::from_millis(20));
    let mut statuses = [[0u8; 16]; 4];
    let r = link.exchange(&[[0; 5]; 4], &mut statuses);
    assert!(
        matches!(
            r,
            Err(rota_firmware::drivers::base::LinkError::WorkingCounter { .. })
        ),
        "{r:?}"
    );
}

fn mission_over(
    world: &str,
    base: rota_host_sim::runner::BaseBus,
    noise: rota_host_sim::noise::NoiseModel,
) -> rota_host_sim::runner::MissionResult {
    use rota_host_sim::runner::{run_mission, MissionSpec};
    use rota_host_sim::world::{World, WorldOptions};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../worlds")
        .join(world);
    let w = World::load(&path, &WorldOptions::default()).expect("world loads");
    let spec = MissionSpec {
        start: w.start().expect("start"),
        goal: w.goal().expect("goal"),
        planner: rota_firmware::plan::PlannerKind::Clearway,
        noise,
        seed: 5,
        max_sim_time_s: 300.0,
        goal_as_latlon: true,
        progress: false,
        faults: Vec::new(),
        base,
    };
    run_mission(&w, &spec, None)
}

#[test]
fn a_mission_over_the_emulated_ethercat_segment_reaches_the_goal_as_the_direct_link_does() {
    use rota_host_sim::noise::NoiseModel;
    use rota_host_sim::runner::{BaseBus, Outcome};
    for noise in [NoiseModel::None, NoiseModel::Datasheet] {
        let bus = mission_over("thesis-simple.toml", BaseBus::EtherCat, noise);
        assert_eq!(bus.outcome, Outcome::Reached, "{noise:?}");
        assert_eq!(bus.collisions, 0, "{noise:?}");
        // The bus carries the same bytes: the mission is the same, cycle for cycle.
        let direct = mission_over("thesis-simple.toml", BaseBus::Direct, noise);
        assert_eq!(bus.trajectory, direct.trajectory, "{noise:?}");
        assert_eq!(bus.base_ready_s, direct.base_ready_s);
    }
}
