//! The default planner on synthetic maps: doorways, dead ends, walled-in goals, and the property
//! that a planned route never comes closer to a known obstacle than the pass radius.

mod common;

use common::{big_stack, maps, maps_with, observe, Aabb};
use proptest::prelude::*;
use rota_firmware::geometry::{Point2, Pose2};
use rota_firmware::map::{ClearanceGrid, OccupancyGrid};
use rota_firmware::plan::clearway::{ClearwayConfig, ClearwayPlanner};
use rota_firmware::plan::{Decision, MapView, Planner};

fn walls_with_door(door_centre: f32, door_width: f32) -> Vec<Aabb> {
    let half = door_width / 2.0;
    vec![
        Aabb::new(-5.0, -0.05, door_centre - half, 0.05),
        Aabb::new(door_centre + half, -0.05, 5.0, 0.05),
    ]
}

fn planner() -> Box<ClearwayPlanner> {
    Box::new(ClearwayPlanner::new(ClearwayConfig::default()))
}

/// The decision `p` comes to on this map and pose: its steps until it is no longer busy with a
/// search spread over steps (as the loop calls it, cycle after cycle).
fn settle(p: &mut ClearwayPlanner, view: &MapView<'_>, pose: &Pose2) -> Decision {
    let limit = usize::from(ClearwayConfig::default().search_slices) * 3;
    for _ in 0..limit {
        let d = p.step(view, pose);
        if !p.busy() {
            return d;
        }
        assert_eq!(d, Decision::Hold, "a busy planner holds the robot");
    }
    panic!("still busy after {limit} steps");
}

/// x where the polyline from `start` through `route` crosses y = 0.
fn crossing_x(start: Point2, route: &[Point2]) -> Option<f32> {
    let mut a = start;
    for &b in route {
        if (a.y < 0.0) != (b.y < 0.0) {
            let t = -a.y / (b.y - a.y);
            return Some(a.x + t * (b.x - a.x));
        }
        a = b;
    }
    None
}

#[test]
fn unknown_space_counts_as_free() {
    big_stack(|| {
        let (grid, clearance) = maps();
        let mut p = planner();
        let start = Point2::new(0.0, -3.0);
        let goal = Point2::new(-2.0, 3.0);
        p.begin(start, goal);
        let view = MapView {
            grid: &grid,
            clearance: &clearance,
        };
        let d = settle(&mut p, &view, &Pose2::new(start.x, start.y, 1.57));
        assert_eq!(
            d,
            Decision::Drive {
                target: goal,
                returning: false
            }
        );
        assert!(!p.impossible_declared());
    });
}

#[test]
fn passes_a_half_metre_doorway_through_its_middle() {
    big_stack(|| {
        let (mut grid, mut clearance) = maps();
        let boxes = walls_with_door(1.0, 0.5);
        let start = Pose2::new(0.0, -2.0, core::f32::consts::FRAC_PI_2);
        for pose in [
            start,
            Pose2::new(1.0, -1.0, 1.57),
            Pose2::new(-1.0, -1.0, 1.2),
        ] {
            observe(&mut grid, &mut clearance, &boxes, &pose);
        }
        assert!(grid.occupied_count() > 500);
        let mut p = planner();
        p.begin(start.position, Point2::new(0.0, 2.0));
        let view = MapView {
            grid: &grid,
            clearance: &clearance,
        };
        let d = settle(&mut p, &view, &start);
        assert!(
            matches!(
                d,
                Decision::Drive {
                    returning: false,
                    ..
                }
            ),
            "{d:?}"
        );
        let x = crossing_x(start.position, p.route()).expect("route crosses the wall line");
        assert!((x - 1.0).abs() < 0.05, "crosses at x = {x}");
        assert!(!p.impossible_declared());
    });
}

#[test]
fn a_walled_in_goal_is_impossible_and_the_robot_heads_home() {
    big_stack(|| {
        let (mut grid, mut clearance) = maps();
        // A closed square room around the goal (0, 2).
        let boxes = vec![
            Aabb::new(-1.0, 1.0, 1.0, 1.1),
            Aabb::new(-1.0, 2.9, 1.0, 3.0),
            Aabb::new(-1.1, 1.0, -1.0, 3.0),
            Aabb::new(1.0, 1.0, 1.1, 3.0),
        ];
        let start = Pose2::new(0.0, -1.0, core::f32::consts::FRAC_PI_2);
        let mut p = planner();
        p.begin(start.position, Point2::new(0.0, 2.0));
        // Walk around the room, re-planning on every scan, as the loop would.
        let tour = [
            start,
            Pose2::new(2.0, 0.0, 2.0),
            Pose2::new(2.5, 2.0, 2.6),
            Pose2::new(2.0, 4.0, -2.5),
            Pose2::new(0.0, 4.2, -1.57),
            Pose2::new(-2.0, 4.0, -0.7),
            Pose2::new(-2.5, 2.0, -0.3),
            Pose2::new(-2.0, 0.0, 0.9),
        ];
        let mut declared_at = None;
        for (i, pose) in tour.iter().enumerate() {
            observe(&mut grid, &mut clearance, &boxes, pose);
            let view = MapView {
                grid: &grid,
                clearance: &clearance,
            };
            let d = settle(&mut p, &view, pose);
            if p.impossible_declared() {
                declared_at = Some(i);
                assert_eq!(
                    d,
                    Decision::Drive {
                        target: *p.route().first().unwrap(),
                        returning: true
                    }
                );
                assert_eq!(*p.route().last().unwrap(), start.position);
                break;
            }
            assert!(matches!(
                d,
                Decision::Drive {
                    returning: false,
                    ..
                }
            ));
        }
        // Not before the enclosure has been seen all round.
        assert!(declared_at.is_some_and(|i| i >= 3), "{declared_at:?}");
    });
}

/// Maps of a closed room around (0, 2), from (-1, 1) to (1, 3), seen all round (from outside).
fn seen_room() -> (Box<OccupancyGrid>, Box<ClearanceGrid>) {
    let (mut grid, mut clearance) = maps();
    let boxes = vec![
        Aabb::new(-1.0, 1.0, 1.0, 1.1),
        Aabb::new(-1.0, 2.9, 1.0, 3.0),
        Aabb::new(-1.1, 1.0, -1.0, 3.0),
        Aabb::new(1.0, 1.0, 1.1, 3.0),
    ];
    for pose in [
        Pose2::new(2.5, 2.0, 2.6),
        Pose2::new(0.0, 4.2, -1.57),
        Pose2::new(-2.5, 2.0, -0.3),
        Pose2::new(0.0, -1.0, 1.57),
    ] {
        observe(&mut grid, &mut clearance, &boxes, &pose);
    }
    (grid, clearance)
}

#[test]
fn a_search_flooding_the_whole_grid_is_spread_over_steps_and_decides_as_one_step_would() {
    big_stack(|| {
        // The walled-in goal's room, seen all round: no route, so the search floods every cell
        // the robot can reach (the whole grid but the room: unknown space is free).
        let (grid, clearance) = seen_room();
        let view = MapView {
            grid: &grid,
            clearance: &clearance,
        };
        let start = Pose2::new(0.0, -1.0, core::f32::consts::FRAC_PI_2);
        let goal = Point2::new(0.0, 2.0);
        let mut whole = Box::new(ClearwayPlanner::new(ClearwayConfig {
            search_slices: 1,
            ..ClearwayConfig::default()
        }));
        whole.begin(start.position, goal);
        let at_once = whole.step(&view, &start);
        assert!(!whole.busy());
        assert!(whole.impossible_declared());
        assert!(matches!(
            at_once,
            Decision::Drive {
                returning: true,
                ..
            }
        ));
        assert!(whole.stats().last_expanded > 0);

        let mut sliced = planner();
        sliced.begin(start.position, goal);
        let slices = ClearwayConfig::default().search_slices;
        let mut steps = 0;
        let decision = loop {
            let d = sliced.step(&view, &start);
            steps += 1;
            if !sliced.busy() {
                break d;
            }
            assert_eq!(d, Decision::Hold);
            assert!(
                !sliced.impossible_declared(),
                "not before the flood is over"
            );
        };
        // The flood of (almost) the whole grid needs more than one slice and at most the
        // configured number (the way back home is short and fits in the last one's remainder or
        // one more).
        assert!(steps > 1, "{steps}");
        assert!(steps <= usize::from(slices) + 1, "{steps}");
        assert_eq!(decision, at_once);
        assert_eq!(sliced.route(), whole.route());
        assert!(sliced.impossible_declared());
        // The same search, only spread out: the same two searches, the same route.
        assert_eq!(sliced.stats().searches, whole.stats().searches);
    });
}

#[test]
fn a_search_under_way_is_dropped_by_a_new_mission() {
    big_stack(|| {
        let (grid, clearance) = seen_room();
        let view = MapView {
            grid: &grid,
            clearance: &clearance,
        };
        let start = Pose2::new(0.0, -1.0, core::f32::consts::FRAC_PI_2);
        let mut p = planner();
        p.begin(start.position, Point2::new(0.0, 2.0));
        assert_eq!(p.step(&view, &start), Decision::Hold);
        assert!(p.busy());
        // A reachable goal now: the old flood must not answer for it.
        let goal = Point2::new(3.0, -1.0);
        p.begin(start.position, goal);
        assert!(!p.busy());
        assert_eq!(
            settle(&mut p, &view, &start),
            Decision::Drive {
                target: goal,
                returning: false
            }
        );
        assert!(!p.impossible_declared());
    });
}

#[test]
fn arrival_is_reported_within_the_goal_tolerance() {
    big_stack(|| {
        let (grid, clearance) = maps();
        let mut p = planner();
        p.begin(Point2::new(0.0, 0.0), Point2::new(1.0, 1.0));
        let view = MapView {
            grid: &grid,
            clearance: &clearance,
        };
        assert!(matches!(
            settle(&mut p, &view, &Pose2::new(0.9, 1.0, 0.0)),
            Decision::Drive { .. }
        ));
        assert_eq!(
            settle(&mut p, &view, &Pose2::new(0.97, 1.02, 0.0)),
            Decision::Arrived
        );
    });
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Whatever boxes the robot has seen, every segment of the route it is given keeps the pass
    /// radius (0.19 m half width + margin) from every known obstacle.
    #[test]
    fn a_planned_route_never_crosses_an_inflated_cell(
        raw in prop::collection::vec((-4.0f32..4.0, -4.0f32..4.0, 0.1f32..1.5, 0.1f32..1.5), 1..8)
    ) {
        let ok = big_stack(move || {
            let start = Pose2::new(0.0, -4.2, core::f32::consts::FRAC_PI_2);
            let goal = Point2::new(0.0, 4.2);
            let boxes: Vec<Aabb> = raw
                .iter()
                .map(|&(x, y, w, h)| Aabb::new(x, y, x + w, y + h))
                .filter(|b| {
                    // Keep start and goal themselves clear.
                    let far = |p: Point2| {
                        p.x < b.min.x - 0.6 || p.x > b.max.x + 0.6 || p.y < b.min.y - 0.6 || p.y > b.max.y + 0.6
                    };
                    far(start.position) && far(goal)
                })
                .collect();
            let (mut grid, mut clearance) = maps();
            for pose in [start, Pose2::new(-2.0, -3.0, 1.2), Pose2::new(2.0, -3.0, 1.9)] {
                observe(&mut grid, &mut clearance, &boxes, &pose);
            }
            let config = ClearwayConfig::default();
            let mut p = planner();
            p.begin(start.position, goal);
            let view = MapView { grid: &grid, clearance: &clearance };
            match settle(&mut p, &view, &start) {
                Decision::Drive { .. } => {}
                other => return Err(format!("no drive: {other:?}")),
            }
            let occupied: Vec<Point2> = grid.occupied_cells().map(|c| grid.cell_centre(c)).collect();
            let mut a = start.position;
            for (i, &b) in p.route().iter().enumerate() {
                let len = a.distance(b);
                let n = (len / 0.01) as usize + 1;
                for k in 0..=n {
                    let q = a + (b - a) * (k as f32 / n as f32);
                    // The robot's own spot is exempt (it may start near an obstacle).
                    if i == 0 && q.distance(start.position) < 0.1 {
                        continue;
                    }
                    for o in &occupied {
                        // Pass radius less the planning grid's quantisation (half a 4 cm cell diagonal).
                        if o.distance(q) < config.pass_radius_m() - 0.03 {
                            return Err(format!("segment {i} point {q:?} is {} m from {o:?}", o.distance(q)));
                        }
                    }
                }
                a = b;
            }
            Ok(())
        });
        prop_assert!(ok.is_ok(), "{}", ok.unwrap_err());
    }
}

/// Maps a wall across the whole 10 m grid (y = 1.0 to 1.1 m) as seen from three poses 2 m in
/// front of it, and returns the maps and the first pose (facing the wall).
fn a_wall_across_seen_whole() -> (Box<OccupancyGrid>, Box<ClearanceGrid>, Pose2) {
    let (mut grid, mut clearance) = maps();
    let boxes = vec![Aabb::new(-5.0, 1.0, 5.0, 1.1)];
    let start = Pose2::new(0.0, -1.0, core::f32::consts::FRAC_PI_2);
    for pose in [
        start,
        Pose2::new(-2.0, -1.0, 1.2),
        Pose2::new(2.0, -1.0, 1.9),
    ] {
        observe(&mut grid, &mut clearance, &boxes, &pose);
    }
    (grid, clearance, start)
}

#[test]
fn an_unreachable_gps_goal_falls_back_to_the_nearest_reachable_point_within_its_uncertainty() {
    big_stack(|| {
        // The goal sits just behind a wall the robot sees whole: no way round it.
        let (grid, clearance, start) = a_wall_across_seen_whole();
        let goal = Point2::new(0.0, 1.5);
        let view = MapView {
            grid: &grid,
            clearance: &clearance,
        };
        // A perfect GPS: the goal is where it says, and there is no route.
        let mut strict = planner();
        strict.begin(start.position, goal);
        settle(&mut strict, &view, &start);
        assert!(strict.impossible_declared());
        // A 1 m uncertain GPS: the nearest reachable point, in front of the wall.
        let mut lenient = Box::new(ClearwayPlanner::new(ClearwayConfig {
            goal_uncertainty_m: 1.0,
            ..ClearwayConfig::default()
        }));
        lenient.begin(start.position, goal);
        let d = settle(&mut lenient, &view, &start);
        assert!(!lenient.impossible_declared(), "{d:?}");
        let end = *lenient.route().last().unwrap();
        assert!(end.distance(goal) <= 1.0 + 1e-3, "{end:?}");
        assert!(end.y < 1.0 - 0.2, "stand-in in front of the wall: {end:?}");
    });
}

#[test]
fn a_gps_goal_carried_far_past_a_wall_is_not_called_impossible_within_the_search_radius() {
    big_stack(|| {
        // The goal 1.9 m behind a wall the robot sees whole: the nearest point the body can
        // stand at, in front of the wall, is about 2.2 m from it.
        let (grid, clearance, start) = a_wall_across_seen_whole();
        let goal = Point2::new(0.0, 3.0);
        let view = MapView {
            grid: &grid,
            clearance: &clearance,
        };
        let config = |search: f32| ClearwayConfig {
            goal_uncertainty_m: 1.0,
            goal_search_radius_m: search,
            ..ClearwayConfig::default()
        };
        // The uncertainty alone (1 m) holds no reachable point: impossible.
        let mut narrow = Box::new(ClearwayPlanner::new(config(0.0)));
        narrow.begin(start.position, goal);
        settle(&mut narrow, &view, &start);
        assert!(narrow.impossible_declared());
        // A 2.5 m search radius does: the nearest reachable point, in front of the wall, and
        // the wedged-robot radius stays the uncertainty's.
        let mut wide = Box::new(ClearwayPlanner::new(config(2.5)));
        wide.begin(start.position, goal);
        let d = settle(&mut wide, &view, &start);
        assert!(!wide.impossible_declared(), "{d:?}");
        let end = *wide.route().last().unwrap();
        assert!(end.distance(goal) <= 2.5 + 1e-3, "{end:?}");
        assert!(end.distance(goal) > 2.0, "{end:?}");
        assert!(end.y < 1.0 - 0.2, "stand-in in front of the wall: {end:?}");
        assert_eq!(wide.goal_uncertainty_m(), 1.0);
        // A search radius smaller than the uncertainty changes nothing.
        let mut small = Box::new(ClearwayPlanner::new(config(0.5)));
        small.begin(start.position, goal);
        settle(&mut small, &view, &start);
        assert!(small.impossible_declared());
    });
}

#[test]
fn at_a_stand_in_the_robot_goes_the_last_centimetres_its_planning_cell_hides() {
    big_stack(|| {
        // 2.5 cm cells, 10 cm planning cells, as under GPS noise.
        let (mut grid, mut clearance) = maps_with(0.025);
        // A wall across the whole 25 m grid, its face placed so the nearest planning cell centre
        // with the body's clearance (y = 0.7625 m) has 9 cm more.
        observe_wall_across(&mut grid, &mut clearance);
        let start = Pose2::new(0.0, -1.0, core::f32::consts::FRAC_PI_2);
        let goal = Point2::new(0.0, 1.5);
        let view = MapView {
            grid: &grid,
            clearance: &clearance,
        };
        let config = ClearwayConfig {
            goal_uncertainty_m: 1.0,
            ..ClearwayConfig::default()
        };
        let mut p = Box::new(ClearwayPlanner::new(config));
        p.begin(start.position, goal);
        settle(&mut p, &view, &start);
        let stand_in = *p.route().last().unwrap();
        // Standing at the stand-in (a planning cell's centre), the robot is sent on towards the
        // goal, to a point that still keeps the body's clearance to the exact obstacle cells.
        let there = Pose2::new(stand_in.x, stand_in.y, core::f32::consts::FRAC_PI_2);
        let Decision::Drive { target, .. } = settle(&mut p, &view, &there) else {
            panic!("no last centimetres from {stand_in:?}");
        };
        assert!(
            target.distance(goal) < stand_in.distance(goal) - 0.02,
            "{target:?}"
        );
        assert!(clearance.point_clearance(target, 1.0) >= config.pass_radius_m() - 1e-3);
        assert_eq!(p.stop_point(), Some(target));
        // There, it settles: near the goal, not at it.
        let at = Pose2::new(target.x, target.y, core::f32::consts::FRAC_PI_2);
        assert!(matches!(
            settle(&mut p, &view, &at),
            Decision::NearGoal { .. }
        ));
    });
}

/// Maps a wall across the whole 25 m grid, its face at y = 1.05 m, seen whole from along it at
/// y = -1 m.
fn observe_wall_across(
    grid: &mut rota_firmware::map::OccupancyGrid,
    clearance: &mut rota_firmware::map::ClearanceGrid,
) {
    let boxes = vec![Aabb::new(-13.0, 1.05, 13.0, 1.15)];
    for x in [-12.0f32, -9.0, -6.0, -3.0, 3.0, 6.0, 9.0, 12.0, 0.0] {
        for heading in [1.2, core::f32::consts::FRAC_PI_2, 1.9] {
            observe(grid, clearance, &boxes, &Pose2::new(x, -1.0, heading));
        }
    }
}

/// Maps the wall of [`observe_wall_across`] (2.5 cm cells as under GPS noise, say) and returns
/// the highest y on x = 0 where the body's centre keeps the pass radius to the exact obstacle
/// cells, metres.
fn wall_and_standing_line(
    grid: &mut rota_firmware::map::OccupancyGrid,
    clearance: &mut rota_firmware::map::ClearanceGrid,
    config: &ClearwayConfig,
) -> f32 {
    observe_wall_across(grid, clearance);
    let mut y = 0.5f32;
    while clearance.point_clearance(Point2::new(0.0, y + 0.001), 1.0) >= config.pass_radius_m() {
        y += 0.001;
    }
    y
}

/// Where the last centimetres to a stand-in beside a wall took the robot: the goal lies
/// `beyond_m` nearer the wall than the body can stand, the robot starts from `aside_m` east of
/// the stand-in the search found. (goal, where the robot was sent last, that point's exact
/// clearance, the decision there, the planner's configuration.)
fn stand_in_beside_a_wall(
    beyond_m: f32,
    aside_m: f32,
) -> (Point2, Point2, f32, Decision, ClearwayConfig) {
    big_stack(move || {
        let (mut grid, mut clearance) = maps_with(0.025);
        let config = ClearwayConfig {
            goal_uncertainty_m: 1.0,
            ..ClearwayConfig::default()
        };
        let line = wall_and_standing_line(&mut grid, &mut clearance, &config);
        let goal = Point2::new(0.0, line + beyond_m);
        let view = MapView {
            grid: &grid,
            clearance: &clearance,
        };
        let mut p = Box::new(ClearwayPlanner::new(config));
        let start = Pose2::new(0.0, -1.0, core::f32::consts::FRAC_PI_2);
        p.begin(start.position, goal);
        settle(&mut p, &view, &start);
        let stand_in = *p.route().last().unwrap();
        let there = Pose2::new(stand_in.x + aside_m, stand_in.y, 0.0);
        let Decision::Drive { target, .. } = settle(&mut p, &view, &there) else {
            panic!("no last centimetres from {there:?}");
        };
        let settled = settle(&mut p, &view, &Pose2::new(target.x, target.y, 0.0));
        let room = clearance.point_clearance(target, 1.0);
        (goal, target, room, settled, config)
    })
}

#[test]
fn beside_a_wall_the_stand_in_slides_along_it_to_the_point_nearest_the_goal() {
    // The goal 10 cm nearer the wall than the body can stand, the robot 4 cm east of the
    // stand-in: the straight line to the goal runs into the standing line at once; the point
    // nearest the goal lies along it, right below the goal.
    let (goal, target, room, settled, config) = stand_in_beside_a_wall(0.10, 0.04);
    assert!(target.x.abs() <= 0.015, "{target:?}");
    assert!(
        (target.distance(goal) - 0.10).abs() <= 0.015,
        "{target:?}, {} m from the goal",
        target.distance(goal)
    );
    assert!(room >= config.pass_radius_m() - 1e-3);
    let Decision::NearGoal { distance_m } = settled else {
        panic!("{settled:?}");
    };
    assert!((distance_m - target.distance(goal)).abs() < 1e-4);
}

#[test]
fn a_stand_in_within_the_goal_tolerance_of_the_goal_is_an_arrival() {
    // 3 cm nearer the wall than the body can stand: the search finds no route to the goal (its
    // planning cell lacks the pass radius), but the last centimetres end within the goal's 5 cm
    // tolerance of it.
    let (goal, target, _, settled, config) = stand_in_beside_a_wall(0.03, 0.0);
    assert!(
        target.distance(goal) <= config.goal_tolerance_m,
        "{target:?}"
    );
    assert_eq!(settled, Decision::Arrived);
}
