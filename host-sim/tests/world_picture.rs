//! Mission pictures: a valid PNG laid out as `layout` says (title, map, legend, scale bar), the
//! layers where they belong in distinct colours, byte-identical on a second run, an SVG with the
//! same title and legend, hostile input refused or skipped without a panic, and frames written
//! at the right simulated times under the right names.

use std::path::{Path, PathBuf};

use rota_host_sim::metrics::{gps_goal, FrameOffset};
use rota_host_sim::noise::NoiseModel;
use rota_host_sim::picture::palette::*;
use rota_host_sim::picture::{
    frame_path, layout, write_picture, Caption, CellState, FrameSpec, MapRaster, MissionPictures,
    PictureError, PictureInput, Rgba, Swatch, View,
};
use rota_host_sim::runner::{
    run_mission, run_mission_observed, MissionObserver, MissionSpec, Outcome, Snapshot,
};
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

fn simple() -> World {
    World::load(
        &root().join("worlds/thesis-simple.toml"),
        &WorldOptions::default(),
    )
    .unwrap()
}

fn title(world: &str) -> Vec<String> {
    Caption {
        world: world.into(),
        planner: "clearway".into(),
        noise: "datasheet".into(),
        seed: 7,
        outcome: Some("reached".into()),
        sim_time_s: 41.25,
        frame: None,
    }
    .lines()
}

/// A firmware map that has seen the square [-1, 1] x [-1, 1] m free, in 5 cm cells.
fn seen_square() -> MapRaster {
    MapRaster {
        cols: 40,
        rows: 40,
        cell_m: 0.05,
        west_m: -1.0,
        north_m: 1.0,
        cells: vec![CellState::Free; 1600],
    }
}

fn rgb(c: Rgba) -> [u8; 3] {
    [c[0], c[1], c[2]]
}

/// The picture's pixel at world point (x, y).
fn at(img: &(u32, u32, Vec<u8>), origin: (u32, u32), view: &View, x: f64, y: f64) -> [u8; 3] {
    let (px, py) = view.to_px(x, y);
    let (i, j) = (
        origin.0 as usize + px.floor() as usize,
        origin.1 as usize + py.floor() as usize,
    );
    let k = 3 * (j * img.0 as usize + i);
    [img.2[k], img.2[k + 1], img.2[k + 2]]
}

fn close(a: [u8; 3], b: [u8; 3]) -> bool {
    a.iter().zip(b).all(|(x, y)| x.abs_diff(y) <= 2)
}

#[test]
fn png_of_the_simple_test_has_layout_layers_and_is_deterministic() {
    let world = simple();
    let map: Vec<(f64, f64)> = (0..20)
        .map(|k| (0.0 + 0.005, 1.6 + k as f64 * 0.01))
        .collect();
    let trajectory = [(3.5, 2.0), (1.0, 4.2), (-2.0, 3.0)];
    let raster = seen_square();
    let title = title("thesis-simple.toml");
    let input = PictureInput {
        world: &world,
        map: Some(&raster),
        map_occupied: &map,
        map_cell_m: 0.01,
        trajectory: &trajectory,
        waypoints: &[(1.0, 4.2), (-1.0, 4.0), (-2.0, 3.0)],
        tree_nodes: &[(3.5, 2.0), (1.0, 4.2), (1.0, 0.8)],
        dead_nodes: &[(1.0, 0.8)],
        start: (3.5, 2.0),
        goal: (-2.0, 3.0),
        gps_goal: None,
        firmware_frame: None,
        footprint_at_end: Some(Pose {
            x: -2.0,
            y: 3.0,
            theta: 2.9,
        }),
        title: &title,
    };
    let p1 = out("simple.png");
    let p2 = out("simple-again.png");
    write_picture(&p1, &input).unwrap();
    write_picture(&p2, &input).unwrap();
    assert_eq!(std::fs::read(&p1).unwrap(), std::fs::read(&p2).unwrap());
    let l = layout(&input);
    let img = decode(&p1);
    assert_eq!((img.0, img.1), (l.width, l.height));
    // The map keeps its scale: 10 m + 0.2 m of wall each side at 100 px/m, beside the legend.
    assert_eq!((l.view.width, l.view.height), (1040, 1040));
    assert!(l.width > 1040 + 200 && l.height > 1040 + 40);
    let px = |x, y| at(&img, l.map_origin, &l.view, x, y);
    // Seen free inside the raster, unknown outside it.
    assert_eq!(px(-0.5, -0.3), rgb(FREE), "seen free");
    assert_eq!(px(-3.5, -2.5), rgb(UNKNOWN), "unknown");
    // True obstacles: translucent over whatever the firmware saw, so not the floor colours.
    let over_unknown = px(0.8, 2.0);
    assert_ne!(over_unknown, rgb(UNKNOWN), "true obstacle");
    assert_ne!(over_unknown, rgb(FREE));
    assert_eq!(px(-5.1, 0.0), over_unknown, "outer wall");
    assert_eq!(px(0.005, 1.75), rgb(OCCUPIED), "firmware occupied cell");
    // A 1 cm cell is drawn 3 px wide: a pixel beside its own pixel is occupied too.
    assert_eq!(px(0.005 + 0.011, 1.75), rgb(OCCUPIED), "cell drawn wide");
    assert_eq!(px(3.5, 2.0), rgb(START), "start");
    assert_eq!(px(-2.0, 3.0), rgb(GOAL), "goal");
    // Midway along the first trajectory segment, away from every marker.
    assert_eq!(px(2.25, 3.1), rgb(PATH), "driven path");
    // A route corner's dot.
    assert_eq!(px(-1.0, 4.0), rgb(ROUTE), "route corner");
    // The dashed route between two corners, and a tree node's ring.
    let between = (0..40)
        .map(|k| px(-1.0 + 2.0 * k as f64 / 40.0, 4.0 + 0.2 * k as f64 / 40.0))
        .filter(|c| close(*c, rgb(ROUTE)))
        .count();
    assert!(between >= 10, "{between}");
    assert!(close(px(1.0 + 0.065, 0.8), rgb(NODE)), "tree node ring");
    // Every layer's colour differs from every other's.
    let colours = [
        UNKNOWN, FREE, OBSTACLE, OCCUPIED, PATH, ROUTE, NODE, DEAD, START, GOAL, FOOTPRINT,
    ];
    for (i, a) in colours.iter().enumerate() {
        for b in &colours[i + 1..] {
            assert_ne!(rgb(*a), rgb(*b));
        }
    }
}

#[test]
fn layout_has_the_title_a_legend_entry_per_layer_and_a_scale_bar() {
    let world = simple();
    let title = title("thesis-simple.toml");
    let mut input = PictureInput {
        map_cell_m: 0.01,
        trajectory: &[(3.5, 2.0)],
        start: (3.5, 2.0),
        goal: (-2.0, 3.0),
        title: &title,
        ..PictureInput::bare(&world)
    };
    let l = layout(&input);
    let texts = l.texts();
    assert_eq!(texts[0], "thesis-simple.toml");
    for want in [
        "planner clearway",
        "noise datasheet",
        "seed 7",
        "outcome reached after 41.2 s",
    ] {
        assert!(texts.iter().any(|t| t.contains(want)), "{want}: {texts:?}");
    }
    let labels: Vec<String> = l.legend.iter().map(|e| e.label.join(" ")).collect();
    for want in [
        "firmware map: unknown",
        "firmware map: seen free",
        "firmware map: occupied",
        "true obstacles (world)",
        "driven path (true)",
        "start",
        "goal",
    ] {
        assert!(labels.iter().any(|t| t == want), "{want}: {labels:?}");
    }
    // Only what is drawn is listed.
    assert!(!labels
        .iter()
        .any(|t| t.contains("tree") || t.contains("route")));
    assert_eq!(l.scale_bar.metres, 2.0);
    assert_eq!(l.scale_bar.label, "2 m");
    assert_eq!(l.scale_bar.len_px, 200.0);
    assert_eq!(l.grid_m, 1.0);
    // Title above the map; legend beside it, inside the picture.
    assert!(l.title.iter().all(|t| t.y < l.map_origin.1));
    let [x, y, w, h] = l.legend_box;
    assert!(x >= l.map_origin.0 + l.view.width && x + w <= l.width && y + h <= l.height);
    assert!(l.scale_bar.y > l.legend.last().unwrap().y);

    input.waypoints = &[(1.0, 4.2)];
    input.tree_nodes = &[(1.0, 4.2)];
    input.dead_nodes = &[(1.0, 0.8)];
    input.footprint_at_end = Some(Pose {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
    });
    let l = layout(&input);
    let swatches: Vec<Swatch> = l.legend.iter().map(|e| e.swatch).collect();
    assert!(swatches.contains(&Swatch::Route));
    assert!(swatches.contains(&Swatch::Ring(NODE)));
    assert!(swatches.contains(&Swatch::Cross(DEAD)));
    assert!(swatches.contains(&Swatch::Footprint(FOOTPRINT)));
    // A long title is wrapped to the picture's width, not cut.
    let long = vec!["x".repeat(400), "planner thesis".into()];
    input.title = &long;
    let l = layout(&input);
    let drawn: usize = l.title.iter().map(|t| t.text.len()).sum();
    assert_eq!(drawn, 400 + "planner thesis".len());
    assert!(l
        .title
        .iter()
        .all(|t| t.x + t.style.width_px(&t.text) <= l.width));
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
    let title = title("arena.map");
    let input = PictureInput {
        start: (0.0, 0.0),
        goal: (f64::NAN, 0.0),
        title: &title,
        ..PictureInput::bare(&big)
    };
    let path = out("arena.png");
    write_picture(&path, &input).unwrap();
    let l = layout(&input);
    let img = decode(&path);
    assert_eq!((img.0, img.1), (l.width, l.height));
    assert_eq!(l.view.width, 1600);
    // Grid lines no closer than 30 px; the scale bar no longer than 200 px.
    assert!(l.grid_m * l.view.scale >= 30.0, "{}", l.grid_m);
    assert!(l.scale_bar.len_px <= 200.0 && l.scale_bar.len_px >= 80.0);
}

#[test]
fn svg_has_title_legend_and_shapes() {
    let world = World::load(
        &root().join("worlds/thesis-complex.toml"),
        &WorldOptions::default(),
    )
    .unwrap();
    let title = vec!["complex <test> & more".to_string(), "planner thesis".into()];
    let raster = seen_square();
    let input = PictureInput {
        map: Some(&raster),
        map_occupied: &[(0.0, 0.75)],
        map_cell_m: 0.01,
        trajectory: &[(0.5, -4.0), (0.5, 0.0)],
        start: (0.5, -4.0),
        goal: (-1.0, 3.5),
        title: &title,
        ..PictureInput::bare(&world)
    };
    let path = out("complex.svg");
    write_picture(&path, &input).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("<svg "));
    assert!(text.trim_end().ends_with("</svg>"));
    assert!(text.contains("<title>complex &lt;test&gt; &amp; more | planner thesis</title>"));
    let l = layout(&input);
    assert!(text.contains(&format!("width=\"{}\" height=\"{}\"", l.width, l.height)));
    for t in l.texts() {
        assert!(
            text.contains(&format!(
                ">{}</text>",
                t.replace('&', "&amp;")
                    .replace('<', "&lt;")
                    .replace('>', "&gt;")
            )),
            "{t}"
        );
    }
    assert!(
        text.contains("data:image/png;base64,"),
        "the free/unknown raster"
    );
    assert!(matches!(
        write_picture(&out("x.gif"), &input),
        Err(PictureError::Format(_))
    ));
}

#[test]
fn hostile_input_is_drawn_around_or_refused_without_a_panic() {
    let world = simple();
    let bad = [
        (f64::NAN, 0.0),
        (f64::INFINITY, 1.0),
        (1e300, -1e300),
        (-1e12, 3.0),
        (0.0, 0.0),
    ];
    let title = vec![String::new(); 3];
    let raster = MapRaster {
        cols: 3,
        rows: 1,
        cell_m: 1e-300,
        west_m: f64::NAN,
        north_m: 1e300,
        cells: vec![CellState::Occupied; 3],
    };
    for cell in [f64::NAN, -0.01, 0.0, 1e300] {
        let input = PictureInput {
            world: &world,
            map: Some(&raster),
            map_occupied: &bad,
            map_cell_m: cell,
            trajectory: &bad,
            waypoints: &bad,
            tree_nodes: &bad,
            dead_nodes: &bad,
            start: (f64::NAN, f64::NAN),
            goal: (1e300, 0.0),
            gps_goal: None,
            firmware_frame: None,
            footprint_at_end: Some(Pose {
                x: 1e300,
                y: 0.0,
                theta: f64::INFINITY,
            }),
            title: &title,
        };
        write_picture(&out("hostile.png"), &input).unwrap();
        write_picture(&out("hostile.svg"), &input).unwrap();
    }
    let input = PictureInput {
        map_cell_m: 0.01,
        start: (0.0, 0.0),
        goal: (0.0, 0.0),
        title: &title,
        ..PictureInput::bare(&world)
    };
    let missing = out("no-such-dir").join("deeper").join("x.png");
    assert!(matches!(
        write_picture(&missing, &input),
        Err(PictureError::Io(..))
    ));
    // A directory where the file should be.
    let dir = out("a-dir.png");
    std::fs::create_dir_all(&dir).unwrap();
    assert!(matches!(
        write_picture(&dir, &input),
        Err(PictureError::Io(..))
    ));
    assert!(matches!(
        write_picture(Path::new("no-extension"), &input),
        Err(PictureError::Format(_))
    ));
    // A frame prefix under a regular file cannot be created: refused before any mission.
    let file = out("plain-file");
    std::fs::write(&file, b"x").unwrap();
    let caption = Caption {
        world: "w".into(),
        planner: "p".into(),
        noise: "none".into(),
        seed: 0,
        outcome: None,
        sim_time_s: 0.0,
        frame: None,
    };
    let frames = FrameSpec::parse("1", Some(&file.join("f.png"))).unwrap();
    assert!(matches!(
        MissionPictures::new(&world, caption, (0.0, 0.0), (1.0, 1.0), None, Some(frames)),
        Err(PictureError::Io(..))
    ));
}

fn short_mission(world: &World, max_sim_time_s: f64) -> MissionSpec {
    MissionSpec {
        start: world.start().unwrap(),
        goal: world.goal().unwrap(),
        planner: Default::default(),
        noise: NoiseModel::None,
        seed: 3,
        max_sim_time_s,
        goal_as_latlon: false,
        progress: false,
        faults: Vec::new(),
        base: Default::default(),
    }
}

/// Records when it was shown the mission.
struct Times {
    every_us: u64,
    seen: Vec<(f64, Option<Outcome>, usize)>,
}

impl MissionObserver for Times {
    fn period_us(&self) -> Option<u64> {
        Some(self.every_us)
    }
    fn observe(&mut self, s: &Snapshot<'_>) {
        self.seen.push((s.t_s, s.outcome, s.trajectory.len()));
    }
}

#[test]
fn observers_see_the_mission_every_period_and_at_the_end_without_changing_it() {
    let world = simple();
    let spec = short_mission(&world, 2.0);
    let plain = run_mission(&world, &spec, None);
    let mut times = Times {
        every_us: 500_000,
        seen: Vec::new(),
    };
    let watched = run_mission_observed(&world, &spec, None, Some(&mut times));
    let t: Vec<f64> = times.seen.iter().map(|s| s.0).collect();
    assert_eq!(t.len(), 5, "{t:?}");
    for (got, want) in t.iter().zip([0.0, 0.5, 1.0, 1.5, 2.0]) {
        assert!((got - want).abs() < 1e-9, "{t:?}");
    }
    assert!(times.seen[..4].iter().all(|s| s.1.is_none()));
    assert_eq!(times.seen[4].1, Some(Outcome::Timeout));
    assert_eq!(times.seen[4].2, watched.trajectory.len());
    // Watching changes nothing.
    assert_eq!(plain.trajectory, watched.trajectory);
    assert_eq!(plain.map_occupied, watched.map_occupied);
    assert_eq!(plain.sim_time_s, watched.sim_time_s);
    // A period that is not a whole number of 10 ms cycles: the first cycle at or after each
    // multiple.
    let mut odd = Times {
        every_us: 250_001,
        seen: Vec::new(),
    };
    run_mission_observed(&world, &short_mission(&world, 1.0), None, Some(&mut odd));
    let t: Vec<f64> = odd.seen.iter().map(|s| s.0).collect();
    let want = [0.0, 0.26, 0.51, 0.76, 1.0];
    assert_eq!(t.len(), want.len(), "{t:?}");
    for (got, want) in t.iter().zip(want) {
        assert!((got - want).abs() < 1e-9, "{t:?}");
    }
}

#[test]
fn frames_are_numbered_pngs_every_period_plus_the_end_and_the_picture() {
    let world = simple();
    let spec = short_mission(&world, 1.5);
    let picture = out("frames/mission.png");
    let _ = std::fs::remove_dir_all(out("frames"));
    let frames = FrameSpec::parse("0.5", Some(&picture)).unwrap();
    let caption = Caption {
        world: "thesis-simple.toml".into(),
        planner: "clearway".into(),
        noise: "none".into(),
        seed: 3,
        outcome: None,
        sim_time_s: 0.0,
        frame: None,
    };
    let mut pictures = MissionPictures::new(
        &world,
        caption.clone(),
        (spec.start.x, spec.start.y),
        spec.goal,
        Some(picture.clone()),
        Some(frames.clone()),
    )
    .unwrap();
    run_mission_observed(&world, &spec, None, Some(&mut pictures));
    let written = pictures.finish().unwrap();
    // t = 0, 0.5, 1.0 and the end at 1.5 s.
    let want: Vec<PathBuf> = (1..=4).map(|k| frame_path(&frames.prefix, k)).collect();
    assert_eq!(written.frames, want);
    assert_eq!(
        want[0].file_name().unwrap().to_str().unwrap(),
        "mission-0001.png"
    );
    assert_eq!(written.picture.as_deref(), Some(picture.as_path()));
    let mut names: Vec<String> = std::fs::read_dir(out("frames"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "mission-0001.png",
            "mission-0002.png",
            "mission-0003.png",
            "mission-0004.png",
            "mission.png"
        ]
    );
    for p in &want {
        decode(p);
    }
    // Frames show the mission moving on.
    assert_ne!(
        std::fs::read(&want[0]).unwrap(),
        std::fs::read(&want[3]).unwrap()
    );
    // The same mission again: the same bytes.
    let again = out("frames-again/mission.png");
    let mut pictures = MissionPictures::new(
        &world,
        caption,
        (spec.start.x, spec.start.y),
        spec.goal,
        Some(again.clone()),
        Some(FrameSpec::parse("0.5", Some(&again)).unwrap()),
    )
    .unwrap();
    run_mission_observed(&world, &spec, None, Some(&mut pictures));
    let again_frames = pictures.finish().unwrap().frames;
    for (a, b) in want.iter().zip(&again_frames) {
        assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    }
    assert_eq!(
        std::fs::read(&picture).unwrap(),
        std::fs::read(&again).unwrap()
    );
}

/// The firmware's frame is 1.5 m east and 1 m south of the truth (not turned): its layers are
/// drawn 1.5 m west and 1 m north of their numbers, the true ones where they are.
#[test]
fn firmware_layers_are_carried_into_the_true_frame() {
    let world = simple();
    let title = title("thesis-simple.toml");
    let shift = (-1.5, 1.0);
    let offset = FrameOffset {
        est0: Pose {
            x: 3.5 - shift.0,
            y: 2.0 - shift.1,
            theta: 0.0,
        },
        true0: Pose {
            x: 3.5,
            y: 2.0,
            theta: 0.0,
        },
    };
    // Firmware frame: seen free over x in [-1, 1], y in [-1, 0], in 10 cm cells, one occupied.
    let raster = MapRaster {
        cols: 20,
        rows: 10,
        cell_m: 0.1,
        west_m: -1.0,
        north_m: 0.0,
        cells: vec![CellState::Free; 200],
    };
    let wall = (0.55, -0.45);
    let moved = |p: (f64, f64)| (p.0 + shift.0, p.1 + shift.1);
    let goal = (-2.0, 3.0);
    let mut input = PictureInput {
        map: Some(&raster),
        map_occupied: &[wall],
        map_cell_m: 0.1,
        waypoints: &[(0.0, -3.0), (2.0, -3.0)],
        tree_nodes: &[(2.0, -4.0)],
        start: (3.5, 2.0),
        goal,
        title: &title,
        ..PictureInput::bare(&world)
    };
    // As given without a frame offset.
    let plain = out("frame-plain.png");
    write_picture(&plain, &input).unwrap();
    let l = layout(&input);
    let img = decode(&plain);
    let px = |x, y| at(&img, l.map_origin, &l.view, x, y);
    assert_eq!(px(wall.0, wall.1), rgb(OCCUPIED));
    assert_eq!(px(moved(wall).0, moved(wall).1), rgb(UNKNOWN));
    assert_eq!(px(0.3, -0.5), rgb(FREE));
    assert_eq!(px(0.0, -3.0), rgb(ROUTE));
    let labels: Vec<String> = l.legend.iter().map(|e| e.label.join(" ")).collect();
    assert!(labels.iter().any(|t| t == "goal"), "{labels:?}");
    assert!(!l.texts().iter().any(|t| t.contains("moved")));

    input.firmware_frame = Some(offset);
    input.gps_goal = Some(gps_goal(offset, goal));
    let shifted = out("frame-shifted.png");
    write_picture(&shifted, &input).unwrap();
    let l = layout(&input);
    let img = decode(&shifted);
    let px = |x, y| at(&img, l.map_origin, &l.view, x, y);
    // The occupied cell, the seen-free floor, the route's corners and the tree node all moved by
    // the shift.
    let (wx, wy) = moved(wall);
    assert_eq!(px(wx, wy), rgb(OCCUPIED), "occupied cell moved");
    assert_eq!(px(wall.0, wall.1), rgb(UNKNOWN), "nothing left behind");
    // The cell is 10 cm: 4 cm off its centre is still it, 6 cm is the free floor around it.
    assert_eq!(px(wx + 0.04, wy - 0.04), rgb(OCCUPIED));
    assert_eq!(px(wx + 0.06, wy), rgb(FREE));
    assert_eq!(px(-2.4, 0.1), rgb(FREE), "free floor moved");
    assert_eq!(px(-0.6, 0.9), rgb(FREE));
    assert_eq!(px(0.3, -0.5), rgb(UNKNOWN));
    assert_eq!(
        px(-0.4, 0.5),
        rgb(UNKNOWN),
        "the floor's east edge moved too"
    );
    let corner = moved((0.0, -3.0));
    assert_eq!(px(corner.0, corner.1), rgb(ROUTE), "route corner moved");
    assert_eq!(px(0.3, -3.3), rgb(UNKNOWN));
    let node = moved((2.0, -4.0));
    assert!(
        close(px(node.0 + 0.065, node.1), rgb(NODE)),
        "tree node moved"
    );
    // The true goal where it was, the GPS goal (the goal's numbers in the firmware's frame)
    // moved by the shift, as a different marker.
    assert_eq!(px(goal.0, goal.1), rgb(GOAL));
    let g = moved(goal);
    assert_eq!(px(g.0, g.1), rgb(GPS_GOAL), "GPS goal");
    assert_eq!(
        px(g.0, g.1 + 0.1),
        rgb(GPS_GOAL),
        "the diamond's top corner"
    );
    for (i, a) in [
        UNKNOWN, FREE, OBSTACLE, OCCUPIED, PATH, ROUTE, NODE, DEAD, START, GOAL, FOOTPRINT,
    ]
    .iter()
    .enumerate()
    {
        assert_ne!(rgb(*a), rgb(GPS_GOAL), "{i}");
    }
    let labels: Vec<String> = l.legend.iter().map(|e| e.label.join(" ")).collect();
    for want in [
        "true goal (world)",
        "GPS goal (where the firmware was sent)",
    ] {
        assert!(labels.iter().any(|t| t == want), "{want}: {labels:?}");
    }
    let swatches: Vec<Swatch> = l.legend.iter().map(|e| e.swatch).collect();
    assert!(swatches.contains(&Swatch::Target(GOAL)));
    assert!(swatches.contains(&Swatch::Diamond(GPS_GOAL)));
    let notes = l.texts().join(" ");
    assert!(notes.contains("moved 1.80 m, turned 0.0 deg"), "{notes}");

    // The SVG draws the same: the occupied cell's square centred on the moved centre.
    let svg = out("frame-shifted.svg");
    write_picture(&svg, &input).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    let (cx, cy) = l.view.to_px(wx, wy);
    let (cx, cy) = (
        cx + f64::from(l.map_origin.0),
        cy + f64::from(l.map_origin.1),
    );
    let side = 0.1 * l.view.scale;
    let want = format!(
        "<rect x=\"{:.2}\" y=\"{:.2}\" width=\"{side:.2}\"",
        cx - side / 2.0,
        cy - side / 2.0
    );
    assert!(text.contains(&want), "{want}");
    for t in l.texts() {
        assert!(text.contains(&format!(">{t}</text>")), "{t}");
    }
}

/// A turned frame: the PNG looks each pixel up in the firmware's frame, and the SVG's embedded
/// raster carries a matrix that takes its corners where the transform puts them.
#[test]
fn a_turned_firmware_frame_turns_the_map_in_png_and_svg() {
    let world = simple();
    let title = title("thesis-simple.toml");
    // Firmware east is true north; the firmware's (0, 0) is the true (-1, -1).
    let offset = FrameOffset {
        est0: Pose {
            x: 0.0,
            y: 0.0,
            theta: 0.0,
        },
        true0: Pose {
            x: -1.0,
            y: -1.0,
            theta: std::f64::consts::FRAC_PI_2,
        },
    };
    // A free strip 2 m east by 0.4 m south of the firmware's origin, its far corner occupied.
    let raster = MapRaster {
        cols: 20,
        rows: 4,
        cell_m: 0.1,
        west_m: 0.0,
        north_m: 0.0,
        cells: vec![CellState::Free; 80],
    };
    let input = PictureInput {
        map: Some(&raster),
        map_occupied: &[(1.95, -0.05)],
        map_cell_m: 0.1,
        start: (3.5, 2.0),
        goal: (-2.0, 3.0),
        firmware_frame: Some(offset),
        title: &title,
        ..PictureInput::bare(&world)
    };
    let png = out("frame-turned.png");
    write_picture(&png, &input).unwrap();
    let l = layout(&input);
    let img = decode(&png);
    let px = |x, y| at(&img, l.map_origin, &l.view, x, y);
    // Firmware east is true north and firmware south true east: the strip runs north from
    // (-1, -1) over x in [-1, -0.6].
    assert_eq!(px(-0.8, 0.5), rgb(FREE));
    assert_eq!(px(-0.8, -0.9), rgb(FREE));
    assert_eq!(px(-1.1, 0.5), rgb(UNKNOWN));
    assert_eq!(px(-0.5, 0.5), rgb(UNKNOWN));
    assert_eq!(
        px(1.2, -0.2),
        rgb(UNKNOWN),
        "not where the firmware's numbers are"
    );
    // (1.95, -0.05) in the firmware's frame: (-0.95, 0.95) true.
    assert_eq!(px(-0.95, 0.95), rgb(OCCUPIED));

    let svg = out("frame-turned.svg");
    write_picture(&svg, &input).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    let m = text
        .split("transform=\"matrix(")
        .nth(1)
        .and_then(|r| r.split(')').next())
        .expect("the raster's matrix");
    let m: Vec<f64> = m.split(' ').map(|v| v.parse().unwrap()).collect();
    let apply = |u: f64, v: f64| (m[0] * u + m[2] * v + m[4], m[1] * u + m[3] * v + m[5]);
    let page = |x: f64, y: f64| {
        let (a, b) = l.view.to_px(x, y);
        (a + f64::from(l.map_origin.0), b + f64::from(l.map_origin.1))
    };
    let s = l.view.scale;
    // The image's corners (its own pixels: firmware east, firmware south) against the true
    // frame's corners of the strip.
    for ((u, v), fw) in [
        ((0.0, 0.0), (0.0, 0.0)),
        ((2.0 * s, 0.0), (2.0, 0.0)),
        ((0.0, 0.4 * s), (0.0, -0.4)),
        ((2.0 * s, 0.4 * s), (2.0, -0.4)),
    ] {
        let (tx, ty) = offset.to_true(fw.0, fw.1);
        let want = page(tx, ty);
        let got = apply(u, v);
        assert!(
            (got.0 - want.0).abs() < 0.02 && (got.1 - want.1).abs() < 0.02,
            "{fw:?}: {got:?} {want:?}"
        );
    }
}

#[test]
fn noisy_missions_draw_the_map_in_the_true_frame() {
    let world = World::load(
        &root().join("worlds/doorway.toml"),
        &WorldOptions::default(),
    )
    .unwrap();
    let spec = MissionSpec {
        noise: NoiseModel::Datasheet,
        seed: 2,
        ..short_mission(&world, 20.0)
    };
    struct Offset(Option<FrameOffset>);
    impl MissionObserver for Offset {
        fn period_us(&self) -> Option<u64> {
            None
        }
        fn observe(&mut self, s: &Snapshot<'_>) {
            self.0 = s.frame_offset;
        }
    }
    let mut seen = Offset(None);
    let r = run_mission_observed(&world, &spec, None, Some(&mut seen));
    let f = seen.0.expect("an estimate");
    assert!(f.shift_m() > 0.3, "{}", f.shift_m());
    assert_eq!(rota_host_sim::picture::drawn_offset(Some(f)), Some(f));
    // The firmware's occupied cells mostly lie on true surfaces once carried over, and not as
    // given: the picture's transform is the metric's.
    let near = |pts: &[(f64, f64)]| {
        pts.iter()
            .filter(|p| world.surface_distance(p.0, p.1, 1.0) <= 0.05)
            .count() as f64
            / pts.len() as f64
    };
    let input = PictureInput {
        map_occupied: &r.map_occupied,
        start: (0.0, 0.0),
        goal: (0.0, 0.0),
        firmware_frame: Some(f),
        ..PictureInput::bare(&world)
    };
    let drawn = input.occupied_drawn();
    let (drawn, given) = (near(&drawn), near(&r.map_occupied));
    eprintln!("near true surfaces: drawn {drawn}, as given {given}");
    assert!(drawn > 0.5 && given < 0.2, "{drawn} {given}");
    // Without noise the offset is rounding and drawn as none: the pictures stay as they were.
    let mut plain = Offset(None);
    run_mission_observed(&world, &short_mission(&world, 5.0), None, Some(&mut plain));
    assert!(plain.0.is_some());
    assert_eq!(rota_host_sim::picture::drawn_offset(plain.0), None);
}
