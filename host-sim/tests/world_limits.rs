//! What a world may declare (worlds/README.md "Limits"): each limit is refused with a
//! `WorldError::Limit` naming the problem, and worlds just inside the limits load and work.

use std::fmt::Write as _;
use std::time::Instant;

use rota_host_sim::world::limits::{MAX_COORD_M, MAX_SHAPES};
use rota_host_sim::world::{LimitError, World, WorldError, WorldFormat, WorldOptions};

fn scene(text: &str) -> Result<World, WorldError> {
    World::parse(text, WorldFormat::Scene, &WorldOptions::default())
}

fn limit(r: Result<World, WorldError>) -> LimitError {
    match r {
        Err(WorldError::Limit(e)) => e,
        Err(other) => panic!("expected a limit error, got {other}"),
        Ok(_) => panic!("expected a limit error, the world loaded"),
    }
}

/// `n` cylinders of radius `r` on a lattice over `lo..hi`, in 1000 x 1000 m bounds.
fn cylinders(n: usize, r: f64, lo: f64, hi: f64) -> String {
    let mut t = String::from("bounds = [0.0, 0.0, 1000.0, 1000.0]\n");
    let side = (n as f64).sqrt().ceil() as usize;
    for k in 0..n {
        let (i, j) = (k % side, k / side);
        let x = lo + (i as f64 + 0.5) * (hi - lo) / side as f64;
        let y = lo + (j as f64 + 0.5) * (hi - lo) / side as f64;
        writeln!(t, "[[cylinder]]\ncentre = [{x}, {y}]\nradius = {r}").unwrap();
    }
    t
}

#[test]
fn huge_cylinders_are_refused_by_name() {
    // The adversarial world: radius 1e4 m in 1000 m bounds (each cylinder in every bucket).
    let e = limit(scene(&cylinders(1000, 1e4, 0.0, 1000.0)));
    match e {
        LimitError::ShapeTooLarge {
            kind,
            index,
            side_m,
            max_m,
        } => {
            assert_eq!((kind, index), ("cylinder", 0));
            assert_eq!(side_m, 2e4);
            assert_eq!(max_m, 1010.0);
        }
        other => panic!("{other:?}"),
    }
    let msg = WorldError::Limit(e).to_string();
    assert!(
        msg.contains("cylinder #0") && msg.contains("20000 m"),
        "{msg}"
    );
}

#[test]
fn many_large_cylinders_within_the_limits_load_fast_and_bounded() {
    // 16384 cylinders of radius 400 m (within the size limit): this count wrapped the index's
    // u32 offsets and panicked; 1000 of them took 1 GB. Now the index coarsens.
    let text = cylinders(16_384, 400.0, 450.0, 550.0);
    let t0 = Instant::now();
    let w = scene(&text).expect("within the limits");
    assert!(t0.elapsed().as_secs_f64() < 20.0, "{:?}", t0.elapsed());
    // The nearest cylinder to (1, 1) is centred about (450.4, 450.4): the ray along the
    // diagonal hits it at |c - o| - r.
    let c = 450.0 + 0.5 * 100.0 / 128.0;
    let want = ((c - 1.0f64).hypot(c - 1.0)) - 400.0;
    let got = w
        .raycast((1.0, 1.0), std::f64::consts::FRAC_PI_4, 2000.0)
        .expect("a hit");
    assert!((got - want).abs() < 1e-6, "{got} vs {want}");
}

#[test]
fn bounds_of_1e308_are_refused_not_overflowed() {
    let e = limit(scene("bounds = [-1e308, -1e308, 1e308, 1e308]\n"));
    assert_eq!(e, LimitError::BoundsCoordinate { value: -1e308 });
    // The same through `--bounds`.
    let opts = WorldOptions {
        bounds: Some([-1e308, -5.0, 1e308, 5.0]),
        ..WorldOptions::default()
    };
    let r = World::parse(
        "bounds = [-5.0, -5.0, 5.0, 5.0]\n",
        WorldFormat::Scene,
        &opts,
    );
    assert!(matches!(
        limit(r),
        LimitError::BoundsCoordinate { value } if value == -1e308
    ));
    // Just inside the coordinate limit, with an area within limits: fine.
    let edge = format!("bounds = [{}, -1.0, {}, 1.0]\n", -MAX_COORD_M, MAX_COORD_M);
    let w = scene(&edge).expect("within the limits");
    assert_eq!(w.bounds()[2] - w.bounds()[0], 2.0 * MAX_COORD_M);
}

#[test]
fn bounds_over_the_area_limit_are_refused() {
    let e = limit(scene("bounds = [-10000.0, -10000.0, 10000.0, 10000.0]\n"));
    assert!(matches!(e, LimitError::BoundsArea { .. }), "{e:?}");
}

#[test]
fn far_shapes_and_far_cylinder_files_are_refused() {
    let e = limit(scene(
        "bounds = [-5.0, -5.0, 5.0, 5.0]\n[[cylinder]]\ncentre = [1e300, 0.0]\nradius = 0.5\n",
    ));
    assert!(
        matches!(
            e,
            LimitError::ShapeCoordinate {
                kind: "cylinder",
                index: 0,
                ..
            }
        ),
        "{e:?}"
    );
    // A BARN file's default bounds come from its cylinders: a far one makes them too large.
    let csv = "x_m,y_m,radius_m\n0.0,0.0,0.5\n1e300,0.0,0.5\n";
    let r = World::parse(csv, WorldFormat::Cylinders, &WorldOptions::default());
    assert!(matches!(limit(r), LimitError::BoundsCoordinate { .. }));
}

#[test]
fn a_grid_with_a_huge_cell_size_is_refused() {
    let map = "type octile\nheight 2\nwidth 2\nmap\n..\n..\n";
    let opts = WorldOptions {
        cell_size_m: Some(1e300),
        ..WorldOptions::default()
    };
    let r = World::parse(map, WorldFormat::MovingAi, &opts);
    assert!(matches!(limit(r), LimitError::BoundsCoordinate { .. }));
    // The default cell size is fine.
    World::parse(map, WorldFormat::MovingAi, &WorldOptions::default()).expect("a small map");
}

#[test]
fn too_many_shapes_are_refused() {
    // One wall polyline of MAX_SHAPES + 1 segments.
    let mut t =
        String::from("bounds = [0.0, 0.0, 1000.0, 1000.0]\n[[wall]]\nthickness = 0.01\npoints = [");
    for k in 0..=MAX_SHAPES + 1 {
        let x = (k % 1000) as f64 * 0.9 + 1.0;
        let y = (k / 1000) as f64 * 0.9 + 1.0;
        write!(t, "[{x}, {y}],").unwrap();
    }
    t.push_str("]\n");
    let e = limit(scene(&t));
    assert_eq!(
        e,
        LimitError::TooManyShapes {
            count: MAX_SHAPES + 1
        }
    );
}
