//! The generated worlds in `worlds/generated/`: each is what `rota-sim generate` writes for its
//! command, the solvable ones have a route for the footprint and the inscribed circle, and the
//! walled-in ones have none.

use std::path::Path;

use rota_host_sim::world::generate::{generate, Kind, ROUTE_MARGIN_M};
use rota_host_sim::world::shortest::{footprint_route_exists, shortest_path_m};
use rota_host_sim::world::{World, WorldOptions};

fn files() -> Vec<std::path::PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../worlds/generated");
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn generated_files_are_what_the_generator_writes() {
    let files = files();
    assert!(files.len() >= 28, "{} files", files.len());
    for p in files {
        let name = p.file_stem().unwrap().to_str().unwrap().to_string();
        let parts: Vec<&str> = name.split('-').collect();
        let kind = Kind::from_name(parts[0]).unwrap();
        let walled = parts.contains(&"walled");
        let seed: u64 = parts.last().unwrap().parse().unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(
            generate(kind, seed, walled).unwrap().text,
            text,
            "{name} differs from the generator's output"
        );
    }
}

#[test]
fn generated_solvable_worlds_have_a_route_and_walled_in_ones_none() {
    for p in files() {
        let name = p.file_name().unwrap().to_str().unwrap().to_string();
        let w = World::load(&p, &WorldOptions::default()).unwrap();
        let (s, g) = (w.start().unwrap(), w.goal().unwrap());
        let circle = shortest_path_m(&w, (s.x, s.y), g);
        if name.contains("walled") {
            assert_eq!(circle, None, "{name}");
            assert!(!footprint_route_exists(&w, s, g, 0.0), "{name}");
        } else {
            let d = circle.unwrap_or_else(|| panic!("{name}: no route for the circle"));
            assert!(d >= (s.x - g.0).hypot(s.y - g.1) - 0.01, "{name}");
            assert!(footprint_route_exists(&w, s, g, ROUTE_MARGIN_M), "{name}");
        }
    }
}
