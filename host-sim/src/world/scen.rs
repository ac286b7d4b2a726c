//! Moving AI scenario files (`.map.scen`): start/goal pairs on a `.map` grid.
//!
//! Format (Sturtevant 2012; `data/movingai/README` in the workplace's reference set): a
//! `version 1` header line, then one scenario per line, tab (or space) separated:
//! `bucket map width height start_x start_y goal_x goal_y optimal_length`, where x is the column
//! and y the row of a cell, row 0 the top one, and `optimal_length` the 8-connected shortest
//! length in cells. The map column is a path relative to the `.scen` file's directory; older files
//! carry a hog2 path such as `maps/rooms/32room_000.map`, so when that path does not exist the
//! basename in the same directory is used.
//!
//! Cells become world metres by the `.map` rule of docs/interfaces.md (origin at the map centre):
//! x = (col + 0.5 − W/2)·M, y = (H/2 − row − 0.5)·M, M metres per cell (`--cell-size`).

use std::fmt;
use std::path::{Path, PathBuf};

use crate::files::{read_regular_file, FileError};

/// Largest `.scen` file read, bytes (the largest shipped one is under 1 MB).
pub const MAX_SCEN_FILE_LEN: u64 = 16 << 20;
/// Largest map side a scenario may name, cells (the `.map` loader's own limit is checked there).
const MAX_SIDE: usize = 1 << 16;

/// One scenario line.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The bucket (scenarios of similar optimal length share one; 0-based).
    pub bucket: u32,
    /// The map column as written (a path relative to the `.scen` file's directory).
    pub map: String,
    /// Map width, cells.
    pub width: usize,
    /// Map height, cells.
    pub height: usize,
    /// Start cell (column, row), row 0 at the top.
    pub start: (usize, usize),
    /// Goal cell (column, row), row 0 at the top.
    pub goal: (usize, usize),
    /// The 8-connected shortest length, cells (diagonal steps cost √2).
    pub optimal_length: f64,
}

/// Why a scenario file could not be used.
#[derive(Debug)]
pub enum ScenError {
    /// The file could not be read.
    Io(std::io::Error),
    /// Not a regular file, or larger than [`MAX_SCEN_FILE_LEN`].
    File(FileError),
    /// The text is malformed at this 1-based line.
    Parse {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The file has no scenario of this index.
    NoSuchIndex {
        /// The index asked for (0-based).
        index: usize,
        /// How many scenarios the file holds.
        count: usize,
    },
}

impl fmt::Display for ScenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenError::Io(e) => write!(f, "cannot read scenario file: {e}"),
            ScenError::File(e) => write!(f, "cannot read scenario file: {e}"),
            ScenError::Parse { line, message } => {
                write!(f, "bad scenario file, line {line}: {message}")
            }
            ScenError::NoSuchIndex { index, count } => write!(
                f,
                "no scenario {index}: the file holds {count} (indices 0..{count})"
            ),
        }
    }
}

impl std::error::Error for ScenError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ScenError::Io(e) => Some(e),
            ScenError::File(e) => Some(e),
            _ => None,
        }
    }
}

/// Parses a whole `.scen` text (see the module docs). Blank lines are skipped.
pub fn parse(text: &str) -> Result<Vec<Scenario>, ScenError> {
    let err = |line: usize, message: String| ScenError::Parse { line, message };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
    match lines.find(|(_, l)| !l.trim().is_empty()) {
        Some((_, l)) if l.split_whitespace().eq(["version", "1"]) => {}
        Some((n, l)) => return Err(err(n, format!("expected `version 1`, found `{l}`"))),
        None => return Err(err(1, "empty file, expected `version 1`".into())),
    }
    let mut out = Vec::new();
    for (n, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        // The map column is a path and may not hold tabs; split on tabs when there are any so
        // that a path with spaces survives, else on whitespace.
        let fields: Vec<&str> = if line.contains('\t') {
            line.split('\t').map(str::trim).collect()
        } else {
            line.split_whitespace().collect()
        };
        if fields.len() != 9 {
            return Err(err(n, format!("expected 9 fields, found {}", fields.len())));
        }
        let int = |i: usize, what: &str| -> Result<usize, ScenError> {
            fields[i]
                .parse::<usize>()
                .ok()
                .filter(|v| *v <= MAX_SIDE)
                .ok_or_else(|| err(n, format!("{what} `{}` is not a cell count", fields[i])))
        };
        let bucket = fields[0]
            .parse::<u32>()
            .map_err(|_| err(n, format!("bucket `{}` is not a whole number", fields[0])))?;
        let (width, height) = (int(2, "width")?, int(3, "height")?);
        let start = (int(4, "start_x")?, int(5, "start_y")?);
        let goal = (int(6, "goal_x")?, int(7, "goal_y")?);
        let optimal_length = fields[8]
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| err(n, format!("optimal length `{}` is not a length", fields[8])))?;
        if width == 0 || height == 0 {
            return Err(err(n, "map width and height must be positive".into()));
        }
        for (what, (c, r)) in [("start", start), ("goal", goal)] {
            if c >= width || r >= height {
                return Err(err(
                    n,
                    format!("{what} cell ({c}, {r}) is outside the {width} x {height} map"),
                ));
            }
        }
        if fields[1].is_empty() {
            return Err(err(n, "empty map column".into()));
        }
        out.push(Scenario {
            bucket,
            map: fields[1].to_string(),
            width,
            height,
            start,
            goal,
            optimal_length,
        });
    }
    Ok(out)
}

/// Reads and parses a `.scen` file (only a regular file of at most [`MAX_SCEN_FILE_LEN`]).
pub fn load(path: &Path) -> Result<Vec<Scenario>, ScenError> {
    let bytes = read_regular_file(path, MAX_SCEN_FILE_LEN).map_err(|e| match e {
        FileError::Io(kind) => ScenError::Io(kind.into()),
        other => ScenError::File(other),
    })?;
    let text = String::from_utf8_lossy(&bytes);
    parse(&text)
}

/// Scenario `index` (0-based, in file order, header not counted) of the `.scen` file at `path`.
pub fn load_index(path: &Path, index: usize) -> Result<Scenario, ScenError> {
    let mut all = load(path)?;
    let count = all.len();
    if index >= count {
        return Err(ScenError::NoSuchIndex { index, count });
    }
    Ok(all.swap_remove(index))
}

/// World coordinates (m) of the centre of cell (`col`, `row`) of a `width` x `height` map at
/// `cell_m` metres per cell (the `.map` rule of docs/interfaces.md; row 0 is the top).
pub fn cell_centre_m(
    col: usize,
    row: usize,
    width: usize,
    height: usize,
    cell_m: f64,
) -> (f64, f64) {
    (
        (col as f64 + 0.5 - width as f64 / 2.0) * cell_m,
        (height as f64 / 2.0 - row as f64 - 0.5) * cell_m,
    )
}

impl Scenario {
    /// The start cell's centre in world metres at `cell_m` metres per cell.
    pub fn start_m(&self, cell_m: f64) -> (f64, f64) {
        cell_centre_m(self.start.0, self.start.1, self.width, self.height, cell_m)
    }

    /// The goal cell's centre in world metres at `cell_m` metres per cell.
    pub fn goal_m(&self, cell_m: f64) -> (f64, f64) {
        cell_centre_m(self.goal.0, self.goal.1, self.width, self.height, cell_m)
    }

    /// The optimal length in metres at `cell_m` metres per cell.
    pub fn optimal_length_m(&self, cell_m: f64) -> f64 {
        self.optimal_length * cell_m
    }

    /// The start heading used for a mission, radians: facing the goal (a `.scen` gives none).
    pub fn start_heading_rad(&self) -> f64 {
        let s = self.start_m(1.0);
        let g = self.goal_m(1.0);
        if s == g {
            0.0
        } else {
            (g.1 - s.1).atan2(g.0 - s.0)
        }
    }

    /// The `.map` file this scenario names, for a `.scen` file at `scen_path`: the map column
    /// relative to the `.scen`'s directory if that file exists, else its basename there.
    pub fn map_path(&self, scen_path: &Path) -> PathBuf {
        let dir = scen_path.parent().unwrap_or(Path::new(""));
        let direct = dir.join(&self.map);
        if direct.is_file() {
            return direct;
        }
        match Path::new(&self.map).file_name() {
            Some(base) => dir.join(base),
            None => direct,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{World, WorldOptions};

    const TEXT: &str = "version 1\n\
        0\tmaps/rooms/tiny.map\t4\t3\t0\t0\t3\t2\t3.41421\n\
        \n\
        2\ttiny.map\t4\t3\t1\t2\t2\t0\t2.5\r\n";

    #[test]
    fn parses_fields_in_order() {
        let s = parse(TEXT).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].bucket, 0);
        assert_eq!(s[0].map, "maps/rooms/tiny.map");
        assert_eq!((s[0].width, s[0].height), (4, 3));
        assert_eq!(s[0].start, (0, 0));
        assert_eq!(s[0].goal, (3, 2));
        assert!((s[0].optimal_length - 3.41421).abs() < 1e-12);
        assert_eq!(s[1].bucket, 2);
        assert_eq!(s[1].start, (1, 2));
    }

    #[test]
    fn converts_cells_by_the_map_rule() {
        let s = &parse(TEXT).unwrap()[0];
        // Column 0 row 0 of a 4 x 3 map is the top-left cell: x = (0.5 − 2)·M, y = (1.5 − 0.5)·M.
        let (x, y) = s.start_m(0.5);
        assert!(
            (x + 0.75).abs() < 1e-12 && (y - 0.5).abs() < 1e-12,
            "{x} {y}"
        );
        let (x, y) = s.goal_m(0.5);
        assert!(
            (x - 0.75).abs() < 1e-12 && (y + 0.5).abs() < 1e-12,
            "{x} {y}"
        );
        assert!((s.optimal_length_m(0.5) - 1.707105).abs() < 1e-9);
    }

    #[test]
    fn cell_centres_land_in_the_same_cell_of_the_loaded_map() {
        // Row 0 (top) has its only free cell at column 1; row 2 (bottom) at column 3.
        let map = "type octile\nheight 3\nwidth 4\nmap\n@.@@\n@@@@\n@@@.\n";
        let m = 0.05;
        let w = World::parse(
            map,
            crate::world::WorldFormat::MovingAi,
            &WorldOptions {
                cell_size_m: Some(m),
                bounds: None,
            },
        )
        .unwrap();
        let (x, y) = cell_centre_m(1, 0, 4, 3, m);
        assert!(!w.is_blocked(x, y));
        let (x, y) = cell_centre_m(3, 2, 4, 3, m);
        assert!(!w.is_blocked(x, y));
        let (x, y) = cell_centre_m(0, 0, 4, 3, m);
        assert!(w.is_blocked(x, y));
    }

    #[test]
    fn refuses_bad_text_with_its_line() {
        let bad = [
            ("", 1),
            ("version 2\n", 1),
            ("version 1\n0\tm.map\t4\t3\t0\t0\t3\n", 2),
            ("version 1\n0\tm.map\t4\t3\t4\t0\t3\t2\t1\n", 2),
            ("version 1\n0\tm.map\t4\t3\t0\t0\t3\t2\t-1\n", 2),
            ("version 1\n0\tm.map\t4\t3\t0\t0\t3\t2\tNaN\n", 2),
            ("version 1\n\n\nx\tm.map\t4\t3\t0\t0\t3\t2\t1\n", 4),
            ("version 1\n0\tm.map\t0\t3\t0\t0\t0\t2\t1\n", 2),
        ];
        for (text, want) in bad {
            match parse(text) {
                Err(ScenError::Parse { line, .. }) => assert_eq!(line, want, "{text:?}"),
                other => panic!("{text:?}: {other:?}"),
            }
        }
    }

    #[test]
    fn index_out_of_range_is_an_error() {
        let dir = std::env::temp_dir().join(format!("rota-scen-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("tiny.map.scen");
        std::fs::write(&path, TEXT).unwrap();
        assert_eq!(load_index(&path, 1).unwrap().bucket, 2);
        assert!(matches!(
            load_index(&path, 2),
            Err(ScenError::NoSuchIndex { index: 2, count: 2 })
        ));
        // The hog2 path does not exist here: the basename next to the .scen is used.
        let s = load_index(&path, 0).unwrap();
        std::fs::write(dir.join("tiny.map"), "x").unwrap();
        assert_eq!(s.map_path(&path), dir.join("tiny.map"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn shipped_scenarios_parse_and_name_shipped_maps() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/movingai");
        let Ok(entries) = std::fs::read_dir(&dir) else {
            return;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.extension().and_then(|x| x.to_str()) != Some("scen") {
                continue;
            }
            let all = load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert!(!all.is_empty(), "{}", p.display());
            assert!(all[0].map_path(&p).is_file(), "{}", p.display());
        }
    }
}
