//! End-to-end tests: a synthetic world of boxes, scans integrated into the real grid, the planner
//! stepped once per scan and the robot moved towards its target like the thesis's base.

use super::dilation::tests::{boxed_zeroed, empty_grid};
use super::tree::IMPOSSIBLE;
use super::*;
use crate::geometry::ScanRay;
use crate::geometry::URG_MOUNT;
use core::f32::consts::PI;
use std::boxed::Box;
use std::vec::Vec;

/// Axis-aligned boxes (x0, y0, x1, y1), metres.
struct World {
    boxes: Vec<(f32, f32, f32, f32)>,
    /// Cylinders (cx, cy, r), metres.
    discs: Vec<(f32, f32, f32)>,
}

impl World {
    /// Distance along the unit ray `o + t·d` to the first box, if any.
    fn cast(&self, o: Point2, d: Point2) -> Option<f32> {
        let mut best: Option<f32> = None;
        for &(x0, y0, x1, y1) in &self.boxes {
            let (mut tmin, mut tmax) = (0.0f32, f32::MAX);
            for (o, d, lo, hi) in [(o.x, d.x, x0, x1), (o.y, d.y, y0, y1)] {
                if d.abs() < 1e-9 {
                    if o < lo || o > hi {
                        tmin = f32::MAX;
                    }
                } else {
                    let (a, b) = ((lo - o) / d, (hi - o) / d);
                    tmin = tmin.max(a.min(b));
                    tmax = tmax.min(a.max(b));
                }
            }
            if tmin <= tmax && tmin > 0.0 && best.is_none_or(|b| tmin < b) {
                best = Some(tmin);
            }
        }
        for &(cx, cy, r) in &self.discs {
            let oc = o - Point2::new(cx, cy);
            let b = oc.dot(d);
            let disc = b * b - (oc.dot(oc) - r * r);
            if disc >= 0.0 {
                let t = -b - disc.sqrt();
                if t > 0.0 && best.is_none_or(|bt| t < bt) {
                    best = Some(t);
                }
            }
        }
        best
    }

    fn distance_to_boxes(&self, p: Point2) -> f32 {
        self.boxes
            .iter()
            .map(|&(x0, y0, x1, y1)| {
                let dx = (x0 - p.x).max(p.x - x1).max(0.0);
                let dy = (y0 - p.y).max(p.y - y1).max(0.0);
                (dx * dx + dy * dy).sqrt()
            })
            .chain(
                self.discs
                    .iter()
                    .map(|&(cx, cy, r)| (p.distance(Point2::new(cx, cy)) - r).max(0.0)),
            )
            .fold(f32::MAX, f32::min)
    }

    /// One URG scan (240°, 682 steps, 4 m) from the robot at `pose`, into `grid`.
    fn scan(&self, grid: &mut OccupancyGrid, pose: &Pose2) {
        let sensor = pose.compose(&URG_MOUNT);
        let rays: Vec<ScanRay> = (0..682)
            .map(|i| {
                let bearing = (-120.0 + 240.0 * i as f32 / 681.0).to_radians();
                let dir = Point2::new(1.0, 0.0).rotated(sensor.theta + bearing);
                let range = self.cast(sensor.position, dir).filter(|&r| r < 4.0);
                ScanRay {
                    beam: 0,
                    bearing_rad: bearing,
                    range_m: range,
                }
            })
            .collect();
        grid.integrate_scan(
            &sensor,
            crate::geometry::consecutive_beams(rays.into_iter()),
            4.0,
        );
    }
}

struct Run {
    /// Decisions of the steps on a scan (the last of a sliced computation's steps for it).
    decisions: Vec<Decision>,
    /// Extra steps the planner asked for while busy (the controller's cycles between scans).
    thinking_steps: usize,
    path: Vec<Point2>,
    last: Decision,
    min_clearance: f32,
}

/// Runs a mission: scan, step, clear the log (the controller's job), move at most 0.08 m.
fn run(
    world: &World,
    planner: &mut ThesisPlanner,
    start: Point2,
    goal: Point2,
    steps: usize,
) -> Run {
    run_from(world, planner, start, (goal - start).angle(), goal, steps)
}

/// [`run`] with the robot's initial heading `theta` (radians).
fn run_from(
    world: &World,
    planner: &mut ThesisPlanner,
    start: Point2,
    theta: f32,
    goal: Point2,
    steps: usize,
) -> Run {
    let mut grid = empty_grid();
    // The planner reads only the grid, but goes through the trait like the controller's call.
    let mut clearance = boxed_zeroed::<crate::map::ClearanceGrid>();
    clearance.reset(&grid);
    let mut pose = Pose2::new(start.x, start.y, theta);
    planner.begin(start, goal);
    let mut out = Run {
        decisions: Vec::new(),
        thinking_steps: 0,
        path: vec![start],
        last: Decision::Hold,
        min_clearance: f32::MAX,
    };
    for _ in 0..steps {
        world.scan(&mut grid, &pose);
        let mut d = planner.step(
            &MapView {
                grid: &grid,
                clearance: &clearance,
            },
            &pose,
        );
        grid.clear_changes();
        // A sliced computation: the controller steps again on its next cycles, no scan between,
        // the robot holding still.
        while planner.busy() {
            assert_eq!(d, Decision::Hold);
            d = planner.step(
                &MapView {
                    grid: &grid,
                    clearance: &clearance,
                },
                &pose,
            );
            out.thinking_steps += 1;
            assert!(out.thinking_steps < 1_000_000, "never done");
        }
        out.decisions.push(d);
        out.last = d;
        match d {
            Decision::Drive { target, .. } => {
                let v = target - pose.position;
                let dist = v.norm();
                if dist > 1e-6 {
                    // The thesis's base: turn in place, then a straight line, 0.08 m per scan.
                    pose.theta = v.angle();
                    pose.position = pose.position + v * (dist.min(0.08) / dist);
                }
                out.path.push(pose.position);
                out.min_clearance = out
                    .min_clearance
                    .min(world.distance_to_boxes(pose.position));
            }
            Decision::Arrived | Decision::BackAtStart | Decision::NearGoal { .. } => break,
            Decision::Hold => panic!("held at {:?}", pose.position),
        }
    }
    out
}

fn planner() -> Box<ThesisPlanner> {
    ThesisPlanner::boxed(ThesisConfig::default())
}

fn targets(run: &Run) -> Vec<Point2> {
    let mut t: Vec<Point2> = Vec::new();
    for d in &run.decisions {
        if let Decision::Drive { target, .. } = *d {
            if t.last() != Some(&target) {
                t.push(target);
            }
        }
    }
    t
}

#[test]
fn zeroed_planner_holds_until_initialised_and_a_mission_begins() {
    let grid = empty_grid();
    let mut p = boxed_zeroed::<ThesisPlanner>();
    let pose = Pose2::new(0.0, 0.0, 0.0);
    assert_eq!(p.step_grid(&grid, &pose), Decision::Hold);
    p.init(ThesisConfig::default());
    assert_eq!(p.step_grid(&grid, &pose), Decision::Hold);
    assert!(!p.busy(), "no mission, nothing to think about");
    p.begin(Point2::new(0.0, 0.0), Point2::new(1.0, 0.0));
    // The first step rebuilds the dilated map (two passes over a million cells), in slices.
    let mut d = p.step_grid(&grid, &pose);
    let mut slices = 1;
    while p.busy() {
        assert_eq!(d, Decision::Hold);
        d = p.step_grid(&grid, &pose);
        slices += 1;
    }
    assert!(slices > 1, "the default budget slices a rebuild");
    assert_eq!(
        d,
        Decision::Drive {
            target: Point2::new(1.0, 0.0),
            returning: false
        }
    );
    assert_eq!(p.name(), "thesis");
}

#[test]
fn one_box_one_detour_at_its_vertex() {
    // The thesis's simple test: one obstacle between the start and the goal (−2, 3). The box's
    // east end crosses the direct route, so its north-east corner sees both ends.
    let world = World {
        boxes: vec![(-2.0, -0.3, -0.9, 0.3)],
        discs: vec![],
    };
    let (start, goal) = (Point2::new(0.0, -3.0), Point2::new(-2.0, 3.0));
    let mut p = planner();
    let run = run(&world, &mut p, start, goal, 400);
    assert_eq!(run.last, Decision::Arrived, "{:?}", targets(&run));
    assert!(!p.impossible_declared());
    let t = targets(&run);
    // The box is in view from the first scan: one detour, then the goal.
    assert_eq!(t, [t[0], goal], "{t:?}");
    let v = t[0];
    // The north-east corner of the box dilated by 0.35 m is (−0.55, 0.65); the vertex lies just
    // beyond it (0.25 m more in x and y; the branch's direction is estimated, hence 4 cm).
    assert!(
        (v.x - -0.30).abs() < 0.04 && (v.y - 0.90).abs() < 0.04,
        "detour at {v:?}"
    );
    // A tree of two levels: the root, the chosen vertex (2,1) and its sibling (2,2).
    let tree = p.tree();
    assert_eq!(tree.depth_used(), 2);
    assert_eq!(tree.node(2, 1).unwrap().position, v);
    let sibling = tree.node(2, 2).unwrap();
    assert!(
        sibling.has_position && sibling.position.x < -2.0,
        "{sibling:?}"
    );
    assert_eq!(tree.node(1, 1).unwrap().status, super::tree::TWO_LEFT);
    // Never closer to the box than the dilation allows (one cell of rounding).
    assert!(run.min_clearance > 0.33, "{}", run.min_clearance);
    // Markers: the three nodes and the target.
    let mut kinds = Vec::new();
    p.markers(&mut |m| kinds.push(m.kind));
    assert_eq!(
        kinds.iter().filter(|k| **k == MarkerKind::TreeNode).count(),
        3
    );
    assert!(!kinds.contains(&MarkerKind::DeadNode));
}

#[test]
fn walled_in_goal_is_impossible_and_the_robot_returns_to_start() {
    // A closed room around the goal: 0.1 m thick walls, 2.4 m square.
    let (gx, gy) = (-2.0, 3.0);
    let h = 1.2;
    let world = World {
        boxes: vec![
            (gx - h, gy - h, gx + h, gy - h + 0.1),
            (gx - h, gy + h - 0.1, gx + h, gy + h),
            (gx - h, gy - h, gx - h + 0.1, gy + h),
            (gx + h - 0.1, gy - h, gx + h, gy + h),
        ],
        discs: vec![],
    };
    let (start, goal) = (Point2::new(0.0, -3.0), Point2::new(gx, gy));
    let mut p = planner();
    let run = run(&world, &mut p, start, goal, 4000);
    assert_eq!(run.last, Decision::BackAtStart, "{:?}", targets(&run));
    assert!(p.impossible_declared());
    assert!(p.tree().is_impossible());
    assert_eq!(p.tree().node(1, 1).unwrap().status, IMPOSSIBLE);
    let end = *run.path.last().unwrap();
    assert!(
        (end.x - start.x).abs() < 0.05 && (end.y - start.y).abs() < 0.05,
        "{end:?}"
    );
    let returning = run
        .decisions
        .iter()
        .filter(|d| {
            matches!(
                d,
                Decision::Drive {
                    returning: true,
                    ..
                }
            )
        })
        .count();
    assert!(returning > 0);
    // Once returning, never seeking again.
    let first_ret = run
        .decisions
        .iter()
        .position(|d| {
            matches!(
                d,
                Decision::Drive {
                    returning: true,
                    ..
                }
            )
        })
        .unwrap();
    assert!(run.decisions[first_ret..].iter().all(|d| matches!(
        d,
        Decision::Drive {
            returning: true,
            ..
        } | Decision::BackAtStart
    )));
    assert!(run.min_clearance > 0.33, "{}", run.min_clearance);
    // The way back retraces points the robot actually drove through.
    for d in &run.decisions[first_ret..] {
        if let Decision::Drive { target, .. } = *d {
            assert!(
                run.path.iter().any(|q| q.distance(target) < 1e-4),
                "{target:?} not on the path"
            );
        }
    }
    // Dead nodes are drawn as such.
    let mut dead = 0;
    p.markers(&mut |m| dead += usize::from(m.kind == MarkerKind::DeadNode));
    assert!(dead >= 1);
    // After the end the planner keeps saying so.
    let grid = empty_grid();
    assert_eq!(
        p.step_grid(&grid, &Pose2::new(end.x, end.y, 0.0)),
        Decision::BackAtStart
    );
}

/// Hits every centimetre along the outline of the box (x0, y0, x1, y1).
fn outline(grid: &mut OccupancyGrid, b: (f32, f32, f32, f32)) {
    use super::dilation::tests::hit;
    let (x0, y0, x1, y1) = b;
    let nx = ((x1 - x0) / 0.01) as usize;
    let ny = ((y1 - y0) / 0.01) as usize;
    for i in 0..=nx {
        let x = x0 + i as f32 * 0.01;
        hit(grid, Point2::new(x, y0));
        hit(grid, Point2::new(x, y1));
    }
    for i in 0..=ny {
        let y = y0 + i as f32 * 0.01;
        hit(grid, Point2::new(x0, y));
        hit(grid, Point2::new(x1, y));
    }
}

fn near(p: Option<Point2>, x: f32, y: f32) -> bool {
    p.is_some_and(|p| (p.x - x).abs() < 0.03 && (p.y - y).abs() < 0.03)
}

#[test]
fn newmiddle_picks_extreme_visible_vertices_top_or_right_first() {
    let mut grid = empty_grid();
    // Box 1.0 x 0.6 m: dilated corners at (±0.85, ±0.65), vertices 0.25 m further out.
    outline(&mut grid, (-0.5, -0.3, 0.5, 0.3));
    let mut p = planner();
    p.begin(Point2::new(-3.0, 0.0), Point2::new(3.0, 0.5));
    p.dilation.update(&grid, 0.35);
    let blocker = lane::configuration_lane(
        &grid,
        &p.dilation,
        Point2::new(-3.0, 0.0),
        Point2::new(3.0, 0.5),
        0.195,
    )
    .expect("box blocks the route");
    // From the west with |dx| > |dy|: the two west corners are the visible ones; top first.
    let (a, b) = p.newmiddle(&grid, Point2::new(-3.0, 0.0), blocker);
    assert!(near(a, -1.10, 0.90), "{a:?}");
    assert!(near(b, -1.10, -0.90), "{b:?}");

    // From the south with |dy| > |dx|: the two south corners; the right one first.
    p.begin(Point2::new(0.2, -3.0), Point2::new(0.0, 3.0));
    let blocker = lane::configuration_lane(
        &grid,
        &p.dilation,
        Point2::new(0.2, -3.0),
        Point2::new(0.0, 3.0),
        0.195,
    )
    .expect("box blocks the route");
    let (a, b) = p.newmiddle(&grid, Point2::new(0.2, -3.0), blocker);
    assert!(near(a, 1.10, -0.90), "{a:?}");
    assert!(near(b, -1.10, -0.90), "{b:?}");

    // Standing on the south-east vertex: it is ignored; from there the north-east and south-west
    // corners are visible along the box's sides, and with |dy| > |dx| the rightmost (north-east,
    // ties go north) comes first.
    let robot = Point2::new(1.10, -0.90);
    p.begin(robot, Point2::new(0.5, 3.0));
    let (a, b) = p.newmiddle(&grid, robot, blocker);
    assert!(near(a, 1.10, 0.90), "{a:?}");
    assert!(near(b, -1.10, -0.90), "{b:?}");
}

#[test]
fn newmiddle_finds_no_vertex_on_a_cylinder() {
    use super::dilation::tests::hit;
    let mut grid = empty_grid();
    // A cylinder of radius 0.5 m, seen all round; dilated with the thesis's 3x3 mask it becomes a
    // rounded square whose skeleton ends stay inside it.
    for i in 0..720 {
        let a = i as f32 * PI / 360.0;
        hit(&mut grid, Point2::new(0.5 * a.cos(), 0.5 * a.sin()));
    }
    let mut p = planner();
    p.begin(Point2::new(0.0, -3.0), Point2::new(0.0, 3.0));
    p.dilation.update(&grid, 0.35);
    let blocker = lane::configuration_lane(
        &grid,
        &p.dilation,
        Point2::new(0.0, -3.0),
        Point2::new(0.0, 3.0),
        0.195,
    )
    .expect("cylinder blocks the route");
    let (a, b) = p.newmiddle(&grid, Point2::new(0.0, -3.0), blocker);
    assert_eq!((a, b), (None, None));
    // Hence the node is ruled out at once, as the thesis reports for cylinders.
    let mut grid2 = empty_grid();
    for i in 0..720 {
        let a = i as f32 * PI / 360.0;
        hit(&mut grid2, Point2::new(0.5 * a.cos(), 0.5 * a.sin()));
    }
    let pose = Pose2::new(0.0, -3.0, 0.0);
    let mut d = p.step_grid(&grid2, &pose);
    while p.busy() {
        d = p.step_grid(&grid2, &pose);
    }
    assert!(p.impossible_declared());
    assert_eq!(d, Decision::BackAtStart);
}

#[test]
fn dead_end_on_the_right_backtracks_to_the_root_and_goes_left() {
    // A wall across the route running east to the world's edge: the first (rightmost) vertex is the
    // east end of the part seen from the start, a dead end once more of the wall is seen. The
    // robot rules it out, drives back to the root and takes the west vertex, as in the thesis's
    // complex test.
    let world = World {
        boxes: vec![(-1.0, 0.0, 4.9, 0.1)],
        discs: vec![],
    };
    let (start, goal) = (Point2::new(0.0, -3.0), Point2::new(0.0, 3.0));
    let mut p = planner();
    let run = run(&world, &mut p, start, goal, 1500);
    assert_eq!(run.last, Decision::Arrived, "{:?}", targets(&run));
    assert!(!p.impossible_declared());
    let t = targets(&run);
    assert_eq!(t.len(), 5, "{t:?}");
    let tree = p.tree();
    let node = |l, s| *tree.node(l, s).unwrap();
    // East vertex first (right explored first), then back to the root, then the west vertex,
    // then past the wall's west end to the goal.
    assert!(t[0].x > 3.0 && t[0].y < 0.0, "{t:?}");
    assert_eq!(t[0], node(2, 1).position);
    assert_eq!(t[1], start);
    assert_eq!(t[2], node(2, 2).position);
    assert!(t[2].x < -1.35 && t[2].y < 0.0, "{t:?}");
    assert_eq!(t[3], node(3, 3).position);
    assert!(t[3].x < -1.35 && t[3].y > 0.45, "{t:?}");
    assert_eq!(t[4], goal);
    // The east branch is ruled out (its candidates were duplicates: empty placeholders).
    assert_eq!(node(2, 1).status, IMPOSSIBLE);
    assert!(!node(3, 1).has_position && !node(3, 2).has_position);
    assert_eq!(node(1, 1).status, super::tree::ONE_LEFT);
    assert_eq!(node(2, 2).status, super::tree::ONE_LEFT);
    assert_eq!(tree.depth_used(), 3);
    assert!(run.min_clearance > 0.33, "{}", run.min_clearance);
}

#[test]
fn thesis_simple_world() {
    // worlds/thesis-simple.toml: start (3.5, 2.0) facing east, goal (−2, 3), a 1 x 2 m box centred
    // at (0.5, 2.5). |dx| > |dy|: the top and bottom vertices; the top one first (thesis 5.2).
    let world = World {
        boxes: vec![(0.0, 1.5, 1.0, 3.5)],
        discs: vec![],
    };
    let (start, goal) = (Point2::new(3.5, 2.0), Point2::new(-2.0, 3.0));
    let mut p = planner();
    let run = run_from(&world, &mut p, start, 0.0, goal, 600);
    assert_eq!(run.last, Decision::Arrived, "{:?}", targets(&run));
    assert!(!p.impossible_declared());
    let t = targets(&run);
    // Facing away, the first check passes; the box shows up once the robot turns to the goal.
    assert_eq!(t[0], goal);
    assert_eq!(*t.last().unwrap(), goal);
    // The first detour is the top (north-east) vertex, above the dilated box (y > 3.85), and the
    // bottom one is its sibling. The thesis needed only that one; here the route from it to the
    // goal grazes the dilated top edge within the lane's half width, so a second detour over the
    // north-west vertex follows (a tree of 3 levels instead of the thesis's 2).
    let tree = p.tree();
    let first = tree.node(2, 1).unwrap().position;
    assert_eq!(t[1], first);
    assert!(first.y > 3.85 && first.x > 1.35, "{first:?}");
    assert!(tree.node(2, 2).unwrap().position.y < 1.15);
    assert!(t.len() <= 4, "{t:?}");
    assert!(t[1..t.len() - 1].iter().all(|v| v.y > 3.85), "{t:?}");
    assert!(run.min_clearance > 0.33, "{}", run.min_clearance);
}

#[test]
fn a_cylinder_seen_from_one_side_is_passed_by_its_arc_ends() {
    // Only the near half of a cylinder is ever seen before the detour: the dilated arc has
    // squared-off ends (the 3x3 mask), which are vertices, unlike a cylinder seen all round
    // (`newmiddle_finds_no_vertex_on_a_cylinder`).
    let world = World {
        boxes: vec![],
        discs: vec![(-1.0, 0.0, 0.4)],
    };
    let (start, goal) = (Point2::new(0.0, -3.0), Point2::new(-2.0, 3.0));
    let mut p = planner();
    let run = run(&world, &mut p, start, goal, 600);
    assert_eq!(run.last, Decision::Arrived, "{:?}", targets(&run));
    let t = targets(&run);
    assert_eq!(t.len(), 2, "{t:?}");
    assert_eq!(t[1], goal);
    // East of the dilated cylinder (x > −0.25) and north of its centre: the right one first.
    assert!(t[0].x > -0.25 && t[0].y > 0.0, "{t:?}");
    assert!(p.tree().node(2, 2).unwrap().position.x < -1.75);
    assert!(run.min_clearance > 0.33, "{}", run.min_clearance);
}

/// Everything a mission leaves behind that the budget must not change.
#[derive(Debug, PartialEq)]
struct Outcome {
    decisions: Vec<Decision>,
    path: Vec<Point2>,
    nodes: Vec<(usize, usize, super::tree::Node)>,
    pointer: (usize, usize),
    newmiddle_calls: u32,
    impossible: bool,
}

fn mission(
    world: &World,
    budget: u64,
    start: Point2,
    goal: Point2,
    steps: usize,
) -> (Outcome, usize) {
    let mut p: Box<ThesisPlanner> = ThesisPlanner::boxed(ThesisConfig {
        step_budget: budget,
        ..ThesisConfig::default()
    });
    let r = run(world, &mut p, start, goal, steps);
    let mut nodes = Vec::new();
    p.tree().for_each(|l, s, n| nodes.push((l, s, *n)));
    (
        Outcome {
            decisions: r.decisions,
            path: r.path,
            nodes,
            pointer: p.tree().pointer(),
            newmiddle_calls: p.newmiddle_calls(),
            impossible: p.impossible_declared(),
        },
        r.thinking_steps,
    )
}

#[test]
fn sliced_missions_decide_exactly_as_unsliced_ones() {
    let (gx, gy, h) = (-2.0, 3.0, 1.2);
    let worlds = [
        // The thesis's simple test, the dead end to the right (backtracking to the root), and the
        // walled-in goal (impossible, back to the start).
        (
            World {
                boxes: vec![(0.0, 1.5, 1.0, 3.5)],
                discs: vec![],
            },
            Point2::new(3.5, 2.0),
            Point2::new(-2.0, 3.0),
            600,
        ),
        (
            World {
                boxes: vec![(-1.0, 0.0, 4.9, 0.1)],
                discs: vec![(-3.0, 2.0, 0.4)],
            },
            Point2::new(0.0, -3.0),
            Point2::new(0.0, 3.0),
            1500,
        ),
        (
            World {
                boxes: vec![
                    (gx - h, gy - h, gx + h, gy - h + 0.1),
                    (gx - h, gy + h - 0.1, gx + h, gy + h),
                    (gx - h, gy - h, gx - h + 0.1, gy + h),
                    (gx + h - 0.1, gy - h, gx + h, gy + h),
                ],
                discs: vec![],
            },
            Point2::new(0.0, -3.0),
            Point2::new(gx, gy),
            4000,
        ),
    ];
    for (i, (world, start, goal, steps)) in worlds.iter().enumerate() {
        let (whole, none) = mission(world, u64::MAX, *start, *goal, *steps);
        assert_eq!(none, 0, "world {i}: unsliced never holds to think");
        assert!(whole.newmiddle_calls > 0, "world {i}");
        // One granule per step, a few tiles' worth, and the default.
        for budget in [0, 3_000, DEFAULT_STEP_BUDGET] {
            let (sliced, thinking) = mission(world, budget, *start, *goal, *steps);
            assert!(
                thinking > 0,
                "world {i}, budget {budget}: nothing was sliced"
            );
            assert_eq!(sliced, whole, "world {i}, budget {budget}");
        }
    }
}

#[test]
fn a_search_reads_the_map_it_began_on_and_the_dilation_catches_up_after() {
    use super::dilation::tests::hit;
    let mut grid = empty_grid();
    outline(&mut grid, (-0.5, -0.3, 0.5, 0.3));
    grid.clear_changes();
    let (start, goal) = (Point2::new(-3.0, 0.0), Point2::new(3.0, 0.5));
    let pose = Pose2::new(start.x, start.y, 0.0);
    let settle = |p: &mut ThesisPlanner, grid: &OccupancyGrid| {
        let mut d = p.step_grid(grid, &pose);
        while p.busy() {
            d = p.step_grid(grid, &pose);
        }
        d
    };
    let mut whole: Box<ThesisPlanner> = ThesisPlanner::boxed(ThesisConfig {
        step_budget: u64::MAX,
        ..ThesisConfig::default()
    });
    whole.begin(start, goal);
    let expected = whole.step_grid(&grid, &pose);
    assert!(matches!(expected, Decision::Drive { .. }), "{expected:?}");

    let mut p: Box<ThesisPlanner> = ThesisPlanner::boxed(ThesisConfig {
        step_budget: 5_000,
        ..ThesisConfig::default()
    });
    p.begin(start, goal);
    // Rebuild the dilated map first, then the blocked route starts a search.
    while !p.dilation().is_synced() || p.newmiddle_calls() == 0 {
        assert_eq!(p.step_grid(&grid, &pose), Decision::Hold);
    }
    assert!(p.busy(), "one 5000-unit step cannot finish a newmiddle");
    // Mid-search, a new obstacle appears right on the vertex the search will pick (a scan that
    // arrived meanwhile): the search still decides on the map it began with.
    let vertex = match expected {
        Decision::Drive { target, .. } => target,
        _ => unreachable!(),
    };
    hit(&mut grid, vertex);
    let (c, r) = grid.cell_coords(vertex);
    let mut d = p.step_grid(&grid, &pose);
    grid.clear_changes();
    while p.search.stage != NM_IDLE {
        assert!(!p.dilation().is_dilated(c, r), "frozen while searching");
        d = p.step_grid(&grid, &pose);
    }
    // The search decided as the unsliced planner did on the map it began with (the same tree),
    // but the route is not driven before it has been checked on the current map.
    assert_eq!(d, Decision::Hold);
    let tree_of = |q: &ThesisPlanner| {
        let mut v = Vec::new();
        q.tree().for_each(|l, s, n| v.push((l, s, *n)));
        (v, q.tree().pointer())
    };
    assert_eq!(tree_of(&p), tree_of(&whole));
    assert_eq!(p.target(), Some(vertex));
    // The next steps catch the dilated map up with the grid (the missed change included), and
    // the route to that vertex is now blocked.
    let after = settle(&mut p, &grid);
    assert!(p.dilation().is_dilated(c, r));
    assert_ne!(after, expected);
    whole.dilation.update(&grid, 0.35);
    for row in (r - 40..=r + 40).step_by(3) {
        for col in (c - 40..=c + 40).step_by(3) {
            assert_eq!(
                p.dilation().count_at(col, row),
                whole.dilation().count_at(col, row)
            );
        }
    }
}
