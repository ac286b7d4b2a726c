//! `world::mission`: which starts, goals and cell sizes a world refuses, and why.

use rota_host_sim::world::mission::{check_mission, check_options, MissionError};
use rota_host_sim::world::{Pose, World, WorldFormat, WorldOptions};

/// A 10 x 10 m room with one 1 x 2 m box centred at (0.5, 2.5).
fn room() -> World {
    let text = "bounds = [-5.0, -5.0, 5.0, 5.0]\n\
                [[box]]\ncentre = [0.5, 2.5]\nsize = [1.0, 2.0]\n";
    World::parse(text, WorldFormat::Scene, &WorldOptions::default()).unwrap()
}

fn pose(x: f64, y: f64, theta: f64) -> Pose {
    Pose { x, y, theta }
}

#[test]
fn a_free_start_and_goal_pass() {
    assert_eq!(
        check_mission(&room(), pose(3.5, 2.0, 0.0), Some((-2.0, 3.0))),
        Ok(())
    );
    // No goal (serve without one) checks the start only.
    assert_eq!(check_mission(&room(), pose(3.5, 2.0, 0.0), None), Ok(()));
}

#[test]
fn the_start_must_be_inside_and_clear_for_the_whole_footprint() {
    let w = room();
    assert!(matches!(
        check_mission(&w, pose(6.0, 0.0, 0.0), None),
        Err(MissionError::StartOutside { .. })
    ));
    for p in [
        pose(0.5, 2.5, 0.0),  // centre in the box
        pose(1.2, 2.5, 0.0),  // centre free, rear 0.29 m back reaches the box's face at x = 1
        pose(4.8, 0.0, 0.0),  // nose through the bounds at x = 5
        pose(0.0, 4.85, 0.0), // side (0.19 m) through the bounds at y = 5
    ] {
        assert!(
            matches!(
                check_mission(&w, p, None),
                Err(MissionError::StartBlocked { .. })
            ),
            "{p:?}"
        );
    }
    // Facing east 0.4 m below the top wall the 0.19 m half-width fits; facing north at 0.25 m
    // below it the 0.29 m half-length does not.
    assert_eq!(check_mission(&w, pose(0.0, 4.6, 0.0), None), Ok(()));
    assert!(check_mission(&w, pose(0.0, 4.75, std::f64::consts::FRAC_PI_2), None).is_err());
    assert!(matches!(
        check_mission(&w, pose(f64::NAN, 0.0, 0.0), None),
        Err(MissionError::NotFinite("start"))
    ));
}

#[test]
fn the_goal_must_be_inside_the_world_and_not_in_an_obstacle() {
    let w = room();
    let start = pose(3.5, 2.0, 0.0);
    assert!(matches!(
        check_mission(&w, start, Some((-2.0, 13.0))),
        Err(MissionError::GoalOutside { .. })
    ));
    assert!(matches!(
        check_mission(&w, start, Some((0.5, 2.5))),
        Err(MissionError::GoalBlocked { .. })
    ));
    assert!(matches!(
        check_mission(&w, start, Some((f64::INFINITY, 0.0))),
        Err(MissionError::NotFinite("goal"))
    ));
    // Next to the box is a goal (reaching it is the planner's business).
    assert_eq!(check_mission(&w, start, Some((1.05, 2.5))), Ok(()));
}

#[test]
fn a_cell_size_only_for_map_worlds_and_within_range() {
    let with = |m| WorldOptions {
        cell_size_m: Some(m),
        bounds: None,
    };
    assert_eq!(check_options(WorldFormat::MovingAi, &with(0.05)), Ok(()));
    assert_eq!(
        check_options(WorldFormat::Scene, &WorldOptions::default()),
        Ok(())
    );
    assert_eq!(
        check_options(WorldFormat::Scene, &with(0.05)),
        Err(MissionError::CellSizeNotApplicable)
    );
    assert_eq!(
        check_options(WorldFormat::Cylinders, &with(0.05)),
        Err(MissionError::CellSizeNotApplicable)
    );
    for m in [1e-9, 100.0, f64::NAN] {
        assert!(
            matches!(
                check_options(WorldFormat::MovingAi, &with(m)),
                Err(MissionError::CellSizeOutOfRange(_))
            ),
            "{m}"
        );
    }
}

#[test]
fn the_shipped_worlds_missions_pass() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../worlds");
    let mut checked = 0;
    for sub in ["", "generated"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().and_then(|e| e.to_str()) != Some("toml") {
                continue;
            }
            let w = World::load(&p, &WorldOptions::default()).unwrap();
            let start = w.start().expect("shipped worlds carry a start");
            assert_eq!(
                check_mission(&w, start, w.goal()),
                Ok(()),
                "{}",
                p.display()
            );
            checked += 1;
        }
    }
    assert!(checked >= 10, "{checked} worlds");
}
