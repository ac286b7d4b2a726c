//! The whole firmware at small capacities (issue #11): a 201 x 201 fine grid and its 51 x 51
//! planning grid instead of the deployed 1001 x 1001 and 251 x 251, clearway at that size, on a
//! small world, through the same lockstep runner as every other mission.

use rota_firmware::plan::PlannerKind;
use rota_host_sim::runner::{run_mission_sized, MissionSpec, Outcome};
use rota_host_sim::world::{World, WorldFormat, WorldOptions};

/// A 3 x 3 m room split by a wall with a 0.7 m doorway in its east half.
fn room_with_doorway() -> World {
    let text = "bounds = [-1.5, -1.5, 1.5, 1.5]\n\
                start = [-0.8, -0.8, 1.5707963267948966]\n\
                goal = [-0.8, 0.8]\n\
                [[wall]]\npoints = [[-1.5, 0.0], [0.2, 0.0]]\nthickness = 0.1\n\
                [[wall]]\npoints = [[0.9, 0.0], [1.5, 0.0]]\nthickness = 0.1\n";
    World::parse(text, WorldFormat::Scene, &WorldOptions::default()).expect("world parses")
}

#[test]
fn a_small_capacity_firmware_goes_through_a_doorway_to_the_goal() {
    let world = room_with_doorway();
    let spec = MissionSpec {
        max_sim_time_s: 200.0,
        ..MissionSpec::new(
            world.start().expect("start"),
            world.goal().expect("goal"),
            PlannerKind::Clearway,
        )
    };
    let r = run_mission_sized::<201, 201, 51, 51>(&world, &spec);
    assert_eq!(r.outcome, Outcome::Reached, "{:?}", r.outcome);
    assert_eq!(r.collisions, 0);
    assert!(r.final_error_m <= 0.08, "final error {} m", r.final_error_m);
    // The small map: the 3 m room over 200 cells, so 1.5 cm cells, not the deployed 1 cm.
    assert!(
        (r.map_cell_m - 0.015).abs() < 1e-6,
        "cell {} m",
        r.map_cell_m
    );
    assert!(r.map_occupied_cells > 100, "{} cells", r.map_occupied_cells);
    // The wall is between start and goal: the robot went round through the doorway (x 0.2..0.9).
    assert!(
        r.trajectory.iter().any(|&(x, y)| y.abs() < 0.05 && x > 0.2),
        "never crossed the wall line in the doorway"
    );
}
