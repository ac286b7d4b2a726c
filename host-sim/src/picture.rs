//! Mission pictures in the style of the thesis's Figures 5.5–5.7: the true world's obstacles
//! (light grey), the firmware's map (dark), the 1 m floor tiles, the true trajectory, the
//! waypoints and backtracking-tree nodes, start and goal.
//!
//! Scale: 100 px per metre while the view (the world's bounds plus 0.2 m of wall all round) is
//! at most 16 m across, else 1600 px over its larger side; small worlds are enlarged to at
//! least 400 px. PNG pictures are rasterised here (pixel-centre sampling, no anti-aliasing,
//! so output is deterministic); SVG pictures draw the same layers as vector shapes plus a title.

use std::io::{self, BufWriter, Write};
use std::path::Path;

use crate::truth::body::{BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M};

use crate::world::shapes::Shape;
use crate::world::{Geometry, Pose, World};

/// Everything a picture shows. Positions are world-frame metres.
pub struct PictureInput<'a> {
    /// The true world.
    pub world: &'a World,
    /// Centres of the occupied cells of the firmware's map.
    pub map_occupied: &'a [(f64, f64)],
    /// Edge of one map cell, metres.
    pub map_cell_m: f64,
    /// The true robot centre's path.
    pub trajectory: &'a [(f64, f64)],
    /// Waypoints the robot was sent to.
    pub waypoints: &'a [(f64, f64)],
    /// Nodes of the backtracking tree.
    pub tree_nodes: &'a [(f64, f64)],
    /// Tree nodes ruled out (status "impossible").
    pub dead_nodes: &'a [(f64, f64)],
    /// Start position.
    pub start: (f64, f64),
    /// Goal position.
    pub goal: (f64, f64),
    /// Pose at which to outline the youBot's 580 x 380 mm footprint, if any.
    pub footprint_at_end: Option<Pose>,
    /// Title (SVG only).
    pub title: &'a str,
}

/// Wall shown around the bounds, metres.
const VIEW_MARGIN_M: f64 = 0.2;
/// Nominal scale, pixels per metre.
const NOMINAL_PX_PER_M: f64 = 100.0;
/// Largest picture side, pixels.
const MAX_SIDE_PX: f64 = 1600.0;
/// Smallest picture side, pixels.
const MIN_SIDE_PX: f64 = 400.0;

/// A colour: red, green, blue.
pub(crate) type Rgb = [u8; 3];
const FLOOR: Rgb = [255, 255, 255];
const TILE: Rgb = [215, 215, 215];
const OBSTACLE: Rgb = [190, 190, 190];
const MAP: Rgb = [40, 40, 40];
const TRAJECTORY: Rgb = [30, 90, 210];
const WAYPOINT: Rgb = [240, 170, 0];
const NODE: Rgb = [130, 60, 190];
const DEAD: Rgb = [200, 0, 0];
const START: Rgb = [30, 160, 60];
const GOAL: Rgb = [225, 30, 30];
const FOOTPRINT: Rgb = [0, 40, 120];

fn hex(c: Rgb) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// The world-to-pixel mapping of a picture.
#[derive(Debug, Clone, Copy)]
pub struct View {
    /// View box in metres: x0, y0, x1, y1.
    pub area: [f64; 4],
    /// Pixels per metre.
    pub scale: f64,
    /// Picture width, pixels.
    pub width: u32,
    /// Picture height, pixels.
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

    /// World point to pixel coordinates (continuous; y down).
    pub fn to_px(&self, x: f64, y: f64) -> (f64, f64) {
        (
            (x - self.area[0]) * self.scale,
            (self.area[3] - y) * self.scale,
        )
    }

    /// World point at a pixel's centre.
    fn at_px(&self, i: u32, j: u32) -> (f64, f64) {
        (
            self.area[0] + (i as f64 + 0.5) / self.scale,
            self.area[3] - (j as f64 + 0.5) / self.scale,
        )
    }
}

/// Writes the picture; `.png` or `.svg` by the path's extension.
pub fn write_picture(path: &Path, input: &PictureInput) -> io::Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("png") => {
            let view = View::for_world(input.world);
            let canvas = rasterise(&view, input);
            write_png(path, canvas.w, canvas.h, &canvas.data, &[])
        }
        Some("svg") => {
            let mut file = BufWriter::new(std::fs::File::create(path)?);
            file.write_all(svg(input).as_bytes())?;
            file.flush()
        }
        _ => Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "picture path must end in .png or .svg",
        )),
    }
}

/// Writes an 8-bit RGB image of `width` x `height` pixels (`rgb`: 3 bytes per pixel, row-major,
/// top row first) as a PNG, with `text` as PNG `tEXt` chunks (keyword, value).
pub fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    rgb: &[u8],
    text: &[(&str, &str)],
) -> io::Result<()> {
    let file = BufWriter::new(std::fs::File::create(path)?);
    let mut enc = png::Encoder::new(file, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    for (keyword, value) in text {
        enc.add_text_chunk(keyword.to_string(), value.to_string())
            .map_err(io::Error::other)?;
    }
    let mut writer = enc.write_header().map_err(io::Error::other)?;
    writer.write_image_data(rgb).map_err(io::Error::other)?;
    writer.finish().map_err(io::Error::other)
}

/// An RGB raster, row-major, top row first.
pub(crate) struct Canvas {
    pub(crate) w: u32,
    pub(crate) h: u32,
    pub(crate) data: Vec<u8>,
}

impl Canvas {
    /// A `w` x `h` canvas filled with `c`.
    pub(crate) fn filled(w: u32, h: u32, c: Rgb) -> Canvas {
        let mut data = Vec::with_capacity(3 * w as usize * h as usize);
        for _ in 0..w as usize * h as usize {
            data.extend_from_slice(&c);
        }
        Canvas { w, h, data }
    }

    pub(crate) fn set(&mut self, i: i64, j: i64, c: Rgb) {
        if i >= 0 && j >= 0 && (i as u32) < self.w && (j as u32) < self.h {
            let k = 3 * (j as usize * self.w as usize + i as usize);
            self.data[k..k + 3].copy_from_slice(&c);
        }
    }

    /// Fills pixels whose centres lie in [x0, x1) x [y0, y1) (pixel units); at least one pixel.
    pub(crate) fn fill_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: Rgb) {
        let i0 = (x0 - 0.5).ceil() as i64;
        let j0 = (y0 - 0.5).ceil() as i64;
        let i1 = ((x1 - 0.5).ceil() as i64).max(i0 + 1);
        let j1 = ((y1 - 0.5).ceil() as i64).max(j0 + 1);
        for j in j0.max(0)..j1.min(self.h as i64) {
            for i in i0.max(0)..i1.min(self.w as i64) {
                self.set(i, j, c);
            }
        }
    }

    pub(crate) fn disc(&mut self, cx: f64, cy: f64, r: f64, c: Rgb) {
        let r2 = r * r;
        for j in (cy - r).floor() as i64..=(cy + r).ceil() as i64 {
            for i in (cx - r).floor() as i64..=(cx + r).ceil() as i64 {
                let dx = i as f64 + 0.5 - cx;
                let dy = j as f64 + 0.5 - cy;
                if dx * dx + dy * dy <= r2 {
                    self.set(i, j, c);
                }
            }
        }
    }

    fn ring(&mut self, cx: f64, cy: f64, r: f64, width: f64, c: Rgb) {
        let (ro, ri) = (
            (r + 0.5 * width).powi(2),
            (r - 0.5 * width).max(0.0).powi(2),
        );
        let e = r + width;
        for j in (cy - e).floor() as i64..=(cy + e).ceil() as i64 {
            for i in (cx - e).floor() as i64..=(cx + e).ceil() as i64 {
                let dx = i as f64 + 0.5 - cx;
                let dy = j as f64 + 0.5 - cy;
                let d = dx * dx + dy * dy;
                if d <= ro && d >= ri {
                    self.set(i, j, c);
                }
            }
        }
    }

    /// A line `width` px wide: discs stamped every half pixel along it.
    pub(crate) fn line(&mut self, a: (f64, f64), b: (f64, f64), width: f64, c: Rgb) {
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        if !len.is_finite() || len > 1e6 {
            return;
        }
        let n = (len * 2.0).ceil().max(1.0) as usize;
        let r = (0.5 * width).max(0.5);
        for k in 0..=n {
            let t = k as f64 / n as f64;
            self.disc(a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t, r, c);
        }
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

fn rasterise(view: &View, input: &PictureInput) -> Canvas {
    let (w, h) = (view.width, view.height);
    let mut cv = Canvas {
        w,
        h,
        data: vec![0; 3 * w as usize * h as usize],
    };
    // Floor, tiles and true obstacles, sampled at pixel centres.
    let tile_px = |v: f64| {
        // A pixel is on a tile line when an integer metre falls inside it.
        let lo = v - 0.5 / view.scale;
        let hi = v + 0.5 / view.scale;
        lo.ceil() <= hi.floor() || (lo.ceil() - hi).abs() < 1e-12
    };
    for j in 0..h {
        for i in 0..w {
            let (x, y) = view.at_px(i, j);
            let c = if input.world.is_blocked(x, y) {
                OBSTACLE
            } else if tile_px(x) || tile_px(y) {
                TILE
            } else {
                FLOOR
            };
            cv.set(i as i64, j as i64, c);
        }
    }
    // The firmware's map.
    let half = 0.5 * input.map_cell_m.abs();
    for &(x, y) in input.map_occupied.iter().filter(|p| finite(**p)) {
        let (x0, y0) = view.to_px(x - half, y + half);
        let (x1, y1) = view.to_px(x + half, y - half);
        cv.fill_rect(x0, y0, x1, y1, MAP);
    }
    // Trajectory.
    let pts: Vec<(f64, f64)> = input
        .trajectory
        .iter()
        .filter(|p| finite(**p))
        .map(|&(x, y)| view.to_px(x, y))
        .collect();
    for pair in pts.windows(2) {
        cv.line(pair[0], pair[1], 2.0, TRAJECTORY);
    }
    if let Some(p) = input
        .footprint_at_end
        .filter(|p| p.x.is_finite() && p.y.is_finite() && p.theta.is_finite())
    {
        let c = footprint_corners(p).map(|(x, y)| view.to_px(x, y));
        for k in 0..4 {
            cv.line(c[k], c[(k + 1) % 4], 1.5, FOOTPRINT);
        }
    }
    for &(x, y) in input.tree_nodes.iter().filter(|p| finite(**p)) {
        let (px, py) = view.to_px(x, y);
        cv.ring(px, py, 6.0, 2.0, NODE);
    }
    for &(x, y) in input.dead_nodes.iter().filter(|p| finite(**p)) {
        let (px, py) = view.to_px(x, y);
        cv.line((px - 5.0, py - 5.0), (px + 5.0, py + 5.0), 2.0, DEAD);
        cv.line((px - 5.0, py + 5.0), (px + 5.0, py - 5.0), 2.0, DEAD);
    }
    for &(x, y) in input.waypoints.iter().filter(|p| finite(**p)) {
        let (px, py) = view.to_px(x, y);
        cv.line((px - 7.0, py), (px + 7.0, py), 3.0, WAYPOINT);
        cv.line((px, py - 7.0), (px, py + 7.0), 3.0, WAYPOINT);
    }
    if finite(input.start) {
        let (px, py) = view.to_px(input.start.0, input.start.1);
        cv.disc(px, py, 7.0, START);
    }
    if finite(input.goal) {
        let (px, py) = view.to_px(input.goal.0, input.goal.1);
        cv.disc(px, py, 7.0, GOAL);
    }
    cv
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn svg(input: &PictureInput) -> String {
    let view = View::for_world(input.world);
    let p = |x: f64, y: f64| view.to_px(x, y);
    let mut s = String::new();
    let (w, h) = (view.width, view.height);
    s.push_str(&format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n"
    ));
    s.push_str(&format!("<title>{}</title>\n", escape(input.title)));
    s.push_str(&format!(
        "<rect width=\"{w}\" height=\"{h}\" fill=\"{}\"/>\n",
        hex(FLOOR)
    ));
    // Tiles at integer metres.
    let a = view.area;
    s.push_str(&format!(
        "<g stroke=\"{}\" stroke-width=\"1\">\n",
        hex(TILE)
    ));
    for k in a[0].ceil() as i64..=a[2].floor() as i64 {
        let (x, _) = p(k as f64, 0.0);
        s.push_str(&format!(
            "<line x1=\"{x:.2}\" y1=\"0\" x2=\"{x:.2}\" y2=\"{h}\"/>\n"
        ));
    }
    for k in a[1].ceil() as i64..=a[3].floor() as i64 {
        let (_, y) = p(0.0, k as f64);
        s.push_str(&format!(
            "<line x1=\"0\" y1=\"{y:.2}\" x2=\"{w}\" y2=\"{y:.2}\"/>\n"
        ));
    }
    s.push_str("</g>\n");
    // Solid outside the bounds: the view minus the bounds.
    let b = input.world.bounds();
    let (bx0, by0) = p(b[0], b[3]);
    let (bx1, by1) = p(b[2], b[1]);
    s.push_str(&format!(
        "<path fill=\"{}\" fill-rule=\"evenodd\" d=\"M0 0H{w}V{h}H0Z M{bx0:.2} {by0:.2}H{bx1:.2}V{by1:.2}H{bx0:.2}Z\"/>\n",
        hex(OBSTACLE)
    ));
    s.push_str(&format!("<g fill=\"{}\">\n", hex(OBSTACLE)));
    match input.world.geometry() {
        Geometry::Vector(v) => {
            for shape in v.shapes() {
                match shape {
                    Shape::Rect(r) => {
                        let c = r.corners().map(|(x, y)| p(x, y));
                        s.push_str(&format!(
                            "<polygon points=\"{:.2},{:.2} {:.2},{:.2} {:.2},{:.2} {:.2},{:.2}\"/>\n",
                            c[0].0, c[0].1, c[1].0, c[1].1, c[2].0, c[2].1, c[3].0, c[3].1
                        ));
                    }
                    Shape::Disc(d) => {
                        let (cx, cy) = p(d.cx, d.cy);
                        s.push_str(&format!(
                            "<circle cx=\"{cx:.2}\" cy=\"{cy:.2}\" r=\"{:.2}\"/>\n",
                            d.r * view.scale
                        ));
                    }
                }
            }
        }
        Geometry::Grid(g) => {
            // One rectangle per run of blocked cells in a row.
            let (gw, gh, m) = g.dims();
            let e = g.extent();
            for row in 0..gh {
                let mut col = 0;
                while col < gw {
                    if !g.cell_blocked(col, row) {
                        col += 1;
                        continue;
                    }
                    let c0 = col;
                    while col < gw && g.cell_blocked(col, row) {
                        col += 1;
                    }
                    let (x0, y0) = p(e[0] + c0 as f64 * m, e[3] - row as f64 * m);
                    let (x1, y1) = p(e[0] + col as f64 * m, e[3] - (row + 1) as f64 * m);
                    s.push_str(&format!(
                        "<rect x=\"{x0:.2}\" y=\"{y0:.2}\" width=\"{:.2}\" height=\"{:.2}\"/>\n",
                        x1 - x0,
                        y1 - y0
                    ));
                }
            }
        }
    }
    s.push_str("</g>\n");
    let half = 0.5 * input.map_cell_m.abs();
    let cell_px = (2.0 * half * view.scale).max(1.0);
    s.push_str(&format!("<g fill=\"{}\">\n", hex(MAP)));
    for &(x, y) in input.map_occupied.iter().filter(|q| finite(**q)) {
        let (x0, y0) = p(x - half, y + half);
        s.push_str(&format!(
            "<rect x=\"{x0:.2}\" y=\"{y0:.2}\" width=\"{cell_px:.2}\" height=\"{cell_px:.2}\"/>\n"
        ));
    }
    s.push_str("</g>\n");
    let traj: Vec<String> = input
        .trajectory
        .iter()
        .filter(|q| finite(**q))
        .map(|&(x, y)| {
            let (a, b) = p(x, y);
            format!("{a:.2},{b:.2}")
        })
        .collect();
    if !traj.is_empty() {
        s.push_str(&format!(
            "<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"2\" points=\"{}\"/>\n",
            hex(TRAJECTORY),
            traj.join(" ")
        ));
    }
    if let Some(pose) = input
        .footprint_at_end
        .filter(|q| q.x.is_finite() && q.y.is_finite() && q.theta.is_finite())
    {
        let c = footprint_corners(pose).map(|(x, y)| p(x, y));
        s.push_str(&format!(
            "<polygon fill=\"none\" stroke=\"{}\" stroke-width=\"1.5\" points=\"{:.2},{:.2} {:.2},{:.2} {:.2},{:.2} {:.2},{:.2}\"/>\n",
            hex(FOOTPRINT), c[0].0, c[0].1, c[1].0, c[1].1, c[2].0, c[2].1, c[3].0, c[3].1
        ));
    }
    for &(x, y) in input.tree_nodes.iter().filter(|q| finite(**q)) {
        let (a, b) = p(x, y);
        s.push_str(&format!(
            "<circle cx=\"{a:.2}\" cy=\"{b:.2}\" r=\"6\" fill=\"none\" stroke=\"{}\" stroke-width=\"2\"/>\n",
            hex(NODE)
        ));
    }
    for &(x, y) in input.dead_nodes.iter().filter(|q| finite(**q)) {
        let (a, b) = p(x, y);
        s.push_str(&format!(
            "<path stroke=\"{}\" stroke-width=\"2\" d=\"M{:.2} {:.2}L{:.2} {:.2}M{:.2} {:.2}L{:.2} {:.2}\"/>\n",
            hex(DEAD), a - 5.0, b - 5.0, a + 5.0, b + 5.0, a - 5.0, b + 5.0, a + 5.0, b - 5.0
        ));
    }
    for &(x, y) in input.waypoints.iter().filter(|q| finite(**q)) {
        let (a, b) = p(x, y);
        s.push_str(&format!(
            "<path stroke=\"{}\" stroke-width=\"3\" d=\"M{:.2} {b:.2}H{:.2}M{a:.2} {:.2}V{:.2}\"/>\n",
            hex(WAYPOINT), a - 7.0, a + 7.0, b - 7.0, b + 7.0
        ));
    }
    for (pt, c) in [(input.start, START), (input.goal, GOAL)] {
        if finite(pt) {
            let (a, b) = p(pt.0, pt.1);
            s.push_str(&format!(
                "<circle cx=\"{a:.2}\" cy=\"{b:.2}\" r=\"7\" fill=\"{}\"/>\n",
                hex(c)
            ));
        }
    }
    s.push_str(&format!(
        "<text x=\"8\" y=\"18\" font-family=\"sans-serif\" font-size=\"14\">{}</text>\n",
        escape(input.title)
    ));
    s.push_str("</svg>\n");
    s
}
