//! Ray casting, footprint clearance and swept collision against analytic answers and against
//! brute-force sampling of `is_blocked`.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, SQRT_2};
use std::path::Path;

use rota_host_sim::world::{Pose, World, WorldFormat, WorldOptions};

const HL: f64 = 0.29;
const HW: f64 = 0.19;

fn scene(body: &str) -> World {
    let text = format!("bounds = [-5, -5, 5, 5]\n{body}");
    World::parse(&text, WorldFormat::Scene, &WorldOptions::default()).unwrap()
}

fn close(a: Option<f64>, b: f64) -> bool {
    a.is_some_and(|a| (a - b).abs() < 1e-9)
}

fn pose(x: f64, y: f64, theta: f64) -> Pose {
    Pose { x, y, theta }
}

#[test]
fn ray_hits_box_face_rotated_box_cylinder_and_bounds() {
    let w = scene(
        "[[box]]\ncentre = [2, 0]\nsize = [1, 2]\n\
         [[box]]\ncentre = [-3, 0]\nsize = [1, 1]\nrotation_deg = 45\n\
         [[cylinder]]\ncentre = [0, 3]\nradius = 0.5\n",
    );
    assert!(close(w.raycast((0.0, 0.0), 0.0, 4.0), 1.5));
    // Slanted ray onto the face x = 1.5: t = 1.5 / cos(30 deg).
    let a = 30f64.to_radians();
    assert!(close(w.raycast((0.0, 0.0), a, 4.0), 1.5 / a.cos()));
    // The 45-degree box's corner points at the origin: 3 - 0.5*sqrt(2).
    assert!(close(w.raycast((0.0, 0.0), PI, 4.0), 3.0 - 0.5 * SQRT_2));
    assert!(close(w.raycast((0.0, 0.0), FRAC_PI_2, 4.0), 2.5));
    // Off-centre chord: 3 - sqrt(0.25 - 0.09).
    assert!(close(w.raycast((0.3, 0.0), FRAC_PI_2, 4.0), 2.6));
    // Straight down: the bound at y = -5.
    assert!(close(w.raycast((0.0, 0.0), -FRAC_PI_2, 6.0), 5.0));
    assert_eq!(w.raycast((0.0, 0.0), -FRAC_PI_2, 4.0), None);
    // Inside an obstacle or outside the world: zero.
    assert_eq!(w.raycast((2.0, 0.0), 0.0, 4.0), Some(0.0));
    assert_eq!(w.raycast((6.0, 0.0), PI, 4.0), Some(0.0));
    assert_eq!(w.raycast((0.0, 0.0), f64::NAN, 4.0), None);
}

#[test]
fn ray_hits_map_cell_edges() {
    let text = "type octile\nheight 4\nwidth 4\nmap\n....\n..@.\n....\n....\n";
    let opts = WorldOptions {
        cell_size_m: Some(1.0),
        ..Default::default()
    };
    let w = World::parse(text, WorldFormat::MovingAi, &opts).unwrap();
    // The '@' cell spans x in [0, 1], y in [0, 1].
    assert!(close(w.raycast((-1.5, 0.5), 0.0, 4.0), 1.5));
    assert!(close(w.raycast((0.5, -1.5), FRAC_PI_2, 4.0), 1.5));
    assert!(close(w.raycast((1.5, 0.5), PI, 4.0), 0.5));
    // Diagonal: crosses y = 0 in a free cell first, enters the '@' cell at x = 0.
    assert!(close(w.raycast((-1.5, -1.4), FRAC_PI_4, 4.0), 1.5 * SQRT_2));
    // The map's edge (outside is blocked).
    assert!(close(w.raycast((-1.5, -1.5), PI, 4.0), 0.5));
    assert!(close(w.raycast((-1.5, -1.5), -FRAC_PI_2, 4.0), 0.5));
    assert_eq!(w.raycast((0.5, 0.5), 0.0, 4.0), Some(0.0));
}

/// First blocked sample along the ray, 0.5 mm steps.
fn sampled_ray(w: &World, o: (f64, f64), angle: f64, max: f64) -> Option<f64> {
    let (s, c) = angle.sin_cos();
    let n = (max / 0.0005) as usize;
    (0..=n)
        .map(|k| k as f64 * 0.0005)
        .find(|&t| w.is_blocked(o.0 + c * t, o.1 + s * t))
}

fn check_rays_against_sampling(w: &World, origins: &[(f64, f64)], max: f64) {
    let mut grazes = 0;
    for &o in origins {
        for k in 0..97 {
            let angle = -PI + k as f64 * (2.0 * PI / 97.0) + 0.001;
            let got = w.raycast(o, angle, max);
            let want = sampled_ray(w, o, angle, max);
            let (sn, cs) = angle.sin_cos();
            match got {
                Some(g) => {
                    // A genuine surface: solid just beyond it ...
                    let t = g + 1e-6;
                    assert!(
                        w.is_blocked(o.0 + cs * t, o.1 + sn * t),
                        "origin {o:?} angle {angle}: no solid behind the hit at {g}"
                    );
                    // ... and the first one: no blocked sample before it, and a face hit is
                    // seen by the sampling within a sample step (a corner graze may not be).
                    if let Some(s) = want {
                        assert!(
                            s >= g - 1e-9,
                            "origin {o:?} angle {angle}: ray {g}, sampled {s}"
                        );
                    }
                }
                None => assert!(
                    want.is_none_or(|s| s > max - 0.001),
                    "origin {o:?} angle {angle}: ray None, sampled {want:?}"
                ),
            }
            if let (Some(g), Some(s)) = (got, want) {
                if s - g > 0.0006 {
                    grazes += 1;
                }
            }
        }
    }
    // Corner grazes are rare; a systematic error would make most hits disagree.
    assert!(grazes <= 3, "{grazes} rays disagree with sampling");
}

#[test]
fn rays_agree_with_sampling_in_vector_and_grid_worlds() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let complex = World::load(
        &root.join("worlds/thesis-complex.toml"),
        &WorldOptions::default(),
    )
    .unwrap();
    check_rays_against_sampling(
        &complex,
        &[(0.5, -4.0), (0.3, 0.2), (-4.4, 2.0), (3.0, 1.4)],
        4.0,
    );
    let arena = World::load(
        &root.join("host-sim/tests/data/arena.map"),
        &WorldOptions {
            cell_size_m: Some(0.2),
            ..Default::default()
        },
    )
    .unwrap();
    check_rays_against_sampling(&arena, &[(0.05, 0.05), (-2.0, -1.3), (3.3, 2.1)], 6.0);
    let barn = World::load(
        &root.join("host-sim/tests/data/world_0_cylinders.csv"),
        &WorldOptions {
            bounds: Some([-4.5, 0.0, 0.0, 14.0]),
            ..Default::default()
        },
    )
    .unwrap();
    check_rays_against_sampling(&barn, &[(-2.0, 3.0), (-2.0, 12.0)], 4.0);
}

#[test]
fn footprint_clearance_analytic() {
    let w = scene(
        "[[box]]\ncentre = [2, 0]\nsize = [1, 2]\n\
         [[cylinder]]\ncentre = [-2, 3]\nradius = 0.3\n",
    );
    let c = |p: Pose| w.footprint_clearance(p, HL, HW);
    assert!((c(pose(0.0, 0.0, 0.0)) - (1.5 - HL)).abs() < 1e-9);
    assert!((c(pose(0.0, 0.0, FRAC_PI_2)) - (1.5 - HW)).abs() < 1e-9);
    // Below the cylinder, heading east: its side faces it.
    assert!((c(pose(-2.0, 2.0, 0.0)) - (1.0 - HW - 0.3)).abs() < 1e-9);
    // Corner to corner: footprint corner at (0.79, 1.31) vs box corner (1.5, 1.0).
    let d = ((1.5f64 - 0.79).powi(2) + (1.31f64 - 1.0).powi(2)).sqrt();
    assert!((c(pose(0.5, 1.5, 0.0)) - d).abs() < 1e-9);
    // The west bound at x = -5.
    assert!((c(pose(-4.0, -4.0, 0.0)) - (1.0 - HL)).abs() < 1e-9);
    assert_eq!(c(pose(1.3, 0.0, 0.0)), 0.0);
    assert_eq!(c(pose(4.9, 0.0, 0.0)), 0.0);
    // Rotated footprint onto the face: the corner reach is 0.29 cos 30 + 0.19 sin 30.
    let reach = HL * (PI / 6.0).cos() + HW * (PI / 6.0).sin();
    assert!((c(pose(0.0, 0.0, PI / 6.0)) - (1.5 - reach)).abs() < 1e-9);
}

#[test]
fn footprint_clearance_in_a_grid_world() {
    let text = "type octile\nheight 4\nwidth 4\nmap\n....\n..@.\n....\n....\n";
    let opts = WorldOptions {
        cell_size_m: Some(1.0),
        ..Default::default()
    };
    let w = World::parse(text, WorldFormat::MovingAi, &opts).unwrap();
    // Left of the '@' cell ([0,1] x [0,1]); the map edge at x = -2 is 0.71 away too.
    assert!((w.footprint_clearance(pose(-0.8, 0.5, 0.0), HL, HW) - (0.8 - HL)).abs() < 1e-9);
    // Below-left: corner (-0.21, -0.31) to the cell's corner (0, 0).
    let d = (0.21f64.powi(2) + 0.31f64.powi(2)).sqrt();
    assert!((w.footprint_clearance(pose(-0.5, -0.5, 0.0), HL, HW) - d).abs() < 1e-9);
    assert_eq!(w.footprint_clearance(pose(-0.1, 0.5, 0.0), HL, HW), 0.0);
}

/// Brute force: distance from the footprint to the nearest blocked sample on a 1 cm lattice.
fn sampled_clearance(w: &World, p: Pose) -> f64 {
    let (s, c) = p.theta.sin_cos();
    let mut best = f64::INFINITY;
    let n = 250;
    for j in -n..=n {
        for i in -n..=n {
            let x = p.x + i as f64 * 0.01;
            let y = p.y + j as f64 * 0.01;
            if !w.is_blocked(x, y) {
                continue;
            }
            let (dx, dy) = (x - p.x, y - p.y);
            let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
            let ex = (u.abs() - HL).max(0.0);
            let ey = (v.abs() - HW).max(0.0);
            best = best.min((ex * ex + ey * ey).sqrt());
        }
    }
    best
}

#[test]
fn footprint_clearance_agrees_with_sampling() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let w = World::load(
        &root.join("worlds/thesis-complex.toml"),
        &WorldOptions::default(),
    )
    .unwrap();
    let poses = [
        pose(0.5, -4.0, 1.2),
        pose(0.2, 0.2, 0.3),
        pose(2.8, 0.3, -0.7),
        pose(-4.3, 1.0, 1.57),
        pose(1.9, 3.0, 2.5),
        pose(-3.5, 3.5, 0.0),
    ];
    for p in poses {
        let got = w.footprint_clearance(p, HL, HW);
        let want = sampled_clearance(&w, p);
        if want.is_finite() {
            assert!(
                got <= want + 1e-9 && want - got < 0.0145,
                "{p:?}: clearance {got}, sampled {want}"
            );
        } else {
            assert!(got > 2.4, "{p:?}: clearance {got}");
        }
    }
}

#[test]
fn swept_collision_catches_a_thin_wall_a_big_step_would_tunnel() {
    let w = scene("[[wall]]\npoints = [[1, -2], [1, 2]]\nthickness = 0.02\n");
    let a = pose(0.0, 0.0, 0.0);
    let b = pose(2.0, 0.0, 0.0);
    assert!(w.footprint_clearance(a, HL, HW) > 0.6);
    assert!(w.footprint_clearance(b, HL, HW) > 0.6);
    assert!(w.swept_collision(a, b, HL, HW));
    assert!(w.swept_collision(b, a, HL, HW));
    // Parallel to the wall, 1 cm away: free.
    let c = pose(1.0 - 0.01 - 0.01 - HW, -1.5, FRAC_PI_2);
    let d = pose(1.0 - 0.01 - 0.01 - HW, 1.5, FRAC_PI_2);
    assert!(!w.swept_collision(c, d, HL, HW));
    // The same motion 1 cm closer touches.
    let e = pose(1.0 - 0.01 - HW + 0.001, -1.5, FRAC_PI_2);
    let f = pose(1.0 - 0.01 - HW + 0.001, 1.5, FRAC_PI_2);
    assert!(w.swept_collision(e, f, HL, HW));
    // No motion: the pose itself.
    assert!(!w.swept_collision(a, a, HL, HW));
    assert!(w.swept_collision(pose(1.0, 0.0, 0.0), pose(1.0, 0.0, 0.0), HL, HW));
}

#[test]
fn swept_collision_catches_a_corner_swinging_through_a_wall() {
    // Wall face at y = 0.31: clear at heading 0 (0.12) and at 90 degrees (0.02), but the
    // corners (0.345 m from the centre) cross it in between.
    let w = scene("[[wall]]\npoints = [[-2, 0.32], [2, 0.32]]\nthickness = 0.02\n");
    let a = pose(0.0, 0.0, 0.0);
    let b = pose(0.0, 0.0, FRAC_PI_2);
    assert!(w.footprint_clearance(a, HL, HW) > 0.1);
    assert!(w.footprint_clearance(b, HL, HW) > 0.015);
    assert!(w.footprint_clearance(pose(0.0, 0.0, FRAC_PI_4), HL, HW) == 0.0);
    assert!(w.swept_collision(a, b, HL, HW));
    // Turning the short way round: from 170 to -170 degrees passes 180, never 90.
    let c = pose(0.0, 0.0, 170f64.to_radians());
    let d = pose(0.0, 0.0, -170f64.to_radians());
    assert!(!w.swept_collision(c, d, HL, HW));
    assert!(w.swept_collision(a, a, 0.0, 0.0) == (w.footprint_clearance(a, 0.0, 0.0) == 0.0));
}

#[test]
fn swept_collision_in_a_grid_world() {
    // One blocked column of 5 cm cells between two free regions.
    let mut text = String::from("type octile\nheight 20\nwidth 40\nmap\n");
    for _ in 0..20 {
        text.push_str(&".".repeat(20));
        text.push('@');
        text.push_str(&".".repeat(19));
        text.push('\n');
    }
    let w = World::parse(&text, WorldFormat::MovingAi, &WorldOptions::default()).unwrap();
    // The blocked column spans x in [0, 0.05]; a robot at x = -0.5 and x = 0.6 both clear it.
    let hl = 0.1;
    let hw = 0.05;
    let a = pose(-0.5, 0.0, 0.0);
    let b = pose(0.6, 0.0, 0.0);
    assert!(w.footprint_clearance(a, hl, hw) > 0.3);
    assert!(w.footprint_clearance(b, hl, hw) > 0.3);
    assert!(w.swept_collision(a, b, hl, hw));
    assert!(!w.swept_collision(a, pose(-0.3, 0.1, 1.0), hl, hw));
}

#[test]
fn surface_distance_of_boxes_cylinders_walls_and_bounds() {
    let w = World::parse(
        "bounds = [-5.0, -5.0, 5.0, 5.0]\n\
         [[box]]\ncentre = [0.0, 0.0]\nsize = [2.0, 1.0]\nrotation_deg = 90.0\n\
         [[cylinder]]\ncentre = [3.0, 3.0]\nradius = 0.5\n\
         [[wall]]\npoints = [[-4.0, 3.0], [-2.0, 3.0]]\nthickness = 0.2\n",
        rota_host_sim::world::WorldFormat::Scene,
        &WorldOptions::default(),
    )
    .unwrap();
    let d = |x: f64, y: f64| w.surface_distance(x, y, 10.0);
    // The box is 1 m wide along x and 2 m tall along y once turned.
    assert!((d(1.0, 0.0) - 0.5).abs() < 1e-9, "{}", d(1.0, 0.0));
    assert!((d(0.0, 1.5) - 0.5).abs() < 1e-9);
    assert!(
        (d(0.3, 0.0) - 0.2).abs() < 1e-9,
        "inside: to the nearest side"
    );
    assert!((d(3.0, 4.0) - 0.5).abs() < 1e-9, "cylinder from outside");
    assert!((d(3.1, 3.0) - 0.4).abs() < 1e-9, "cylinder from inside");
    assert!((d(-3.0, 3.5) - 0.4).abs() < 1e-9, "wall side");
    assert!((d(-4.5, -4.8) - 0.2).abs() < 1e-9, "bounds face");
    assert!((d(-5.3, 0.0) - 0.3).abs() < 1e-9, "beyond the bounds");
    assert_eq!(w.surface_distance(1.5, -2.0, 0.25), 0.25, "capped");
    // A grid world: one blocked cell at the centre of a 5 x 5 map of 1 m cells.
    let g = World::parse(
        "type octile\nheight 5\nwidth 5\nmap\n.....\n.....\n..@..\n.....\n.....\n",
        rota_host_sim::world::WorldFormat::MovingAi,
        &WorldOptions {
            cell_size_m: Some(1.0),
            bounds: None,
        },
    )
    .unwrap();
    assert!((g.surface_distance(1.0, 0.0, 5.0) - 0.5).abs() < 1e-9);
    assert!(
        (g.surface_distance(0.2, 0.0, 5.0) - 0.3).abs() < 1e-9,
        "inside the cell"
    );
    assert!(
        (g.surface_distance(2.3, 0.0, 5.0) - 0.2).abs() < 1e-9,
        "the map's edge"
    );
}
