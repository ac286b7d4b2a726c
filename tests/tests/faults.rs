//! A robot that loses its sensors stops: with a device link cut for longer than the 250 ms the
//! firmware tolerates, it never commands motion on stale data, and once the data is back it
//! resumes by itself and still reaches the goal.

use proptest::prelude::*;
use rota_firmware::plan::PlannerKind;
use rota_host_sim::noise::NoiseModel;
use rota_host_sim::runner::{run_mission, FaultLink, MissionSpec, Outage, Outcome};
use rota_host_sim::world::{World, WorldOptions};
use std::path::Path;

fn simple_world() -> World {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../worlds/thesis-simple.toml");
    World::load(&path, &WorldOptions::default()).expect("world loads")
}

fn spec(world: &World, faults: Vec<Outage>) -> MissionSpec {
    MissionSpec {
        start: world.start().expect("start"),
        goal: world.goal().expect("goal"),
        planner: PlannerKind::Clearway,
        noise: NoiseModel::None,
        seed: 0,
        max_sim_time_s: 120.0,
        goal_as_latlon: true,
        progress: false,
        faults,
        base: Default::default(),
    }
}

#[test]
fn fault_specs_parse_and_bad_ones_are_refused() {
    let f = Outage::parse_list("urg:4-6,gp9:9-10.5").unwrap();
    assert_eq!(f.len(), 2);
    assert_eq!(f[0].link, FaultLink::Urg);
    assert_eq!((f[1].from_s, f[1].to_s), (9.0, 10.5));
    for bad in ["urg:6-4", "lidar:1-2", "urg:1", "gp9:a-b", "urg:-1-2"] {
        assert!(Outage::parse_list(bad).is_err(), "{bad}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn the_loop_never_commands_motion_on_stale_data(
        urg in any::<bool>(),
        from_s in 1.0f64..10.0,
        length_s in 0.4f64..3.0,
    ) {
        let world = simple_world();
        let link = if urg { FaultLink::Urg } else { FaultLink::Gp9 };
        let outage = Outage { link, from_s, to_s: from_s + length_s, value: 0.0 };
        let r = run_mission(&world, &spec(&world, vec![outage]), None);
        prop_assert_eq!(r.max_speed_in_outage_m_s, 0.0, "moved during {:?}", outage);
        prop_assert!(r.fault_cycles > 0);
        prop_assert_eq!(r.collisions, 0);
        prop_assert_eq!(r.outcome, Outcome::Reached, "did not resume after {:?}", outage);
    }
}

#[test]
fn a_blip_shorter_than_the_timeout_is_ridden_through() {
    let world = simple_world();
    let outage = Outage {
        link: FaultLink::Gp9,
        from_s: 5.0,
        to_s: 5.15,
        value: 0.0,
    };
    let r = run_mission(&world, &spec(&world, vec![outage]), None);
    assert_eq!(r.outcome, Outcome::Reached);
    assert_eq!(r.fault_cycles, 0);
}

/// Runs the simple world with `faults` and checks the mission still ends at the goal, untouched.
fn reaches_despite(faults: &str) -> rota_host_sim::runner::MissionResult {
    let world = simple_world();
    let r = run_mission(
        &world,
        &spec(&world, Outage::parse_list(faults).expect("fault spec")),
        None,
    );
    assert_eq!(r.outcome, Outcome::Reached, "{faults}: {:?}", r.outcome);
    assert_eq!(r.collisions, 0, "{faults}");
    // Not "arrived" metres away on a corrupted estimate: at the goal.
    assert!(r.final_error_m < 0.1, "{faults}: {} m off", r.final_error_m);
    r
}

#[test]
fn a_gps_fix_at_1e20_m_is_refused_and_costs_nothing() {
    // One fix, and then two seconds of them. Before, one such fix made the planner walk a
    // 1e20 m segment in 2 cm steps for ever.
    for faults in ["gpsfix:5-5.05=1e20", "gpsfix:5-7=1e20"] {
        let r = reaches_despite(faults);
        assert!(r.estimator.fix_rejects > 0, "{faults}");
    }
}

#[test]
fn a_gps_fix_at_1e4_m_is_refused() {
    for faults in ["gpsfix:5-5.05=1e4", "gpsfix:5-7=1e4"] {
        let r = reaches_despite(faults);
        assert!(r.estimator.fix_rejects > 0, "{faults}");
    }
}

#[test]
fn wheel_statuses_with_random_encoder_ticks_do_not_move_the_estimate() {
    for faults in ["ticks:5-5.01", "ticks:4-6"] {
        reaches_despite(faults);
    }
}

#[test]
fn wrong_data_faults_parse() {
    let f = Outage::parse_list("gpsfix:1-2=1e20,ticks:3-4").unwrap();
    assert_eq!(f[0].link, FaultLink::GpsFix);
    assert_eq!(f[0].value, 1e20);
    assert_eq!(f[1].link, FaultLink::WheelTicks);
    for bad in ["gpsfix:1-2", "ticks:1-2=3", "gpsfix:1-2=x"] {
        assert!(Outage::parse_list(bad).is_err(), "{bad}");
    }
}

#[test]
fn a_gp9_silent_at_power_up_is_configured_once_it_speaks() {
    // Three 100 ms attempts fail while it is silent; the driver tries again by itself.
    for faults in ["gp9:0-0.5", "gp9:0-3"] {
        reaches_despite(faults);
    }
}

#[test]
fn the_mission_starts_only_once_the_base_has_come_up() {
    // The simulated wheels start uncommutated: start-up turns them for a while, setpoints are
    // ignored meanwhile, so the mission's start pose and first route wait for `Ready`.
    let world = simple_world();
    let r = run_mission(&world, &spec(&world, Vec::new()), None);
    let ready = r.base_ready_s.expect("the base came up");
    let start = r.mission_start_s.expect("the mission started");
    assert!(ready > 0.1, "commutation took {ready} s");
    assert!(
        start >= ready,
        "mission at {start} s, base ready at {ready} s"
    );
    assert_eq!(r.outcome, Outcome::Reached);
}
