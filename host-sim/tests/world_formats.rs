//! World file formats: `.toml` scenes, Moving AI `.map`, BARN `.csv`; good files parse, bad
//! ones give a line-numbered `WorldError`, never a panic.

use std::path::{Path, PathBuf};

use rota_host_sim::world::{Pose, World, WorldError, WorldFormat, WorldOptions};

fn temp_file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rota-world-formats-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn parse_line(e: WorldError) -> usize {
    match e {
        WorldError::Parse { line, .. } => line,
        other => panic!("expected a parse error, got {other:?}"),
    }
}

const SCENE: &str = r#"
name = "t"
bounds = [-5, -4, 6, 5]
start = [1.0, 2.0, 0.5]
goal = [-2, 3]
gp9_home = [38.75, -9.14]

[[box]]
centre = [2.0, 0.0]
size = [1.0, 2.0]

[[box]]
centre = [-3.0, -3.0]
size = [0.5, 0.5]
rotation_deg = 45

[[cylinder]]
centre = [0.0, 3.0]
radius = 0.5

[[wall]]
points = [[-4.0, 1.0], [-2.0, 1.0], [-2.0, -1.0]]
thickness = 0.2
"#;

#[test]
fn toml_scene_parses_with_its_mission() {
    let p = temp_file("scene.toml", SCENE);
    let w = World::load(&p, &WorldOptions::default()).unwrap();
    assert_eq!(w.bounds(), [-5.0, -4.0, 6.0, 5.0]);
    assert_eq!(
        w.start(),
        Some(Pose {
            x: 1.0,
            y: 2.0,
            theta: 0.5
        })
    );
    assert_eq!(w.goal(), Some((-2.0, 3.0)));
    assert_eq!(w.gp9_home(), Some((38.75, -9.14)));
    assert!(w.is_blocked(2.0, 0.9));
    assert!(!w.is_blocked(2.0, 1.1));
    assert!(w.is_blocked(0.0, 3.49));
    // Rotated 45 degrees: the corner reaches 0.25*sqrt(2) along x.
    assert!(w.is_blocked(-3.0 + 0.35, -3.0));
    assert!(!w.is_blocked(-3.0 + 0.25, -3.0 + 0.25));
    // The wall's joint at (-2, 1) is closed by the half-thickness extension.
    assert!(w.is_blocked(-1.92, 1.08));
    // Its open end at (-4, 1) stops exactly there.
    assert!(w.is_blocked(-3.99, 1.0));
    assert!(!w.is_blocked(-4.01, 1.0));
    // Outside the bounds is solid.
    assert!(w.is_blocked(6.01, 0.0));
    assert!(!w.is_blocked(5.99, 0.0));
}

#[test]
fn toml_bounds_option_replaces_the_files() {
    let opts = WorldOptions {
        bounds: Some([-1.0, -1.0, 1.0, 1.0]),
        ..Default::default()
    };
    let w = World::parse(
        SCENE.replace("start = [1.0, 2.0, 0.5]", "").as_str(),
        WorldFormat::Scene,
        &opts,
    )
    .unwrap();
    assert_eq!(w.bounds(), [-1.0, -1.0, 1.0, 1.0]);
}

#[test]
fn toml_errors_carry_lines() {
    let bad_key =
        "bounds = [-5, -5, 5, 5]\n\n[[box]]\ncentre = [0, 0]\nsize = [1, 1]\ncolour = \"red\"\n";
    let e = World::parse(bad_key, WorldFormat::Scene, &WorldOptions::default()).unwrap_err();
    assert!(e.to_string().contains("colour"), "{e}");
    assert_eq!(parse_line(e), 6);

    let unknown_top = "bounds = [-5, -5, 5, 5]\nstrat = [0, 0, 0]\n";
    let e = World::parse(unknown_top, WorldFormat::Scene, &WorldOptions::default()).unwrap_err();
    assert_eq!(parse_line(e), 2);

    let neg_radius = "bounds = [-5, -5, 5, 5]\n[[cylinder]]\ncentre = [0, 0]\nradius = -1\n";
    let e = World::parse(neg_radius, WorldFormat::Scene, &WorldOptions::default()).unwrap_err();
    let line = parse_line(e);
    assert!((2..=4).contains(&line), "line {line}");

    let inverted = "\n\nbounds = [5, -5, -5, 5]\n";
    let e = World::parse(inverted, WorldFormat::Scene, &WorldOptions::default()).unwrap_err();
    assert_eq!(parse_line(e), 3);

    let goal_out = "bounds = [-5, -5, 5, 5]\ngoal = [7, 0]\n";
    let e = World::parse(goal_out, WorldFormat::Scene, &WorldOptions::default()).unwrap_err();
    assert_eq!(parse_line(e), 2);

    for bad in [
        "",
        "bounds = [0, 0, 1]\n",
        "bounds = \"big\"\n",
        "bounds = [-5, -5, 5, 5]\n[[wall]]\npoints = [[0, 0]]\nthickness = 0.1\n",
        "bounds = [-5, -5, 5, 5]\n[[wall]]\npoints = [[0, 0], [0, 0]]\nthickness = 0.1\n",
        "bounds = [-5, -5, 5, 5]\n[[box]]\ncentre = [0, 0]\nsize = [0, 1]\n",
        "bounds = [-5, -5, 5, 5]\n[[box]]\ncentre = [0, 0]\nsize = [1, 1]\nrotation = 1\nrotation_deg = 1\n",
        "bounds = [-5, -5, 5, 5]\ngp9_home = [91, 0]\n",
        "bounds = [-5, -5, 5, nan]\n",
        "bounds = [-5, -5, 5, 5]\nstart = [0, 0]\n",
        "[[[",
    ] {
        assert!(
            World::parse(bad, WorldFormat::Scene, &WorldOptions::default()).is_err(),
            "accepted {bad:?}"
        );
    }
}

const MAP: &str = "type octile\nheight 3\nwidth 4\nmap\n@...\n.T..\n...G\n";

#[test]
fn map_parses_centred_with_cell_size_and_crlf() {
    let opts = WorldOptions {
        cell_size_m: Some(1.0),
        ..Default::default()
    };
    for text in [MAP.to_string(), MAP.replace('\n', "\r\n")] {
        let w = World::parse(&text, WorldFormat::MovingAi, &opts).unwrap();
        assert_eq!(w.bounds(), [-2.0, -1.5, 2.0, 1.5]);
        // Row 0 col 0: centre x = (0 + 0.5 - 2) = -1.5, y = (1.5 - 0 - 0.5) = 1.0.
        assert!(w.is_blocked(-1.5, 1.0));
        // Row 1 col 1 ('T'): centre (-0.5, 0.0).
        assert!(w.is_blocked(-0.5, 0.0));
        assert!(!w.is_blocked(0.5, 0.0));
        assert!(!w.is_blocked(1.5, -1.0)); // 'G' is free
        assert!(w.is_blocked(2.1, 0.0)); // outside the map
        assert_eq!(w.start(), None);
        assert_eq!(w.goal(), None);
    }
    let w = World::parse(MAP, WorldFormat::MovingAi, &WorldOptions::default()).unwrap();
    for (g, e) in w.bounds().iter().zip([-0.1, -0.075, 0.1, 0.075]) {
        assert!((g - e).abs() < 1e-12);
    }
}

#[test]
fn map_errors_carry_lines() {
    let cases = [
        ("type octile\nheight 3\nwidth 4\nmap\n@...\n.T.\n...G\n", 6),
        ("type octile\nheight 3\nwidth 4\nmap\n@...\n.T..\n", 7),
        ("type octile\nheight x\nwidth 4\nmap\n", 2),
        ("type octile\nheight 3\nwidth 4\nsize 9\nmap\n", 4),
        ("type octile\nheight 1\nwidth 1\nmap\n.\nextra\n", 6),
        ("type octile\nheight 99999999\nwidth 99999999\nmap\n", 2),
    ];
    for (text, line) in cases {
        let e = World::parse(text, WorldFormat::MovingAi, &WorldOptions::default()).unwrap_err();
        assert_eq!(parse_line(e), line, "{text:?}");
    }
    assert!(World::parse("", WorldFormat::MovingAi, &WorldOptions::default()).is_err());
    let bad_cell = WorldOptions {
        cell_size_m: Some(0.0),
        ..Default::default()
    };
    assert!(matches!(
        World::parse(MAP, WorldFormat::MovingAi, &bad_cell),
        Err(WorldError::Invalid(_))
    ));
}

#[test]
fn real_moving_ai_arena_loads() {
    let w = World::load(&data("arena.map"), &WorldOptions::default()).unwrap();
    // 49 x 49 cells at 5 cm.
    let b = w.bounds();
    for (got, want) in b.iter().zip([-1.225, -1.225, 1.225, 1.225]) {
        assert!((got - want).abs() < 1e-9, "{b:?}");
    }
    // Count blocked cell centres: the shared README says 14 % of 2401.
    let mut blocked = 0;
    for row in 0..49 {
        for col in 0..49 {
            let x = (col as f64 + 0.5 - 24.5) * 0.05;
            let y = (24.5 - row as f64 - 0.5) * 0.05;
            if w.is_blocked(x, y) {
                blocked += 1;
            }
        }
    }
    assert_eq!(blocked, 2401 - 2054);
    // Row 0 is all 'T'; row 3 col 1 is free ("T.....").
    assert!(w.is_blocked(-1.2, 1.2));
    assert!(!w.is_blocked((1.0 + 0.5 - 24.5) * 0.05, (24.5 - 3.5) * 0.05));
}

#[test]
fn csv_cylinders_parse_with_default_and_given_bounds() {
    let text = "x_m,y_m,radius_m\r\n1.0,2.0,0.5\r\n\r\n-1.0,-1.0,0.25\r\n";
    let w = World::parse(text, WorldFormat::Cylinders, &WorldOptions::default()).unwrap();
    let b = w.bounds();
    let want = [-1.25 - 1.0, -1.25 - 1.0, 1.5 + 1.0, 2.5 + 1.0];
    for (g, e) in b.iter().zip(want) {
        assert!((g - e).abs() < 1e-12, "{b:?}");
    }
    assert!(w.is_blocked(1.0, 2.45));
    assert!(!w.is_blocked(1.0, 2.55));
    let opts = WorldOptions {
        bounds: Some([-4.5, 0.0, 0.0, 14.0]),
        ..Default::default()
    };
    let w = World::load(&data("world_0_cylinders.csv"), &opts).unwrap();
    assert_eq!(w.bounds(), [-4.5, 0.0, 0.0, 14.0]);
    // The file's first cylinder, (-4.425, 0.075) r 0.075.
    assert!(w.is_blocked(-4.425, 0.075));
    // BARN's start and goal are free.
    assert!(!w.is_blocked(-2.0, 3.0));
    assert!(!w.is_blocked(-2.0, 13.0));
}

#[test]
fn csv_errors_carry_lines() {
    let cases = [
        ("x,y,r\n1,2,3\n", 1),
        ("x_m,y_m,radius_m\n1,2\n", 2),
        ("x_m,y_m,radius_m\n1,2,0.1\n1,b,0.1\n", 3),
        ("x_m,y_m,radius_m\n1,2,-0.1\n", 2),
        ("x_m,y_m,radius_m\n1,inf,0.1\n", 2),
    ];
    for (text, line) in cases {
        let e = World::parse(text, WorldFormat::Cylinders, &WorldOptions::default()).unwrap_err();
        assert_eq!(parse_line(e), line, "{text:?}");
    }
    assert!(World::parse("", WorldFormat::Cylinders, &WorldOptions::default()).is_err());
    assert!(matches!(
        World::parse(
            "x_m,y_m,radius_m\n",
            WorldFormat::Cylinders,
            &WorldOptions::default()
        ),
        Err(WorldError::Invalid(_))
    ));
    let inverted = WorldOptions {
        bounds: Some([1.0, 0.0, 0.0, 1.0]),
        ..Default::default()
    };
    assert!(World::parse("x_m,y_m,radius_m\n", WorldFormat::Cylinders, &inverted).is_err());
}

#[test]
fn load_reports_extension_and_io_errors() {
    let p = temp_file("world.txt", "x");
    assert!(matches!(
        World::load(&p, &WorldOptions::default()),
        Err(WorldError::UnknownExtension(e)) if e == "txt"
    ));
    let missing = std::env::temp_dir().join("rota-no-such-world.toml");
    let e = World::load(&missing, &WorldOptions::default()).unwrap_err();
    assert!(matches!(e, WorldError::Io(_)));
    assert!(!e.to_string().contains('\n'));
    let p = temp_file("binary.map", "");
    std::fs::write(&p, [0xffu8, 0xfe, b'\n']).unwrap();
    assert!(World::load(&p, &WorldOptions::default()).is_err());
}
