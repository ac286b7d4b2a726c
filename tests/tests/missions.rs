//! End-to-end missions: emulated bytes in, wheel commands out, the simulated youBot moving, for
//! both planners on the thesis's three worlds and on the worlds that exercise what matters.

use rota_firmware::plan::PlannerKind;
use rota_host_sim::noise::NoiseModel;
use rota_host_sim::rig::FirmwareSetup;
use rota_host_sim::runner::{run_mission, run_mission_with, MissionResult, MissionSpec, Outcome};
use rota_host_sim::world::{World, WorldOptions};
use std::path::Path;

fn mission(world: &str, planner: PlannerKind, noise: NoiseModel, seed: u64) -> MissionResult {
    mission_with(world, planner, noise, seed, &FirmwareSetup::default())
}

/// [`mission`] with a firmware told `setup`.
fn mission_with(
    world: &str,
    planner: PlannerKind,
    noise: NoiseModel,
    seed: u64,
    setup: &FirmwareSetup,
) -> MissionResult {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../worlds")
        .join(world);
    let w = World::load(&path, &WorldOptions::default()).expect("world loads");
    let spec = MissionSpec {
        start: w.start().expect("start"),
        goal: w.goal().expect("goal"),
        planner,
        noise,
        seed,
        max_sim_time_s: 400.0,
        goal_as_latlon: true,
        progress: false,
        faults: Vec::new(),
        base: Default::default(),
    };
    run_mission_with(&w, &spec, None, setup)
}

fn assert_reached(r: &MissionResult, what: &str) {
    assert_eq!(r.outcome, Outcome::Reached, "{what}: {:?}", r.outcome);
    assert_eq!(r.collisions, 0, "{what}");
    assert!(
        r.final_error_m <= 0.08,
        "{what}: final error {}",
        r.final_error_m
    );
    assert!(r.min_clearance_m > 0.0, "{what}");
}

fn assert_impossible_and_home(r: &MissionResult, what: &str) {
    assert_eq!(r.outcome, Outcome::Impossible, "{what}: {:?}", r.outcome);
    assert!(r.declared_impossible && r.returned_to_start, "{what}");
    assert_eq!(r.collisions, 0, "{what}");
}

#[test]
fn clearway_on_the_thesis_worlds() {
    assert_reached(
        &mission(
            "thesis-simple.toml",
            PlannerKind::Clearway,
            NoiseModel::None,
            0,
        ),
        "simple",
    );
    assert_reached(
        &mission(
            "thesis-complex.toml",
            PlannerKind::Clearway,
            NoiseModel::None,
            0,
        ),
        "complex",
    );
    assert_impossible_and_home(
        &mission(
            "thesis-impossible.toml",
            PlannerKind::Clearway,
            NoiseModel::None,
            0,
        ),
        "impossible",
    );
}

#[test]
fn thesis_planner_reproduces_the_thesis_outcomes() {
    let simple = mission(
        "thesis-simple.toml",
        PlannerKind::Thesis,
        NoiseModel::None,
        0,
    );
    assert_reached(&simple, "simple");
    let complex = mission(
        "thesis-complex.toml",
        PlannerKind::Thesis,
        NoiseModel::None,
        0,
    );
    assert_reached(&complex, "complex");
    // It backtracked: more tree nodes than one straight detour needs.
    let nodes = complex
        .markers
        .iter()
        .filter(|(_, k)| *k != rota_firmware::plan::MarkerKind::Waypoint)
        .count();
    assert!(nodes >= 4, "complex tree has {nodes} nodes");
    assert_impossible_and_home(
        &mission(
            "thesis-impossible.toml",
            PlannerKind::Thesis,
            NoiseModel::None,
            0,
        ),
        "impossible",
    );
}

#[test]
fn the_half_metre_doorway_separates_the_planners() {
    assert_reached(
        &mission("doorway.toml", PlannerKind::Clearway, NoiseModel::None, 0),
        "clearway doorway",
    );
    let thesis = mission("doorway.toml", PlannerKind::Thesis, NoiseModel::None, 0);
    assert_ne!(thesis.outcome, Outcome::Reached);
    assert_eq!(thesis.collisions, 0);
}

#[test]
fn clearway_reaches_dead_ends_forests_and_goals_beyond_laser_range() {
    for w in ["dead-ends.toml", "cylinder-forest.toml", "long-wall.toml"] {
        assert_reached(&mission(w, PlannerKind::Clearway, NoiseModel::None, 0), w);
    }
}

#[test]
fn datasheet_noise_never_leads_to_contact() {
    for seed in [2, 3] {
        let r = mission(
            "thesis-complex.toml",
            PlannerKind::Clearway,
            NoiseModel::Datasheet,
            seed,
        );
        assert_eq!(r.collisions, 0, "seed {seed}");
        // The goal is only known through a GPS with 2.5 m CEP: it is reached in the GPS's frame.
        assert_eq!(r.outcome, Outcome::Reached, "seed {seed}: {:?}", r.outcome);
        assert!(r.final_error_m < 4.0, "seed {seed}: {}", r.final_error_m);
    }
}

#[test]
fn same_world_goal_and_seed_give_the_same_mission() {
    let a = mission(
        "thesis-simple.toml",
        PlannerKind::Clearway,
        NoiseModel::Datasheet,
        5,
    );
    let b = mission(
        "thesis-simple.toml",
        PlannerKind::Clearway,
        NoiseModel::Datasheet,
        5,
    );
    assert_eq!(a.cycles, b.cycles);
    assert_eq!(a.trajectory, b.trajectory);
    assert_eq!(a.map_occupied, b.map_occupied);
    assert_eq!(a.final_pose, b.final_pose);
    let c = mission(
        "thesis-simple.toml",
        PlannerKind::Clearway,
        NoiseModel::Datasheet,
        6,
    );
    assert_ne!(a.trajectory, c.trajectory, "another seed, another run");
}

#[test]
fn barn_cylinder_world_is_reached() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/barn/world_0_cylinders.csv");
    let w = World::load(
        &path,
        &WorldOptions {
            cell_size_m: None,
            bounds: Some([-4.5, 0.0, 0.0, 14.0]),
        },
    )
    .expect("BARN world loads");
    let spec = MissionSpec {
        start: rota_host_sim::world::Pose {
            x: -2.0,
            y: 3.0,
            theta: std::f64::consts::FRAC_PI_2,
        },
        goal: (-2.0, 13.0),
        planner: PlannerKind::Clearway,
        noise: NoiseModel::None,
        seed: 0,
        max_sim_time_s: 400.0,
        goal_as_latlon: true,
        progress: false,
        faults: Vec::new(),
        base: Default::default(),
    };
    assert_reached(&run_mission(&w, &spec, None), "barn world_0");
}

#[test]
fn a_thin_wall_end_and_a_narrow_gap_are_passed_without_contact() {
    for w in ["thin-wall.toml", "wedge.toml"] {
        assert_reached(&mission(w, PlannerKind::Clearway, NoiseModel::None, 0), w);
        for seed in 1..=3 {
            let r = mission(w, PlannerKind::Clearway, NoiseModel::Datasheet, seed);
            assert_eq!(r.collisions, 0, "{w} seed {seed}");
            // A verdict, never a timeout: at the goal, or at the nearest reachable point to where
            // the GPS puts it.
            assert!(
                matches!(r.outcome, Outcome::Reached | Outcome::NearGoal),
                "{w} seed {seed}: {:?}",
                r.outcome
            );
        }
    }
}

#[test]
fn harsh_noise_never_leads_to_contact() {
    for (w, seed) in [
        ("thesis-complex.toml", 1),
        ("cylinder-forest.toml", 2),
        ("thin-wall.toml", 3),
    ] {
        let r = mission(w, PlannerKind::Clearway, NoiseModel::Harsh, seed);
        assert_eq!(r.collisions, 0, "{w} seed {seed}: {:?}", r.outcome);
        assert_ne!(r.outcome, Outcome::Timeout, "{w} seed {seed}");
    }
}

#[test]
fn harsh_noise_an_unreachable_gps_goal_is_declared_and_the_robot_gets_home() {
    // Harsh noise, seed 1: the GPS puts the goal of this office world 12 m off, outside the
    // world. With the stand-in sought only within the goal's 10 m uncertainty (the planner
    // before `goal_search_radius_m`), no reachable point lies there and the goal is impossible;
    // the robot drives back through the offices. 1 % of the URG's steps are spurious short
    // returns, which used to enter the map as phantom cells that closed a door behind the robot,
    // and it then stood idle in `Returning` until the time cap. Now the map takes only confirmed
    // returns, the safety check lets the newest scan overrule map cells it sees past, and where
    // the planner still finds no way back the robot retraces its driven path.
    let within_uncertainty = FirmwareSetup {
        goal_search_radius_m: Some(0.0),
        ..FirmwareSetup::default()
    };
    let r = mission_with(
        "generated/office-1.toml",
        PlannerKind::Clearway,
        NoiseModel::Harsh,
        1,
        &within_uncertainty,
    );
    assert_eq!(r.collisions, 0);
    assert_eq!(r.outcome, Outcome::Impossible);
    assert!(r.returned_to_start, "ended at {} s", r.sim_time_s);
    // With the GPS's 99.9 % radius (15.8 m under harsh noise) the world is within reach of the
    // GPS goal: not impossible, a verdict of another kind, and untouched.
    let r = mission(
        "generated/office-1.toml",
        PlannerKind::Clearway,
        NoiseModel::Harsh,
        1,
    );
    assert_eq!(r.collisions, 0);
    assert_ne!(r.outcome, Outcome::Impossible);
    assert_ne!(r.outcome, Outcome::Timeout, "ended at {} s", r.sim_time_s);
    // The walled-in office, same seed: this test's mission until the map's surface estimates
    // (650b2e9) showed the west room's wall reachable within the goal's 12 m uncertainty; the
    // robot now seeks the reachable point nearest the GPS goal there and ends wedged against
    // the wall (`stuck`, a verdict of its own), untouched.
    let r = mission(
        "generated/office-walled-1.toml",
        PlannerKind::Clearway,
        NoiseModel::Harsh,
        1,
    );
    assert_eq!(r.collisions, 0);
    assert_ne!(r.outcome, Outcome::Timeout, "ended at {} s", r.sim_time_s);
}
