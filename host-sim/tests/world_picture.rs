//! Mission pictures: a valid PNG of the expected size with the layers where they belong,
//! byte-identical on a second run, and an SVG with its title.

use std::path::{Path, PathBuf};

use rota_host_sim::picture::{write_picture, PictureInput, View};
use rota_host_sim::world::{Pose, World, WorldOptions};

fn out(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rota-world-picture-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn pixel(img: &(u32, u32, Vec<u8>), view: &View, x: f64, y: f64) -> [u8; 3] {
    let (px, py) = view.to_px(x, y);
    let (i, j) = (px.floor() as usize, py.floor() as usize);
    let k = 3 * (j * img.0 as usize + i);
    [img.2[k], img.2[k + 1], img.2[k + 2]]
}

#[test]
fn png_of_the_simple_test_has_size_layers_and_is_deterministic() {
    let world = World::load(
        &root().join("worlds/thesis-simple.toml"),
        &WorldOptions::default(),
    )
    .unwrap();
    let map: Vec<(f64, f64)> = (0..20)
        .map(|k| (0.0 + 0.005, 1.6 + k as f64 * 0.01))
        .collect();
    let trajectory = [(3.5, 2.0), (1.0, 4.2), (-2.0, 3.0)];
    let input = PictureInput {
        world: &world,
        map_occupied: &map,
        map_cell_m: 0.01,
        trajectory: &trajectory,
        waypoints: &[(1.0, 4.2)],
        tree_nodes: &[(3.5, 2.0), (1.0, 4.2), (1.0, 0.8)],
        dead_nodes: &[(1.0, 0.8)],
        start: (3.5, 2.0),
        goal: (-2.0, 3.0),
        footprint_at_end: Some(Pose {
            x: -2.0,
            y: 3.0,
            theta: 2.9,
        }),
        title: "thesis-simple",
    };
    let p1 = out("simple.png");
    let p2 = out("simple-again.png");
    write_picture(&p1, &input).unwrap();
    write_picture(&p2, &input).unwrap();
    assert_eq!(std::fs::read(&p1).unwrap(), std::fs::read(&p2).unwrap());
    let img = decode(&p1);
    // 10 m + 0.2 m of wall each side, at 100 px/m.
    assert_eq!((img.0, img.1), (1040, 1040));
    let view = View::for_world(&world);
    assert_eq!((view.width, view.height), (1040, 1040));
    let grey = pixel(&img, &view, 0.8, 2.0);
    assert_eq!(grey, [190, 190, 190], "true obstacle");
    assert_eq!(pixel(&img, &view, -5.1, 0.0), [190, 190, 190], "outer wall");
    assert_eq!(
        pixel(&img, &view, 0.005, 1.75),
        [40, 40, 40],
        "firmware map"
    );
    assert_eq!(pixel(&img, &view, 3.5, 2.0), [30, 160, 60], "start");
    assert_eq!(pixel(&img, &view, -2.0, 3.0), [225, 30, 30], "goal");
    assert_eq!(pixel(&img, &view, -3.5, -2.5), [255, 255, 255], "floor");
    assert_eq!(
        pixel(&img, &view, -3.0, -2.5),
        [215, 215, 215],
        "tile line at x = -3"
    );
    // Midway along the first trajectory segment, away from every marker.
    assert_eq!(pixel(&img, &view, 2.25, 3.1), [30, 90, 210], "trajectory");
    assert_eq!(
        pixel(&img, &view, 1.0 + 0.05, 4.2),
        [240, 170, 0],
        "waypoint cross"
    );
}

#[test]
fn big_and_small_worlds_are_scaled_into_limits() {
    let opts = WorldOptions {
        bounds: Some([-4.5, 0.0, 0.0, 14.0]),
        ..Default::default()
    };
    let barn = World::load(
        &root().join("host-sim/tests/data/world_0_cylinders.csv"),
        &opts,
    )
    .unwrap();
    let v = View::for_world(&barn);
    // 14.4 m tall at 100 px/m.
    assert_eq!((v.width, v.height), (490, 1440));
    let arena = World::load(
        &root().join("host-sim/tests/data/arena.map"),
        &WorldOptions::default(),
    )
    .unwrap();
    let v = View::for_world(&arena);
    assert_eq!((v.width, v.height), (400, 400));
    let big = World::load(
        &root().join("host-sim/tests/data/arena.map"),
        &WorldOptions {
            cell_size_m: Some(0.5),
            ..Default::default()
        },
    )
    .unwrap();
    let v = View::for_world(&big);
    assert_eq!((v.width, v.height), (1600, 1600));
    let path = out("arena.png");
    let input = PictureInput {
        world: &arena,
        map_occupied: &[],
        map_cell_m: 0.05,
        trajectory: &[],
        waypoints: &[],
        tree_nodes: &[],
        dead_nodes: &[],
        start: (0.0, 0.0),
        goal: (f64::NAN, 0.0),
        footprint_at_end: None,
        title: "arena",
    };
    write_picture(&path, &input).unwrap();
    let img = decode(&path);
    assert_eq!((img.0, img.1), (400, 400));
}

#[test]
fn svg_has_title_and_shapes() {
    let world = World::load(
        &root().join("worlds/thesis-complex.toml"),
        &WorldOptions::default(),
    )
    .unwrap();
    let input = PictureInput {
        world: &world,
        map_occupied: &[(0.0, 0.75)],
        map_cell_m: 0.01,
        trajectory: &[(0.5, -4.0), (0.5, 0.0)],
        waypoints: &[],
        tree_nodes: &[],
        dead_nodes: &[],
        start: (0.5, -4.0),
        goal: (-1.0, 3.5),
        footprint_at_end: None,
        title: "complex <test> & more",
    };
    let path = out("complex.svg");
    write_picture(&path, &input).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("<svg "));
    assert!(text.trim_end().ends_with("</svg>"));
    assert!(text.contains("<title>complex &lt;test&gt; &amp; more</title>"));
    assert_eq!(
        text.matches("<circle").count(),
        4 + 2,
        "4 cylinders, start, goal"
    );
    assert!(text.contains("width=\"1040\" height=\"1040\""));
    assert!(write_picture(&out("x.gif"), &input).is_err());
}
