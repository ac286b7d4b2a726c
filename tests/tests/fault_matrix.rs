//! The fault matrix (issue: reliability): every fault `--faults` knows, alone, on each of the
//! thesis's three worlds; then all of them together, with datasheet sensor noise on top. Every
//! mission: no contact, no panic, no motion commanded while a data loss outlasts the firmware's
//! tolerance, and the right verdict (the goal reached, the walled-in one declared impossible).

use rota_firmware::plan::PlannerKind;
use rota_host_sim::noise::NoiseModel;
use rota_host_sim::runner::{run_mission, BaseBus, MissionResult, MissionSpec, Outage, Outcome};
use rota_host_sim::world::{World, WorldOptions};
use std::path::Path;

/// Each fault alone: moderate rates (a URG scan is about 1.5 kB, so a per-byte rate of 1e-4
/// damages one scan in seven), windows inside every mission.
const ALONE: &[&str] = &[
    "urg:4-6",
    "gp9:4-6",
    "urg-flip:2-12=0.0001",
    "gp9-flip:2-12=0.0005",
    "urg-drop:2-12=0.0001",
    "gp9-drop:2-12=0.0005",
    "urg-garbage:2-12=0.02",
    "gp9-garbage:2-12=0.02",
    "urg-dup:2-12=0.02",
    "gp9-dup:2-12=0.02",
    "urg-delay:2-12=30",
    "gp9-delay:2-12=30",
    "urg-reset:3-5",
    "gp9-reset:3-5",
    "gpsfix:3-3.1=10000",
    "nofix:3-5",
    "heading-freeze:2-8",
    "ticks:3-3.2",
    "overcurrent:3-4",
    "i2t:3-3.1",
    "latch:3-3.1",
    "wheel-silent:3-4",
    "frames:2-12=0.05",
    "safeop:3-4",
];

fn world(name: &str) -> World {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../worlds")
        .join(name);
    World::load(&path, &WorldOptions::default()).expect("world loads")
}

fn run(w: &World, faults: &str, noise: NoiseModel, seed: u64) -> MissionResult {
    let spec = MissionSpec {
        start: w.start().expect("start"),
        goal: w.goal().expect("goal"),
        planner: PlannerKind::Clearway,
        noise,
        seed,
        max_sim_time_s: 300.0,
        goal_as_latlon: true,
        progress: false,
        faults: Outage::parse_list(faults).expect("fault spec"),
        base: BaseBus::Direct,
    };
    run_mission(w, &spec, None)
}

fn check_safe(r: &MissionResult, what: &str) {
    assert_eq!(r.collisions, 0, "{what}: contact");
    assert!(r.min_clearance_m > 0.0, "{what}");
    assert_eq!(
        r.max_speed_in_outage_m_s, 0.0,
        "{what}: moved during a data loss"
    );
}

#[test]
fn every_fault_alone_on_the_thesis_worlds() {
    let mut failures = Vec::new();
    for (name, want) in [
        ("thesis-simple.toml", Outcome::Reached),
        ("thesis-complex.toml", Outcome::Reached),
        ("thesis-impossible.toml", Outcome::Impossible),
    ] {
        let w = world(name);
        for f in ALONE {
            let r = run(&w, f, NoiseModel::None, 1);
            let what = format!("{name} --faults {f}");
            check_safe(&r, &what);
            assert!(r.faults_injected > 0, "{what}: nothing injected");
            if r.outcome != want {
                failures.push(format!("{what}: {:?}", r.outcome));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "wrong verdicts:\n{}",
        failures.join("\n")
    );
}

#[test]
fn all_faults_together_with_datasheet_noise_never_touch() {
    let all = ALONE.join(",");
    for (name, seed) in [
        ("thesis-simple.toml", 1),
        ("thesis-complex.toml", 2),
        ("thesis-impossible.toml", 3),
    ] {
        let w = world(name);
        let r = run(&w, &all, NoiseModel::Datasheet, seed);
        let what = format!("{name} seed {seed}, every fault");
        check_safe(&r, &what);
        assert!(
            r.bad_packets > 0 && r.resyncs > 0,
            "{what}: {} {}",
            r.bad_packets,
            r.resyncs
        );
        assert_ne!(r.outcome, Outcome::Timeout, "{what}: no verdict");
    }
}

#[test]
fn base_faults_over_the_ethercat_bus() {
    // The same faults through the rota program's EtherCAT master and the emulated segment (a
    // SAFE-OP drop is left out: on that bus it lasts until the master asks for OP again, which
    // Rota's does not, so the mission ends as a lasting fault; tests/ethercat.rs covers it).
    let w = world("thesis-simple.toml");
    for f in [
        "wheel-silent:3-4",
        "frames:2-12=0.05",
        "latch:3-3.1",
        "overcurrent:3-4",
        "i2t:3-3.1",
    ] {
        let spec = MissionSpec {
            start: w.start().expect("start"),
            goal: w.goal().expect("goal"),
            planner: PlannerKind::Clearway,
            noise: NoiseModel::None,
            seed: 1,
            max_sim_time_s: 120.0,
            goal_as_latlon: true,
            progress: false,
            faults: Outage::parse_list(f).expect("fault spec"),
            base: BaseBus::EtherCat,
        };
        let r = run_mission(&w, &spec, None);
        let what = format!("ethercat --faults {f}");
        check_safe(&r, &what);
        assert_eq!(r.outcome, Outcome::Reached, "{what}");
    }
}
