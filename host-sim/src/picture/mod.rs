//! Mission pictures in the style of the thesis's Figures 5.5–5.7, readable without the README:
//! a title (world, planner, noise, seed, outcome), the map, and a legend with a scale bar.
//!
//! Layers, bottom to top: the firmware's map as it saw the floor (unknown grey, seen-free white),
//! grid lines, the true world's obstacles (translucent tan with a brown outline, so the firmware's
//! map shows through), the firmware's occupied cells (black, at least 3 px so a 1 cm cell is
//! visible), the driven path (blue), the planned route (dashed orange) with its corners, the
//! thesis planner's tree nodes (purple rings; ruled out: red crosses), the final footprint
//! (navy, with a heading tick), the start (green) and the goal (red target), and where the
//! firmware was really sent, the GPS goal (magenta diamond), when that is not the goal.
//!
//! Frames: the true world, path, footprint, start and goal are true-frame metres; the firmware's
//! map, route and tree are in the firmware's frame, which under GPS noise is offset from the truth
//! by the start-up GPS error and turned by the start-up heading error. [`PictureInput::
//! firmware_frame`] carries them into the true frame before drawing (the map raster by looking up
//! each pixel's true point in the firmware frame), so the map's walls lie on the true walls up to
//! the pose error, and the route starts at the robot.
//!
//! Scale: 100 px per metre while the view (the world's bounds plus 0.2 m of wall all round) is
//! at most 16 m across, else 1600 px over its larger side; small worlds are enlarged to at least
//! 400 px. PNG pictures are drawn with `tiny-skia` (anti-aliased, deterministic: the same input
//! gives the same bytes) and text from the `noto-sans-mono-bitmap` font bundled in that crate;
//! SVG pictures draw the same layers, title and legend as vector shapes (the firmware's
//! free/unknown raster as an embedded PNG).
//!
//! [`MissionPictures`] writes a mission's picture and, every S simulated seconds, numbered
//! frames (`rota-sim run --picture-every S`).

mod canvas;
mod frames;
pub mod layout;
mod raster;
mod svg;
pub mod text;

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};

use crate::metrics::FrameOffset;
use crate::truth::body::{BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M};
use rota_firmware::map::{Cell, OccupancyGrid};

pub use canvas::write_png;
pub(crate) use canvas::{Canvas, Rgb};
pub use frames::{frame_path, FrameSpec, MissionPictures, PicturesWritten};
pub use layout::{layout, Layout, LegendEntry, Swatch};

use crate::world::{Pose, World};

/// What the firmware's map says of a cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellState {
    /// No beam has touched it.
    Unknown,
    /// Beams crossed it.
    Free,
    /// It holds an obstacle.
    Occupied,
}

/// The firmware's map as a raster: the bounding box of its known cells, row 0 the northern edge.
#[derive(Debug, Clone, PartialEq)]
pub struct MapRaster {
    /// Columns (eastwards).
    pub cols: usize,
    /// Rows (southwards).
    pub rows: usize,
    /// Edge of a cell, metres.
    pub cell_m: f64,
    /// World x of the western edge of column 0, metres.
    pub west_m: f64,
    /// World y of the northern edge of row 0, metres.
    pub north_m: f64,
    /// Row-major states, `cols * rows` of them.
    pub cells: Vec<CellState>,
}

impl MapRaster {
    /// A map that knows nothing.
    pub fn empty(cell_m: f64) -> MapRaster {
        MapRaster {
            cols: 0,
            rows: 0,
            cell_m,
            west_m: 0.0,
            north_m: 0.0,
            cells: Vec::new(),
        }
    }

    /// The known part of `grid`.
    pub fn from_grid<const W: usize, const H: usize>(grid: &OccupancyGrid<W, H>) -> MapRaster {
        let cell_m = f64::from(grid.resolution_m());
        let cell = |c: usize, r: usize| Cell::new(c as u16, r as u16);
        let mut b = [usize::MAX, usize::MAX, 0, 0];
        for r in 0..H {
            for c in 0..W {
                if !grid.is_unknown(cell(c, r)) {
                    b = [b[0].min(c), b[1].min(r), b[2].max(c), b[3].max(r)];
                }
            }
        }
        if b[0] > b[2] {
            return MapRaster::empty(cell_m);
        }
        let (cols, rows) = (b[2] - b[0] + 1, b[3] - b[1] + 1);
        let mut cells = Vec::with_capacity(cols * rows);
        for r in b[1]..=b[3] {
            for c in b[0]..=b[2] {
                let k = cell(c, r);
                cells.push(if grid.is_occupied(k) {
                    CellState::Occupied
                } else if grid.is_unknown(k) {
                    CellState::Unknown
                } else {
                    CellState::Free
                });
            }
        }
        let nw = grid.cell_centre(cell(b[0], b[1]));
        MapRaster {
            cols,
            rows,
            cell_m,
            west_m: f64::from(nw.x) - 0.5 * cell_m,
            north_m: f64::from(nw.y) + 0.5 * cell_m,
            cells,
        }
    }

    /// The state at world point (`x`, `y`) metres; unknown off the raster.
    pub fn state_at(&self, x: f64, y: f64) -> CellState {
        let c = ((x - self.west_m) / self.cell_m).floor();
        let r = ((self.north_m - y) / self.cell_m).floor();
        if !(c >= 0.0 && r >= 0.0 && c < self.cols as f64 && r < self.rows as f64) {
            return CellState::Unknown;
        }
        // The fields are public: a raster shorter than cols x rows says nothing past its end.
        (r as usize)
            .checked_mul(self.cols)
            .and_then(|k| k.checked_add(c as usize))
            .and_then(|k| self.cells.get(k))
            .copied()
            .unwrap_or(CellState::Unknown)
    }

    /// Centres of the occupied cells, world metres.
    pub fn occupied_centres(&self) -> Vec<(f64, f64)> {
        let mut v = Vec::new();
        for (k, state) in self
            .cells
            .iter()
            .enumerate()
            .take(self.cols.saturating_mul(self.rows))
        {
            if *state == CellState::Occupied {
                let (r, c) = (k / self.cols, k % self.cols);
                v.push((
                    self.west_m + (c as f64 + 0.5) * self.cell_m,
                    self.north_m - (r as f64 + 0.5) * self.cell_m,
                ));
            }
        }
        v
    }
}

/// The title's facts.
#[derive(Debug, Clone, PartialEq)]
pub struct Caption {
    /// The world's name (its file name).
    pub world: String,
    /// The planner's name.
    pub planner: String,
    /// The noise model's name.
    pub noise: String,
    /// The noise seed.
    pub seed: u64,
    /// How the mission ended (`reached`, `timeout`, ...), or `None` while it runs (a frame).
    pub outcome: Option<String>,
    /// Simulated time of the picture, seconds.
    pub sim_time_s: f64,
    /// Frame number (1-based) for frames of a mission.
    pub frame: Option<u32>,
}

impl Caption {
    /// The title's lines: the world first, then planner, noise and seed, then the outcome and time.
    pub fn lines(&self) -> Vec<String> {
        let state = match &self.outcome {
            Some(o) => format!("outcome {o} after {:.1} s simulated", self.sim_time_s),
            None => format!("running, t = {:.1} s simulated", self.sim_time_s),
        };
        let state = match self.frame {
            Some(k) => format!("{state} (frame {k})"),
            None => state,
        };
        vec![
            self.world.clone(),
            format!(
                "planner {}  |  noise {}  |  seed {}",
                self.planner, self.noise, self.seed
            ),
            state,
        ]
    }
}

/// Everything a picture shows. Positions are metres: the firmware's layers (`map`,
/// `map_occupied`, `waypoints`, `tree_nodes`, `dead_nodes`) in the firmware's frame, carried into
/// the true frame by `firmware_frame`; everything else in the true world frame.
pub struct PictureInput<'a> {
    /// The true world.
    pub world: &'a World,
    /// The firmware's map (seen-free and unknown cells), firmware frame; `None` draws only
    /// `map_occupied`.
    pub map: Option<&'a MapRaster>,
    /// Centres of the occupied cells of the firmware's map, firmware frame.
    pub map_occupied: &'a [(f64, f64)],
    /// Edge of one map cell, metres.
    pub map_cell_m: f64,
    /// The true robot centre's path.
    pub trajectory: &'a [(f64, f64)],
    /// The planned route's corners, in order (the planner's waypoints), firmware frame; the
    /// route is drawn from `footprint_at_end`'s position, the robot, through them.
    pub waypoints: &'a [(f64, f64)],
    /// Nodes of the backtracking tree, firmware frame.
    pub tree_nodes: &'a [(f64, f64)],
    /// Tree nodes ruled out (status "impossible"), firmware frame.
    pub dead_nodes: &'a [(f64, f64)],
    /// Start position, true frame.
    pub start: (f64, f64),
    /// Goal position, true frame (the world's goal).
    pub goal: (f64, f64),
    /// Where the firmware was really sent, true frame ([`crate::metrics::gps_goal`]): drawn as
    /// a second goal marker and listed in the legend; `None`: only `goal`.
    pub gps_goal: Option<(f64, f64)>,
    /// The transform from the firmware's frame to the true frame, which the firmware's layers are
    /// drawn through; `None`: the two frames are one (no truth to compare with, as for real URG
    /// logs, or an offset too small to see), and the firmware's layers are drawn as given.
    pub firmware_frame: Option<FrameOffset>,
    /// Pose at which to outline the youBot's 580 x 380 mm footprint, if any.
    pub footprint_at_end: Option<Pose>,
    /// The title's lines (see [`Caption::lines`]); the first is drawn larger.
    pub title: &'a [String],
}

impl<'a> PictureInput<'a> {
    /// The true world alone, untitled: no map, path, route or tree, start and goal at the world's
    /// (the origin where it has none), no frame offset. Set the fields a picture shows with
    /// struct-update syntax (`PictureInput { trajectory: &path, ..PictureInput::bare(&world) }`).
    pub fn bare(world: &'a World) -> Self {
        let start = world.start().map_or((0.0, 0.0), |p| (p.x, p.y));
        PictureInput {
            world,
            map: None,
            map_occupied: &[],
            map_cell_m: 0.05,
            trajectory: &[],
            waypoints: &[],
            tree_nodes: &[],
            dead_nodes: &[],
            start,
            goal: world.goal().unwrap_or((0.0, 0.0)),
            gps_goal: None,
            firmware_frame: None,
            footprint_at_end: None,
            title: &[],
        }
    }
}

impl PictureInput<'_> {
    /// A firmware-frame point (m) where it is drawn, true frame (m); non-finite points as given.
    pub fn firmware_to_true(&self, p: (f64, f64)) -> (f64, f64) {
        match self.firmware_frame {
            Some(f) if finite(p) => f.to_true(p.0, p.1),
            _ => p,
        }
    }

    /// [`Self::firmware_to_true`] of every point.
    fn firmware_points(&self, pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
        pts.iter().map(|&p| self.firmware_to_true(p)).collect()
    }

    /// The firmware's occupied cells' centres, true frame (m).
    pub fn occupied_drawn(&self) -> Vec<(f64, f64)> {
        self.firmware_points(self.map_occupied)
    }

    /// The route's corners, true frame (m).
    pub fn waypoints_drawn(&self) -> Vec<(f64, f64)> {
        self.firmware_points(self.waypoints)
    }

    /// The tree's open nodes, true frame (m).
    pub fn tree_nodes_drawn(&self) -> Vec<(f64, f64)> {
        self.firmware_points(self.tree_nodes)
    }

    /// The tree's ruled-out nodes, true frame (m).
    pub fn dead_nodes_drawn(&self) -> Vec<(f64, f64)> {
        self.firmware_points(self.dead_nodes)
    }

    /// The GPS goal if it is drawn: given and finite.
    fn gps_goal_drawn(&self) -> Option<(f64, f64)> {
        self.gps_goal.filter(|p| finite(*p))
    }
}

/// Whether `offset` is worth drawing: a start-up shift of at least [`NEGLIGIBLE_SHIFT_M`] or a
/// turn of at least [`NEGLIGIBLE_TURN_DEG`]. Without noise the firmware's frame is within about
/// 2 mm of the truth (the GPS goal offset of every shipped world), which would move the drawing
/// by a fraction of a pixel and change nothing but anti-aliasing, so noiseless pictures stay
/// byte for byte as they were; under GPS noise the offset is 0.5–6 m.
pub fn drawn_offset(offset: Option<FrameOffset>) -> Option<FrameOffset> {
    offset.filter(|f| {
        f.shift_m() >= NEGLIGIBLE_SHIFT_M
            || f.rotation_rad().abs().to_degrees() >= NEGLIGIBLE_TURN_DEG
    })
}

/// Smallest start-up shift of the firmware frame that pictures draw, metres (half a pixel at the
/// nominal 100 px per metre).
pub const NEGLIGIBLE_SHIFT_M: f64 = 0.005;
/// Smallest start-up turn of the firmware frame that pictures draw, degrees (5 mm at 6 m).
pub const NEGLIGIBLE_TURN_DEG: f64 = 0.05;

/// Why a picture was not written.
#[derive(Debug)]
pub enum PictureError {
    /// The file name does not end in a format this module writes.
    Format(PathBuf),
    /// `--picture-every` was not a positive number of seconds (or too small, or too large).
    Period(String),
    /// `--picture-every` without `--picture` (the frames are named after it).
    FramesNeedPicture,
    /// A mission would have more frames than this.
    TooManyFrames(u32),
    /// The picture would be larger than [`MAX_PICTURE_PX`] on a side.
    TooLarge(u32, u32),
    /// Writing failed.
    Io(PathBuf, io::Error),
}

impl fmt::Display for PictureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PictureError::Format(p) => write!(
                f,
                "{}: the picture's file name must end in .png or .svg",
                p.display()
            ),
            PictureError::Period(s) => write!(
                f,
                "--picture-every takes simulated seconds from {MIN_FRAME_PERIOD_S} to {MAX_FRAME_PERIOD_S}, got `{s}`"
            ),
            PictureError::FramesNeedPicture => write!(
                f,
                "--picture-every needs --picture PATH.png (the frames are named PATH-0001.png, ...)"
            ),
            PictureError::TooManyFrames(n) => write!(
                f,
                "more than {n} frames: take a longer --picture-every"
            ),
            PictureError::TooLarge(w, h) => write!(f, "a picture of {w} x {h} px is too large"),
            PictureError::Io(p, e) => write!(f, "{}: {e}", p.display()),
        }
    }
}

impl std::error::Error for PictureError {}

/// Shortest frame period, simulated seconds (one control cycle).
pub const MIN_FRAME_PERIOD_S: f64 = 0.01;
/// Longest frame period, simulated seconds (a day: longer means one frame anyway).
pub const MAX_FRAME_PERIOD_S: f64 = 86_400.0;
/// Largest side of a whole picture (map, title and legend), pixels.
pub const MAX_PICTURE_PX: u32 = 4096;

/// Wall shown around the bounds, metres.
const VIEW_MARGIN_M: f64 = 0.2;
/// Nominal scale, pixels per metre.
const NOMINAL_PX_PER_M: f64 = 100.0;
/// Largest map side, pixels.
const MAX_SIDE_PX: f64 = 1600.0;
/// Smallest map side, pixels.
const MIN_SIDE_PX: f64 = 400.0;

/// A colour with opacity: red, green, blue, alpha.
pub type Rgba = [u8; 4];

/// The colours of the layers (also the legend's swatches).
pub mod palette {
    use super::Rgba;
    /// Page background (title and legend).
    pub const PAGE: Rgba = [250, 250, 247, 255];
    /// Text.
    pub const INK: Rgba = [20, 20, 20, 255];
    /// Cells the firmware has not seen.
    pub const UNKNOWN: Rgba = [196, 199, 204, 255];
    /// Cells the firmware has seen free.
    pub const FREE: Rgba = [255, 255, 255, 255];
    /// Grid lines.
    pub const GRID: Rgba = [60, 60, 60, 40];
    /// True obstacles' fill (translucent).
    pub const OBSTACLE: Rgba = [222, 150, 60, 120];
    /// True obstacles' outline.
    pub const OBSTACLE_EDGE: Rgba = [150, 85, 20, 255];
    /// The firmware's occupied cells.
    pub const OCCUPIED: Rgba = [15, 15, 15, 255];
    /// The driven path.
    pub const PATH: Rgba = [25, 95, 215, 255];
    /// The planned route and its corners.
    pub const ROUTE: Rgba = [240, 120, 0, 255];
    /// The thesis planner's open tree nodes.
    pub const NODE: Rgba = [140, 50, 200, 255];
    /// Tree nodes ruled out.
    pub const DEAD: Rgba = [205, 0, 0, 255];
    /// Start.
    pub const START: Rgba = [20, 160, 60, 255];
    /// Goal (the world's, true).
    pub const GOAL: Rgba = [225, 25, 40, 255];
    /// Where the firmware was really sent (the GPS goal).
    pub const GPS_GOAL: Rgba = [215, 0, 170, 255];
    /// Final footprint.
    pub const FOOTPRINT: Rgba = [0, 35, 110, 255];
    /// Halo around markers, so they read on any background.
    pub const HALO: Rgba = [255, 255, 255, 255];
}

/// The world-to-pixel mapping of a picture's map area.
#[derive(Debug, Clone, Copy)]
pub struct View {
    /// View box in metres: x0, y0, x1, y1.
    pub area: [f64; 4],
    /// Pixels per metre.
    pub scale: f64,
    /// Map area width, pixels.
    pub width: u32,
    /// Map area height, pixels.
    pub height: u32,
}

impl View {
    /// The view a picture of `world` uses.
    pub fn for_world(world: &World) -> View {
        let b = world.bounds();
        let area = [
            b[0] - VIEW_MARGIN_M,
            b[1] - VIEW_MARGIN_M,
            b[2] + VIEW_MARGIN_M,
            b[3] + VIEW_MARGIN_M,
        ];
        let side = (area[2] - area[0]).max(area[3] - area[1]);
        let mut scale = NOMINAL_PX_PER_M;
        if side * scale > MAX_SIDE_PX {
            scale = MAX_SIDE_PX / side;
        } else if side * scale < MIN_SIDE_PX {
            scale = MIN_SIDE_PX / side;
        }
        let px = |m: f64| ((m * scale).round() as u32).clamp(1, MAX_SIDE_PX as u32);
        View {
            area,
            scale,
            width: px(area[2] - area[0]),
            height: px(area[3] - area[1]),
        }
    }

    /// World point to map-area pixel coordinates (continuous; y down).
    pub fn to_px(&self, x: f64, y: f64) -> (f64, f64) {
        (
            (x - self.area[0]) * self.scale,
            (self.area[3] - y) * self.scale,
        )
    }

    /// World point at a map-area pixel's centre.
    fn at_px(&self, i: u32, j: u32) -> (f64, f64) {
        (
            self.area[0] + (i as f64 + 0.5) / self.scale,
            self.area[3] - (j as f64 + 0.5) / self.scale,
        )
    }
}

/// The picture's format, from its file name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// PNG (drawn here).
    Png,
    /// SVG (vector).
    Svg,
}

impl Format {
    /// The format `path`'s extension names (case-insensitive).
    pub fn of(path: &Path) -> Result<Format, PictureError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("png") => Ok(Format::Png),
            Some("svg") => Ok(Format::Svg),
            _ => Err(PictureError::Format(path.to_path_buf())),
        }
    }
}

/// Writes the picture; `.png` or `.svg` by the path's extension. The parent directory must exist.
pub fn write_picture(path: &Path, input: &PictureInput) -> Result<(), PictureError> {
    let format = Format::of(path)?;
    let io_err = |e| PictureError::Io(path.to_path_buf(), e);
    match format {
        Format::Png => {
            let bytes = png_bytes(input)?;
            std::fs::write(path, bytes).map_err(io_err)
        }
        Format::Svg => std::fs::write(path, svg::svg(input, &layout(input))).map_err(io_err),
    }
}

/// The PNG picture's bytes.
pub fn png_bytes(input: &PictureInput) -> Result<Vec<u8>, PictureError> {
    let l = layout(input);
    if l.width > MAX_PICTURE_PX || l.height > MAX_PICTURE_PX {
        return Err(PictureError::TooLarge(l.width, l.height));
    }
    let rgb = raster::render(input, &l);
    let title = input.title.join(" | ");
    let mut out = Vec::new();
    canvas::encode_png(
        &mut out,
        l.width,
        l.height,
        &rgb,
        &[("Title", &title), ("Software", "rota-sim")],
    )
    .map_err(|e| PictureError::Io(PathBuf::new(), e))?;
    Ok(out)
}

/// Side of a drawn occupied cell, pixels: the cell's own size, but at least 3 px so a 1 cm cell
/// shows at 100 px/m (and 3 px for a nonsense cell size).
fn occupied_side_px(cell_m: f64, scale: f64) -> f64 {
    let side = cell_m.abs() * scale;
    if side.is_finite() {
        side.clamp(3.0, 1e4)
    } else {
        3.0
    }
}

fn finite(p: (f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

fn footprint_corners(p: Pose) -> [(f64, f64); 4] {
    let (hl, hw) = (BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M);
    let (s, c) = p.theta.sin_cos();
    [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
        .map(|(u, v)| (p.x + c * u - s * v, p.y + s * u + c * v))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn offset(dx: f64, dy: f64, turn_deg: f64) -> FrameOffset {
        FrameOffset {
            est0: Pose {
                x: 1.0 + dx,
                y: -2.0 + dy,
                theta: 0.5 - turn_deg.to_radians(),
            },
            true0: Pose {
                x: 1.0,
                y: -2.0,
                theta: 0.5,
            },
        }
    }

    #[test]
    fn a_shifted_frame_moves_firmware_points_by_the_shift() {
        let world = World::parse(
            "bounds = [-5.0, -5.0, 5.0, 5.0]\n",
            crate::world::WorldFormat::Scene,
            &crate::world::WorldOptions::default(),
        )
        .unwrap();
        let occupied = [(0.25, 0.75), (f64::NAN, 1.0)];
        let mut input = PictureInput {
            map_occupied: &occupied,
            waypoints: &[(3.0, 4.0)],
            start: (0.0, 0.0),
            goal: (0.0, 0.0),
            ..PictureInput::bare(&world)
        };
        assert_eq!(input.occupied_drawn()[0], (0.25, 0.75));
        // The firmware frame 2 m east and 0.5 m south of the truth: drawn 2 m west, 0.5 m north.
        input.firmware_frame = Some(offset(2.0, -0.5, 0.0));
        let d = input.occupied_drawn();
        assert!(
            (d[0].0 + 1.75).abs() < 1e-12 && (d[0].1 - 1.25).abs() < 1e-12,
            "{d:?}"
        );
        assert!(
            d[1].0.is_nan(),
            "non-finite points stay so (and are not drawn)"
        );
        let w = input.waypoints_drawn();
        assert!((w[0].0 - 1.0).abs() < 1e-12 && (w[0].1 - 4.5).abs() < 1e-12);
    }

    #[test]
    fn offsets_below_a_pixel_are_drawn_as_none() {
        assert_eq!(drawn_offset(None), None);
        for small in [offset(0.001, -0.001, 0.0), offset(0.0, 0.004, 0.04)] {
            assert_eq!(drawn_offset(Some(small)), None, "{small:?}");
        }
        for big in [
            offset(0.006, 0.0, 0.0),
            offset(-1.5, 2.0, 3.0),
            offset(0.0, 0.0, -0.06),
        ] {
            assert_eq!(drawn_offset(Some(big)), Some(big), "{big:?}");
        }
    }
}
