//! The simulated world's truth is not the firmware's: a firmware that lies about the robot is
//! caught by the simulation, and the firmware's geodesy agrees with the world's own.

use rota_firmware::drivers::gp9::{latlon_to_north_east, north_east_to_latlon, GeoPoint};
use rota_firmware::geometry::Footprint;
use rota_firmware::plan::PlannerKind;
use rota_host_sim::noise::NoiseModel;
use rota_host_sim::rig::{FirmwareSetup, MissionSpec, DEFAULT_HOME};
use rota_host_sim::runner::{run_mission_with, MissionResult};
use rota_host_sim::truth::geodesy::{latlon_at, north_east_of};
use rota_host_sim::world::{World, WorldFormat, WorldOptions};
use std::path::Path;

/// A wall across the world with a 0.375 m gap: 5 mm narrower than the youBot's 0.38 m body, room
/// enough for a body 0.1 m narrower with the planner's 2 cm margin on each side and its 4 cm
/// planning cells (the lie gets through for gaps from 0.372 m to 0.379 m).
const NARROW_GAP: &str = r#"
name = "narrow gap"
bounds = [-3.0, -3.0, 3.0, 3.0]
start = [0.0, -1.5, 1.5707963267948966]
goal = [0.0, 1.5]

[[wall]]
name = "west part"
points = [[-3.0, 0.0], [-0.1875, 0.0]]
thickness = 0.1

[[wall]]
name = "east part"
points = [[0.1875, 0.0], [3.0, 0.0]]
thickness = 0.1
"#;

fn through_the_gap(footprint: Footprint) -> MissionResult {
    let world = World::parse(NARROW_GAP, WorldFormat::Scene, &WorldOptions::default())
        .expect("the world parses");
    let spec = MissionSpec {
        start: world.start().expect("start"),
        goal: world.goal().expect("goal"),
        planner: PlannerKind::Clearway,
        noise: NoiseModel::None,
        seed: 1,
        max_sim_time_s: 120.0,
        goal_as_latlon: true,
        progress: false,
        faults: Vec::new(),
        base: Default::default(),
    };
    let setup = FirmwareSetup {
        footprint,
        ..FirmwareSetup::default()
    };
    run_mission_with(&world, &spec, None, &setup)
}

#[test]
fn a_firmware_that_thinks_the_robot_5_cm_smaller_is_caught_touching() {
    let lie = Footprint {
        half_length_m: Footprint::YOUBOT.half_length_m - 0.05,
        half_width_m: Footprint::YOUBOT.half_width_m - 0.05,
    };
    let lied = through_the_gap(lie);
    assert!(
        lied.collisions > 0,
        "{:?} {:?}",
        lied.outcome,
        lied.final_pose
    );

    let truthful = through_the_gap(Footprint::YOUBOT);
    assert_eq!(truthful.collisions, 0, "{:?}", truthful.outcome);
    assert!(truthful.min_clearance_m > 0.0);
    // It does not fit: the true firmware must not pretend to have got there.
    assert!(truthful.final_pose.y < 0.0, "{:?}", truthful.final_pose);
}

/// Largest distance between where the world puts a point and where the firmware's conversion
/// puts it, over the corners and centre of `bounds` around `home`, metres.
fn worst_disagreement_m(home: GeoPoint, [x0, y0, x1, y1]: [f64; 4]) -> f64 {
    let mut worst: f64 = 0.0;
    let points = [
        (x0, y0),
        (x0, y1),
        (x1, y0),
        (x1, y1),
        ((x0 + x1) / 2.0, (y0 + y1) / 2.0),
    ];
    for (east, north) in points {
        // The emulated GP9 reports the world's latitude/longitude; the firmware reads metres.
        let (n, e) = latlon_to_north_east(home, latlon_at(home, north, east));
        worst = worst.max((n - north).hypot(e - east));
        // A goal given as latitude/longitude: the firmware places it, the world measures it.
        let (n, e) = north_east_of(home, north_east_to_latlon(home, north, east));
        worst = worst.max((n - north).hypot(e - east));
    }
    worst
}

#[test]
fn the_firmwares_geodesy_agrees_with_the_worlds_over_every_world() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../worlds");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("worlds/")
        .chain(std::fs::read_dir(dir.join("generated")).expect("worlds/generated/"))
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    for path in files {
        let world = World::load(&path, &WorldOptions::default()).expect("world loads");
        let home = world
            .gp9_home()
            .map(|(lat_deg, lon_deg)| GeoPoint { lat_deg, lon_deg })
            .unwrap_or(DEFAULT_HOME);
        let d = worst_disagreement_m(home, world.bounds());
        assert!(d < 0.002, "{}: {d} m", path.display());
    }
    // Worlds a few hundred metres across, far north, on the equator, at the antimeridian.
    for (lat_deg, lon_deg) in [
        (69.65, 18.96),
        (0.0, 32.5),
        (-16.5, 179.999),
        (38.75, -9.125),
    ] {
        let d = worst_disagreement_m(
            GeoPoint { lat_deg, lon_deg },
            [-250.0, -250.0, 250.0, 250.0],
        );
        assert!(d < 0.002, "({lat_deg}, {lon_deg}): {d} m");
    }
}
