//! The safety layer that trusts the laser: whatever the map says, the footprint's stopping motion
//! never reaches a return of the newest scan.

mod common;

use common::{big_stack, maps, observe, scan, Aabb};
use proptest::prelude::*;
use rota_firmware::geometry::BodyVelocity;
use rota_firmware::geometry::ScanRay;
use rota_firmware::geometry::{Point2, Pose2, BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M, URG_MOUNT};
use rota_firmware::nav::safety::{make_safe, AllSeen};
use rota_firmware::nav::scan_guard::{GuardPoint, ScanGuard, MAX_GUARD_POINTS};
use rota_firmware::nav::{NavConfig, NavMode, Navigator};
use rota_firmware::plan::Decision;
use rota_firmware::time::{Duration, Instant};

/// Signed distance from robot-frame point `q` to the bare body, metres (negative inside);
/// written here again so the check does not lean on the code under test.
fn outside_body(q: Point2) -> f32 {
    let dx = q.x.abs() - BODY_HALF_LENGTH_M;
    let dy = q.y.abs() - BODY_HALF_WIDTH_M;
    if dx > 0.0 || dy > 0.0 {
        (dx.max(0.0).powi(2) + dy.max(0.0).powi(2)).sqrt()
    } else {
        dx.max(dy)
    }
}

/// The robot-frame positions of `p` over the stopping motion of `v`: held for 0.1 s, then braked
/// at the limits, integrated in 1 ms steps.
fn stopping_path(v: BodyVelocity, c: &NavConfig, p: Point2) -> Vec<Point2> {
    let (mut x, mut y, mut th) = (0.0f32, 0.0f32, 0.0f32);
    let (mut vx, mut vy, mut w) = (v.vx_m_s, v.vy_m_s, v.omega_rad_s);
    let dt = 0.001;
    let mut out = Vec::new();
    for k in 0..5000 {
        if k >= 100 {
            let s = (vx * vx + vy * vy).sqrt();
            if s > 0.0 {
                let k = ((s - c.max_accel_m_s2 * dt) / s).max(0.0);
                vx *= k;
                vy *= k;
            }
            w = w.signum() * (w.abs() - c.max_alpha_rad_s2 * dt).max(0.0);
        }
        let (s, co) = th.sin_cos();
        x += (co * vx - s * vy) * dt;
        y += (s * vx + co * vy) * dt;
        th += w * dt;
        // The fixed point p seen from the moved robot.
        let d = Point2::new(p.x - x, p.y - y);
        out.push(Point2::new(co * d.x + s * d.y, -s * d.x + co * d.y));
        if vx == 0.0 && vy == 0.0 && w == 0.0 {
            break;
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Random obstacles seen by the scan (clusters of returns), random commands, an empty map:
    /// the command that comes out never brings the body onto a return during its stopping
    /// motion, unless the return was already inside the body (an artefact it may not freeze on).
    #[test]
    fn the_stopping_sweep_never_contains_a_scan_return(
        obstacles in prop::collection::vec((-0.9f32..1.8, -1.2f32..1.2, 0.02f32..0.3), 1..6),
        vx in -0.8f32..0.8,
        vy in -0.8f32..0.8,
        w in -1.2f32..1.2,
    ) {
        let boxes: Vec<Aabb> = obstacles
            .iter()
            .map(|&(x, y, s)| Aabb::new(x, y, x + s, y + s))
            .filter(|b| {
                // Only obstacles wholly outside the body: the robot does not start in contact.
                let c = Point2::new((b.min.x + b.max.x) / 2.0, (b.min.y + b.max.y) / 2.0);
                outside_body(c) > 0.2
            })
            .collect();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let rays = scan(&boxes, &pose);
        let mut guard = ScanGuard::new();
        guard.update(rays.iter().copied(), &URG_MOUNT, pose);
        let mut returns: heapless::Vec<GuardPoint, MAX_GUARD_POINTS> = heapless::Vec::new();
        guard.current_into(&pose, &mut returns);
        let (_grid, clearance) = maps();
        let c = NavConfig::default();
        let v = BodyVelocity { vx_m_s: vx, vy_m_s: vy, omega_rad_s: w };
        let through = guard.seen_through(&pose, &URG_MOUNT);
        let safe = make_safe(&clearance, &pose, v, &c, &returns, through.as_ref());
        for g in returns.iter() {
            let before = outside_body(g.position);
            if before < 0.0 {
                continue;
            }
            for q in stopping_path(safe, &c, g.position) {
                let d = outside_body(q);
                prop_assert!(
                    d >= before.min(g.want_m) - 2.5e-3,
                    "return {:?} reached {d} from {before} under {safe:?}", g.position
                );
            }
        }
    }
}

/// `rays` with each range off by deterministic noise within the URG's ±3σ below 1 m, every
/// seventh a full 2.5σ short.
fn noisy(rays: &[ScanRay]) -> Vec<ScanRay> {
    rays.iter()
        .enumerate()
        .map(|(k, r)| {
            let u = ((k * 37 + 11) % 101) as f32 / 100.0;
            let e = if k % 7 == 0 { -0.025 } else { (u - 0.5) * 0.05 };
            ScanRay {
                range_m: r.range_m.map(|m| m + e),
                ..*r
            }
        })
        .collect()
}

/// What `make_safe` lets through of driving forward at 0.3 m/s between two jambs `gap` metres
/// beside the body on either side, seen through [`noisy`] ranges, on an empty map.
fn forward_between_jambs(gap: f32) -> BodyVelocity {
    let y = BODY_HALF_WIDTH_M + gap;
    // The jambs of a doorway the robot is entering: 0.25 m deep, beside the scanner.
    let jambs = [
        Aabb::new(0.2, y, 0.45, y + 0.4),
        Aabb::new(0.2, -y - 0.4, 0.45, -y),
    ];
    let pose = Pose2::new(0.0, 0.0, 0.0);
    let rays = noisy(&scan(&jambs, &pose));
    let mut guard = ScanGuard::new();
    guard.update(rays.iter().copied(), &URG_MOUNT, pose);
    let mut returns: heapless::Vec<GuardPoint, MAX_GUARD_POINTS> = heapless::Vec::new();
    guard.current_into(&pose, &mut returns);
    let (_grid, clearance) = maps();
    let through = guard.seen_through(&pose, &URG_MOUNT);
    let v = BodyVelocity {
        vx_m_s: 0.3,
        vy_m_s: 0.0,
        omega_rad_s: 0.0,
    };
    make_safe(
        &clearance,
        &pose,
        v,
        &NavConfig::default(),
        &returns,
        through.as_ref(),
    )
}

#[test]
fn between_noisy_jambs_six_centimetres_beside_the_body_the_robot_drives_on() {
    big_stack(|| {
        // A 0.5 m doorway for the 0.38 m body: 6 cm either side. Held one by one, the returns
        // measured 2.5 cm short would stop it (they want their 3 cm bound plus 5 mm); the
        // surface their neighbours agree on is good to about 1 cm.
        let v = forward_between_jambs(0.06);
        assert!(v.vx_m_s > 0.1, "{v:?}");
        // With 1.5 cm either side the jambs' near ends ahead are too close to drive on.
        let v = forward_between_jambs(0.015);
        assert!(v.vx_m_s < 0.1, "{v:?}");
    });
}

#[test]
fn a_map_shifted_by_30_cm_does_not_let_the_robot_touch() {
    big_stack(|| {
        // The true wall is 1.0 m ahead of the robot's centre; the map holds it 0.3 m farther
        // (built from a pose that was wrong by 0.3 m).
        let wall = [Aabb::new(1.0, -2.0, 1.1, 2.0)];
        let mapped = [Aabb::new(1.3, -2.0, 1.4, 2.0)];
        let (mut grid, mut clearance) = maps();
        for _ in 0..3 {
            observe(
                &mut grid,
                &mut clearance,
                &mapped,
                &Pose2::new(0.0, 0.0, 0.0),
            );
        }
        let mut nav = Navigator::new(NavMode::Omni, NavConfig::default());
        let mut guard = ScanGuard::new();
        let drive = Decision::Drive {
            target: Point2::new(3.0, 0.0),
            returning: false,
        };
        let mut pose = Pose2::new(0.0, 0.0, 0.0);
        let mut t = Instant::ZERO;
        let mut nearest = f32::MAX;
        for cycle in 0..600 {
            if cycle % 10 == 0 {
                let rays: Vec<ScanRay> = scan(&wall, &pose);
                guard.update(rays.into_iter(), &URG_MOUNT, pose);
            }
            let mut returns: heapless::Vec<GuardPoint, MAX_GUARD_POINTS> = heapless::Vec::new();
            guard.current_into(&pose, &mut returns);
            let through = guard.seen_through(&pose, &URG_MOUNT);
            let v = nav.update(
                t,
                &drive,
                &pose,
                &clearance,
                &AllSeen,
                &returns,
                through.as_ref(),
            );
            // The true robot follows the command exactly for one 10 ms cycle.
            let dt = 0.01;
            let (s, c) = pose.theta.sin_cos();
            pose.position.x += (c * v.vx_m_s - s * v.vy_m_s) * dt;
            pose.position.y += (s * v.vx_m_s + c * v.vy_m_s) * dt;
            pose.theta += v.omega_rad_s * dt;
            let front = pose.position.x + BODY_HALF_LENGTH_M;
            nearest = nearest.min(1.0 - front);
            assert!(
                front < 1.0,
                "touched the true wall at cycle {cycle}: {pose:?}"
            );
            t += Duration::from_millis(10);
        }
        // It did drive up to the wall, and stopped short of it.
        assert!(nearest < 0.2, "never came near: {nearest}");
    });
}

#[test]
fn a_map_cell_the_newest_scan_sees_past_does_not_stop_the_robot_and_one_it_cannot_see_does() {
    big_stack(|| {
        // A phantom in the map 0.45 m ahead (what a spurious return leaves), and the true world:
        // a wall 2.5 m ahead, which the scan sees straight through the phantom's place.
        let phantom = [Aabb::new(0.45, -0.05, 0.5, 0.05)];
        let wall = [Aabb::new(2.5, -3.0, 2.6, 3.0)];
        let (mut grid, mut clearance) = maps();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        observe(&mut grid, &mut clearance, &phantom, &pose);
        let mut guard = ScanGuard::new();
        guard.update(scan(&wall, &pose).into_iter(), &URG_MOUNT, pose);
        let mut returns: heapless::Vec<GuardPoint, MAX_GUARD_POINTS> = heapless::Vec::new();
        guard.current_into(&pose, &mut returns);
        let c = NavConfig::default();
        let v = BodyVelocity {
            vx_m_s: 0.5,
            vy_m_s: 0.0,
            omega_rad_s: 0.0,
        };
        // The map alone stops the robot short of the phantom.
        assert!(make_safe(&clearance, &pose, v, &c, &returns, None).vx_m_s < 0.5);
        // With the scan's evidence the phantom is seen past: full speed.
        let through = guard.seen_through(&pose, &URG_MOUNT);
        assert_eq!(
            make_safe(&clearance, &pose, v, &c, &returns, through.as_ref()),
            v
        );
        // Backing up towards a phantom behind the robot, in the URG's blind sector, the map
        // still holds: the scan cannot see there.
        let behind = [Aabb::new(-0.5, -0.05, -0.45, 0.05)];
        let (mut grid, mut clearance) = maps();
        observe(
            &mut grid,
            &mut clearance,
            &behind,
            &Pose2::new(-1.2, 0.0, 0.0),
        );
        let back = BodyVelocity {
            vx_m_s: -0.5,
            vy_m_s: 0.0,
            omega_rad_s: 0.0,
        };
        assert!(make_safe(&clearance, &pose, back, &c, &returns, through.as_ref()).vx_m_s > -0.5);
    });
}
