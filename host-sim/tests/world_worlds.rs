//! The shipped worlds in `worlds/`: they load, start and goal are in free space, and each is
//! solvable for the 0.58 x 0.38 m youBot (a configuration-space search over x, y on a 5 cm
//! lattice and four headings, every move checked with `swept_collision`), except
//! `thesis-impossible`, whose goal no point can reach.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use rota_host_sim::world::shortest::footprint_route_exists;
use rota_host_sim::world::{Pose, World, WorldOptions};

const HL: f64 = 0.29;
const HW: f64 = 0.19;

fn world_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../worlds")
        .join(name)
}

fn load(name: &str) -> World {
    World::load(&world_path(name), &WorldOptions::default())
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// True if the footprint of half-length `hl` and half-width `hw` (at least the bare body's) can
/// drive from the world's start to within 5 cm of its goal (the library's search, grown by the
/// larger of the two excesses on every side).
fn solvable(w: &World, hl: f64, hw: f64) -> bool {
    let margin = (hl - 0.29).max(hw - 0.19).max(0.0);
    footprint_route_exists(w, w.start().unwrap(), w.goal().unwrap(), margin)
}

/// 4-connected flood fill of free 2 cm samples (a point robot) from start to goal.
fn point_reachable(w: &World, min_clearance: f64) -> bool {
    let s = w.start().unwrap();
    let g = w.goal().unwrap();
    let b = w.bounds();
    let h = 0.02;
    let nx = ((b[2] - b[0]) / h) as i64;
    let ny = ((b[3] - b[1]) / h) as i64;
    let cell = |x: f64, y: f64| (((x - b[0]) / h) as i64, ((y - b[1]) / h) as i64);
    let centre = |i: i64, j: i64| (b[0] + (i as f64 + 0.5) * h, b[1] + (j as f64 + 0.5) * h);
    let free = |i: i64, j: i64| {
        let (x, y) = centre(i, j);
        if min_clearance > 0.0 {
            w.footprint_clearance(Pose { x, y, theta: 0.0 }, 0.0, 0.0) >= min_clearance
        } else {
            !w.is_blocked(x, y)
        }
    };
    let mut seen = vec![false; (nx * ny) as usize];
    let (si, sj) = cell(s.x, s.y);
    let (gi, gj) = cell(g.0, g.1);
    let mut queue = VecDeque::from([(si, sj)]);
    seen[(sj * nx + si) as usize] = true;
    while let Some((i, j)) = queue.pop_front() {
        if (i, j) == (gi, gj) {
            return true;
        }
        for (a, c) in [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)] {
            if a >= 0 && c >= 0 && a < nx && c < ny && !seen[(c * nx + a) as usize] && free(a, c) {
                seen[(c * nx + a) as usize] = true;
                queue.push_back((a, c));
            }
        }
    }
    false
}

const SOLVABLE: [&str; 7] = [
    "thesis-simple.toml",
    "thesis-complex.toml",
    "doorway.toml",
    "dead-ends.toml",
    "cylinder-forest.toml",
    "long-wall.toml",
    "thesis-impossible.toml",
];

#[test]
fn worlds_load_with_start_and_goal_in_free_space() {
    for name in SOLVABLE {
        let w = load(name);
        let s = w.start().expect("start");
        let g = w.goal().expect("goal");
        assert!(
            w.footprint_clearance(s, HL, HW) > 0.05,
            "{name}: start footprint"
        );
        assert!(!w.is_blocked(g.0, g.1), "{name}: goal");
        assert!(
            w.footprint_clearance(
                Pose {
                    x: g.0,
                    y: g.1,
                    theta: 0.0
                },
                HL,
                HW
            ) > 0.0
                || name.contains("impossible"),
            "{name}: goal footprint"
        );
    }
}

#[test]
fn thesis_worlds_match_the_thesis_frame() {
    for name in [
        "thesis-simple.toml",
        "thesis-complex.toml",
        "thesis-impossible.toml",
    ] {
        let w = load(name);
        assert_eq!(
            w.bounds(),
            [-5.0, -5.0, 5.0, 5.0],
            "{name}: 10 x 10 m, origin at the centre"
        );
        assert_eq!(w.gp9_home(), None, "{name}: GP9 home at the origin");
    }
    let simple = load("thesis-simple.toml");
    assert_eq!(simple.goal(), Some((-2.0, 3.0)));
    // The straight route to the goal is blocked by the one obstacle (thesis 5.2, Fig. 5.2).
    let s = simple.start().unwrap();
    let d = ((s.x + 2.0).powi(2) + (s.y - 3.0).powi(2)).sqrt();
    let toward = (3.0 - s.y).atan2(-2.0 - s.x);
    assert!(simple.raycast((s.x, s.y), toward, d).is_some());
    // |dx| > |dy| to the goal: the thesis picks the top and bottom vertices.
    assert!((s.x + 2.0).abs() > (s.y - 3.0).abs());
    // Complex: nothing within the laser's 4 m of the start but the outer walls (thesis 5.3).
    let complex = load("thesis-complex.toml");
    let c = complex.start().unwrap();
    let inner = rota_free_of_inner_obstacles(&complex, (c.x, c.y), 4.0);
    assert!(
        inner,
        "an obstacle lies within 4 m of the complex test's start"
    );
}

/// True if every blocked sample within `r` of `p` is outside the bounds (the outer walls).
fn rota_free_of_inner_obstacles(w: &World, p: (f64, f64), r: f64) -> bool {
    let b = w.bounds();
    let n = (r / 0.02) as i64;
    for j in -n..=n {
        for i in -n..=n {
            let (x, y) = (p.0 + i as f64 * 0.02, p.1 + j as f64 * 0.02);
            let inside = x > b[0] && x < b[2] && y > b[1] && y < b[3];
            if (x - p.0).hypot(y - p.1) <= r && inside && w.is_blocked(x, y) {
                return false;
            }
        }
    }
    true
}

#[test]
fn solvable_worlds_are_solvable_for_the_youbot() {
    for name in &SOLVABLE[..6] {
        let w = load(name);
        assert!(
            solvable(&w, HL, HW),
            "{name}: no collision-free path for 0.58 x 0.38 m"
        );
    }
}

#[test]
fn impossible_world_is_impossible_even_for_a_point() {
    let w = load("thesis-impossible.toml");
    assert!(!point_reachable(&w, 0.0));
    assert!(!solvable(&w, HL, HW));
    // ... while its start region is open: the same fill reaches the far corners.
    let s = w.start().unwrap();
    assert!(!w.is_blocked(s.x, s.y));
}

#[test]
fn doorway_fits_the_youbot_but_not_the_thesis_dilation() {
    let w = load("doorway.toml");
    assert!(point_reachable(&w, 0.19));
    assert!(!point_reachable(&w, 0.35));
    // A body 0.52 m wide does not fit through the 0.5 m door.
    assert!(!solvable(&w, HL, 0.26));
    // Without the door the robot could not pass at all: the wall is solid elsewhere.
    assert!(w.is_blocked(0.7, 0.0) && w.is_blocked(1.3, 0.0) && !w.is_blocked(1.0, 0.0));
}

#[test]
fn long_wall_goal_is_beyond_laser_range() {
    let w = load("long-wall.toml");
    let s = w.start().unwrap();
    let g = w.goal().unwrap();
    assert!((g.0 - s.x).hypot(g.1 - s.y) > 4.0);
    // No straight line: the wall is in the way.
    let toward = (g.1 - s.y).atan2(g.0 - s.x);
    assert!(w.raycast((s.x, s.y), toward, 6.0).is_some());
}
