//! Simulated worlds: what the emulated URG sees and what the true youBot footprint can touch.
//!
//! Three file formats (docs/interfaces.md "World files"), chosen by extension:
//! - `.toml` — Rota's scenes (boxes, cylinders, thick wall polylines, closed bounds; schema in
//!   `worlds/README.md`), parsed in `scene.rs`;
//! - `.map` — Moving AI grids, origin at the map centre, `cell_size_m` metres per cell;
//! - `.csv` — BARN cylinders `x_m,y_m,radius_m`, closed by walls at `bounds`.
//!
//! Everything outside a world's [`World::bounds`] is solid, so rays always end and a footprint
//! that leaves the bounds is in contact. Vector worlds bucket their shapes in a uniform grid;
//! grid worlds are walked cell by cell (with 8 x 8 blocks to skip empty space), so a ray or a
//! footprint query only touches what lies near it.

mod barn;
mod collision;
pub mod generate;
pub mod limits;
pub mod mission;
mod movingai;
pub mod scen;
mod scene;
pub(crate) mod shapes;
pub mod shortest;
mod vector;

use std::fmt;
use std::path::Path;

use crate::files::{read_regular_file, FileError};

pub use limits::LimitError;
pub(crate) use movingai::GridMap;
pub(crate) use vector::VectorScene;

/// Default metres per cell of `.map` worlds (docs/interfaces.md).
pub const DEFAULT_CELL_SIZE_M: f64 = 0.05;

/// A robot pose in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// East, metres.
    pub x: f64,
    /// North, metres.
    pub y: f64,
    /// Heading of the robot's forward axis, radians counter-clockwise from east.
    pub theta: f64,
}

/// Loading options (the `--cell-size` and `--bounds` command-line flags).
#[derive(Debug, Clone, Default)]
pub struct WorldOptions {
    /// Metres per `.map` cell; default [`DEFAULT_CELL_SIZE_M`]. Ignored by other formats.
    pub cell_size_m: Option<f64>,
    /// Free region `[x0, y0, x1, y1]` (m), closed by walls. `.csv`: default the cylinders'
    /// bounding box plus 1 m. `.toml`: replaces the file's `bounds`. `.map`: narrows the map
    /// (outside the map stays blocked).
    pub bounds: Option<[f64; 4]>,
}

/// World file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WorldFormat {
    /// Rota's `.toml` scene.
    Scene,
    /// Moving AI `.map` grid.
    MovingAi,
    /// BARN `.csv` cylinders.
    Cylinders,
}

impl WorldFormat {
    /// The format for a file extension (`toml`, `map`, `csv`, case-insensitive).
    pub fn from_extension(ext: &str) -> Option<Self> {
        match ext.to_ascii_lowercase().as_str() {
            "toml" => Some(WorldFormat::Scene),
            "map" => Some(WorldFormat::MovingAi),
            "csv" => Some(WorldFormat::Cylinders),
            _ => None,
        }
    }
}

/// Why a world could not be loaded.
#[derive(Debug)]
pub enum WorldError {
    /// The file could not be read.
    Io(std::io::Error),
    /// The text is malformed; `line` is 1-based (0 when the parser could not tell).
    Parse {
        /// 1-based line number, 0 if unknown.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The path's extension is not `.toml`, `.map` or `.csv` (the extension, possibly empty).
    UnknownExtension(String),
    /// The options are invalid, or the world is not closed (e.g. a `.csv` without cylinders
    /// and without bounds).
    Invalid(String),
    /// The world exceeds what a world may declare ([`limits`]: bounds, shape count and sizes).
    Limit(LimitError),
    /// The path is not a regular file, or the file is larger than
    /// [`limits::MAX_WORLD_FILE_LEN`] (it was not read).
    File(FileError),
}

impl fmt::Display for WorldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WorldError::Io(e) => write!(f, "cannot read world: {e}"),
            WorldError::Parse { line: 0, message } => write!(f, "bad world file: {message}"),
            WorldError::Parse { line, message } => {
                write!(f, "bad world file, line {line}: {message}")
            }
            WorldError::UnknownExtension(e) => write!(
                f,
                "unknown world file extension `{e}` (expected .toml, .map or .csv)"
            ),
            WorldError::Invalid(m) => write!(f, "invalid world: {m}"),
            WorldError::Limit(e) => write!(f, "world beyond the limits: {e}"),
            WorldError::File(e) => write!(f, "cannot read world: {e}"),
        }
    }
}

impl std::error::Error for WorldError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            WorldError::Io(e) => Some(e),
            WorldError::Limit(e) => Some(e),
            WorldError::File(e) => Some(e),
            _ => None,
        }
    }
}

impl From<LimitError> for WorldError {
    fn from(e: LimitError) -> Self {
        WorldError::Limit(e)
    }
}

impl From<std::io::Error> for WorldError {
    fn from(e: std::io::Error) -> Self {
        WorldError::Io(e)
    }
}

/// The solid geometry of a world.
#[derive(Debug, Clone)]
pub(crate) enum Geometry {
    Vector(VectorScene),
    Grid(GridMap),
}

/// A static 2-D world: obstacles, closed bounds, and the optional mission it carries.
#[derive(Debug, Clone)]
pub struct World {
    geometry: Geometry,
    start: Option<Pose>,
    goal: Option<(f64, f64)>,
    gp9_home: Option<(f64, f64)>,
}

fn check_bounds(b: [f64; 4]) -> Result<[f64; 4], WorldError> {
    if b.iter().all(|v| v.is_finite()) && b[0] < b[2] && b[1] < b[3] {
        limits::check_bounds(b)?;
        Ok(b)
    } else {
        Err(WorldError::Invalid(format!(
            "bounds {b:?} must be finite X0,Y0,X1,Y1 with X0 < X1 and Y0 < Y1"
        )))
    }
}

impl World {
    /// Loads a world file, choosing the format by extension (`.toml`, `.map`, `.csv`). Only a
    /// regular file of at most [`limits::MAX_WORLD_FILE_LEN`] bytes is read.
    pub fn load(path: &Path, options: &WorldOptions) -> Result<World, WorldError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_string();
        let format = WorldFormat::from_extension(&ext).ok_or(WorldError::UnknownExtension(ext))?;
        let bytes = read_regular_file(path, limits::MAX_WORLD_FILE_LEN).map_err(|e| match e {
            FileError::Io(kind) => WorldError::Io(kind.into()),
            other => WorldError::File(other),
        })?;
        let text = String::from_utf8(bytes).map_err(|e| {
            let offset = e.utf8_error().valid_up_to();
            let line = e.as_bytes()[..offset]
                .iter()
                .filter(|&&b| b == b'\n')
                .count()
                + 1;
            WorldError::Parse {
                line,
                message: "not valid UTF-8 text".into(),
            }
        })?;
        World::parse(&text, format, options)
    }

    /// Parses world text of the given format.
    pub fn parse(
        text: &str,
        format: WorldFormat,
        options: &WorldOptions,
    ) -> Result<World, WorldError> {
        let clip = options.bounds.map(check_bounds).transpose()?;
        match format {
            WorldFormat::Scene => {
                let s = scene::parse(text)?;
                let bounds = clip.unwrap_or(s.bounds);
                limits::check_bounds(bounds)?;
                limits::check_shapes(&s.shapes, bounds)?;
                Ok(World {
                    geometry: Geometry::Vector(VectorScene::new(s.shapes, bounds)),
                    start: s.start,
                    goal: s.goal,
                    gp9_home: s.gp9_home,
                })
            }
            WorldFormat::MovingAi => {
                let m = options.cell_size_m.unwrap_or(DEFAULT_CELL_SIZE_M);
                if !(m.is_finite() && m > 0.0) {
                    return Err(WorldError::Invalid(format!(
                        "cell size {m} m must be positive"
                    )));
                }
                let grid = GridMap::parse(text, m, clip)?;
                let b = grid.bounds();
                if !(b[0] < b[2] && b[1] < b[3]) {
                    return Err(WorldError::Invalid("bounds do not overlap the map".into()));
                }
                limits::check_bounds(b)?;
                Ok(World {
                    geometry: Geometry::Grid(grid),
                    start: None,
                    goal: None,
                    gp9_home: None,
                })
            }
            WorldFormat::Cylinders => {
                let (shapes, bbox) = barn::parse(text)?;
                let bounds = match (clip, bbox) {
                    (Some(b), _) => b,
                    (None, Some(b)) => {
                        let k = barn::DEFAULT_MARGIN_M;
                        [b[0] - k, b[1] - k, b[2] + k, b[3] + k]
                    }
                    (None, None) => {
                        return Err(WorldError::Invalid(
                            "a cylinder file without cylinders needs bounds".into(),
                        ))
                    }
                };
                limits::check_bounds(bounds)?;
                limits::check_shapes(&shapes, bounds)?;
                Ok(World {
                    geometry: Geometry::Vector(VectorScene::new(shapes, bounds)),
                    start: None,
                    goal: None,
                    gp9_home: None,
                })
            }
        }
    }

    /// The free region's box `[x0, y0, x1, y1]`, metres; outside it is solid.
    pub fn bounds(&self) -> [f64; 4] {
        match &self.geometry {
            Geometry::Vector(v) => v.bounds(),
            Geometry::Grid(g) => g.bounds(),
        }
    }

    /// The start pose the world file gives, if any.
    pub fn start(&self) -> Option<Pose> {
        self.start
    }

    /// The goal (x, y) in metres the world file gives, if any.
    pub fn goal(&self) -> Option<(f64, f64)> {
        self.goal
    }

    /// The GP9's home (latitude, longitude) in WGS-84 degrees, if the file sets one; else the
    /// simulated GP9's home is the world origin (docs/interfaces.md "Frames and units").
    pub fn gp9_home(&self) -> Option<(f64, f64)> {
        self.gp9_home
    }

    /// Distance (m) from `origin` along direction `angle` (rad, world frame) to the first
    /// obstacle surface, if within `max_range` (m). `Some(0.0)` when `origin` is inside solid.
    /// Non-finite input gives `None`.
    pub fn raycast(&self, origin: (f64, f64), angle: f64, max_range: f64) -> Option<f64> {
        if !(origin.0.is_finite() && origin.1.is_finite() && angle.is_finite())
            || max_range.is_nan()
        {
            return None;
        }
        if max_range < 0.0 {
            return None;
        }
        let (dy, dx) = angle.sin_cos();
        match &self.geometry {
            Geometry::Vector(v) => v.raycast(origin.0, origin.1, dx, dy, max_range),
            Geometry::Grid(g) => g.raycast(origin.0, origin.1, dx, dy, max_range),
        }
    }

    /// Smallest distance (m) between the robot's rectangular footprint (`half_length` along
    /// the heading, `half_width` across, metres) at `pose` and any obstacle or the bounds;
    /// 0.0 when they overlap or touch.
    pub fn footprint_clearance(&self, pose: Pose, half_length: f64, half_width: f64) -> f64 {
        collision::clearance(
            &self.geometry,
            &collision::footprint(pose, half_length, half_width),
        )
    }

    /// True if the youBot's true footprint (`truth::body`) centred on `p` keeps more than
    /// `margin_m` metres from every obstacle and the bounds at each of eight headings 45° apart:
    /// a place the robot can stand and turn (the benches pick starts and goals so).
    pub fn roomy_at(&self, p: (f64, f64), margin_m: f64) -> bool {
        use crate::truth::body::{BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M};
        (0..8).all(|k| {
            let pose = Pose {
                x: p.0,
                y: p.1,
                theta: k as f64 * std::f64::consts::FRAC_PI_4,
            };
            self.footprint_clearance(pose, BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M) > margin_m
        })
    }

    /// True if the footprint touches an obstacle anywhere on the motion from `from` to `to`:
    /// the centre moves on a straight line while the heading turns the short way round, both
    /// uniformly. Continuous (conservative advancement: each sub-step is no longer than the
    /// clearance at its start, at least 0.1 mm), so no obstacle thicker than 0.1 mm is tunnelled.
    pub fn swept_collision(&self, from: Pose, to: Pose, half_length: f64, half_width: f64) -> bool {
        collision::swept(&self.geometry, from, to, half_length, half_width)
    }

    /// True if the point (m) is inside an obstacle or outside the bounds.
    pub fn is_blocked(&self, x: f64, y: f64) -> bool {
        if !(x.is_finite() && y.is_finite()) {
            return true;
        }
        match &self.geometry {
            Geometry::Vector(v) => v.is_blocked(x, y),
            Geometry::Grid(g) => g.is_blocked(x, y),
        }
    }

    /// Distance (m) from the point to the nearest obstacle surface — a box side, a cylinder's
    /// circle, a wall segment's side, a blocked cell's edge or a face of the bounds walls —
    /// whether the point lies in free space or inside solid; at most `cap` (m), beyond which the
    /// answer is `cap`. Non-finite input gives `cap`.
    pub fn surface_distance(&self, x: f64, y: f64, cap: f64) -> f64 {
        if !(x.is_finite() && y.is_finite()) || cap.is_nan() {
            return cap;
        }
        let cap = cap.max(0.0);
        match &self.geometry {
            Geometry::Vector(v) => v.surface_distance_capped(x, y, cap),
            Geometry::Grid(g) => g.surface_distance_capped(x, y, cap),
        }
    }

    /// Distance (m) from the point to the nearest solid (0 inside solid or outside the bounds),
    /// at most `cap` (m). Cheaper than [`World::footprint_clearance`] for a point when `cap` is
    /// small.
    pub fn point_clearance(&self, x: f64, y: f64, cap: f64) -> f64 {
        if !(x.is_finite() && y.is_finite()) {
            return 0.0;
        }
        let p = shapes::Rect::new(x, y, 0.0, 0.0, 0.0);
        match &self.geometry {
            Geometry::Vector(v) => v.clearance_capped(&p, cap),
            Geometry::Grid(g) => g.clearance_capped(&p, cap),
        }
    }

    /// The geometry, for pictures.
    pub(crate) fn geometry(&self) -> &Geometry {
        &self.geometry
    }
}
