//! The PNG picture: the layout drawn with `tiny-skia`.

use tiny_skia::{
    Color, FillRule, LineCap, LineJoin, Mask, Paint, Path, PathBuilder, Pixmap, Rect, Stroke,
    StrokeDash, Transform,
};

use super::layout::{Layout, ScaleBar, Swatch, TextItem};
use super::palette::*;
use super::text::{self, TextStyle};
use super::{finite, footprint_corners, occupied_side_px, CellState, PictureInput, Rgba, View};
use crate::world::shapes::Shape;
use crate::world::Geometry;

/// How far outside the map area (pixels) a point may lie and still be drawn; further ones are
/// hostile or run away, and would make the whole path non-finite in f32.
const FAR_PX: f64 = 1e5;

fn paint(c: Rgba) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(c[0], c[1], c[2], c[3]);
    p.anti_alias = true;
    p
}

fn stroke(width: f32) -> Stroke {
    Stroke {
        width,
        line_cap: LineCap::Round,
        line_join: LineJoin::Round,
        ..Stroke::default()
    }
}

fn colour(c: Rgba) -> Color {
    Color::from_rgba8(c[0], c[1], c[2], c[3])
}

/// Draws onto a pixmap at a fixed offset, clipped by an optional mask.
struct Pen<'a> {
    pixmap: &'a mut Pixmap,
    at: Transform,
    mask: Option<&'a Mask>,
}

impl Pen<'_> {
    fn fill(&mut self, path: &Path, c: Rgba) {
        self.pixmap
            .fill_path(path, &paint(c), FillRule::Winding, self.at, self.mask);
    }

    fn fill_rule(&mut self, path: &Path, c: Rgba, rule: FillRule) {
        self.pixmap
            .fill_path(path, &paint(c), rule, self.at, self.mask);
    }

    fn stroke(&mut self, path: &Path, c: Rgba, s: &Stroke) {
        self.pixmap
            .stroke_path(path, &paint(c), s, self.at, self.mask);
    }

    fn circle(&mut self, x: f32, y: f32, r: f32, c: Rgba) {
        if let Some(p) = PathBuilder::from_circle(x, y, r) {
            self.fill(&p, c);
        }
    }

    fn ring(&mut self, x: f32, y: f32, r: f32, width: f32, c: Rgba) {
        if let Some(p) = PathBuilder::from_circle(x, y, r) {
            self.stroke(&p, c, &stroke(width));
        }
    }

    fn polyline(&mut self, pts: &[(f32, f32)], c: Rgba, s: &Stroke) {
        if let Some(p) = polyline(pts, false) {
            self.stroke(&p, c, s);
        }
    }

    fn cross(&mut self, x: f32, y: f32, r: f32, c: Rgba) {
        let mut pb = PathBuilder::new();
        pb.move_to(x - r, y - r);
        pb.line_to(x + r, y + r);
        pb.move_to(x - r, y + r);
        pb.line_to(x + r, y - r);
        if let Some(p) = pb.finish() {
            self.stroke(&p, HALO, &stroke(4.5));
            self.stroke(&p, c, &stroke(2.5));
        }
    }

    fn start(&mut self, x: f32, y: f32) {
        self.circle(x, y, 9.5, HALO);
        self.circle(x, y, 7.5, START);
    }

    fn target(&mut self, x: f32, y: f32) {
        self.circle(x, y, 12.0, HALO);
        self.ring(x, y, 9.0, 3.0, GOAL);
        self.circle(x, y, 3.5, GOAL);
    }

    /// The GPS goal: a diamond, so it reads apart from the true goal's round target even where
    /// the two overlap.
    fn diamond(&mut self, x: f32, y: f32) {
        let r = 10.0;
        if let Some(p) = polyline(&[(x, y - r), (x + r, y), (x, y + r), (x - r, y)], true) {
            self.stroke(&p, HALO, &stroke(6.0));
            self.stroke(&p, GPS_GOAL, &stroke(3.0));
        }
        self.circle(x, y, 3.5, GPS_GOAL);
    }
}

fn polyline(pts: &[(f32, f32)], close: bool) -> Option<Path> {
    let (first, rest) = pts.split_first()?;
    let mut pb = PathBuilder::new();
    pb.move_to(first.0, first.1);
    for p in rest {
        pb.line_to(p.0, p.1);
    }
    if close {
        pb.close();
    }
    pb.finish()
}

/// World points to map-area pixels, dropping non-finite and far-off ones.
fn to_px(view: &View, pts: &[(f64, f64)]) -> Vec<(f32, f32)> {
    let (w, h) = (f64::from(view.width), f64::from(view.height));
    pts.iter()
        .filter(|p| finite(**p))
        .map(|&(x, y)| view.to_px(x, y))
        .filter(|&(x, y)| x > -FAR_PX && y > -FAR_PX && x < w + FAR_PX && y < h + FAR_PX)
        .map(|(x, y)| (x as f32, y as f32))
        .collect()
}

/// Draws the picture; returns its RGB bytes (row-major, top row first).
pub(super) fn render(input: &PictureInput, l: &Layout) -> Vec<u8> {
    let Some(mut pixmap) = Pixmap::new(l.width, l.height) else {
        return vec![0; 3 * l.width as usize * l.height as usize];
    };
    pixmap.fill(colour(PAGE));
    let view = l.view;
    let (ox, oy) = l.map_origin;
    floor(&mut pixmap, input, l);
    let mut mask = Mask::new(l.width, l.height);
    if let Some(m) = mask.as_mut() {
        let w = l.width as usize;
        let data = m.data_mut();
        for j in oy..oy + view.height {
            let row = j as usize * w;
            data[row + ox as usize..row + (ox + view.width) as usize].fill(255);
        }
    }
    let mut pen = Pen {
        pixmap: &mut pixmap,
        at: Transform::from_translate(ox as f32, oy as f32),
        mask: mask.as_ref(),
    };
    grid_lines(&mut pen, &view, l.grid_m);
    obstacles(&mut pen, input, &view);
    occupied(&mut pen, input, &view);
    layers(&mut pen, input, &view);
    // The map's frame.
    pen.mask = None;
    pen.at = Transform::identity();
    if let Some(r) = Rect::from_xywh(
        ox as f32 - 0.5,
        oy as f32 - 0.5,
        view.width as f32 + 1.0,
        view.height as f32 + 1.0,
    ) {
        pen.stroke(
            &PathBuilder::from_rect(r),
            [60, 60, 60, 255],
            &Stroke::default(),
        );
    }
    legend(&mut pen, l);
    for t in l.title.iter().chain(l.notes.iter()) {
        draw_text(pen.pixmap, t);
    }
    let mut rgb = Vec::with_capacity(3 * l.width as usize * l.height as usize);
    for p in pixmap.pixels() {
        rgb.extend_from_slice(&[p.red(), p.green(), p.blue()]);
    }
    rgb
}

fn draw_text(pixmap: &mut Pixmap, t: &TextItem) {
    let ink = [INK[0], INK[1], INK[2]];
    text::draw(pixmap, t.x as i32, t.y as i32, &t.text, t.style, ink);
}

/// The firmware's view of the floor, cell by cell (nearest cell at each pixel's centre, looked up
/// in the firmware's frame).
fn floor(pixmap: &mut Pixmap, input: &PictureInput, l: &Layout) {
    let view = l.view;
    let (ox, oy) = l.map_origin;
    let w = l.width as usize;
    let px = |c: Rgba| {
        tiny_skia::PremultipliedColorU8::from_rgba(c[0], c[1], c[2], 255)
            .unwrap_or(tiny_skia::PremultipliedColorU8::TRANSPARENT)
    };
    let (unknown, free) = (px(UNKNOWN), px(FREE));
    // A pixel's firmware-frame point is affine in (i, j): one transform per picture, not per
    // pixel.
    let steps = input.firmware_frame.map(|f| {
        let at = |i, j| {
            let (x, y) = view.at_px(i, j);
            f.to_firmware(x, y)
        };
        let (o, e, s) = (at(0, 0), at(1, 0), at(0, 1));
        (o, (e.0 - o.0, e.1 - o.1), (s.0 - o.0, s.1 - o.1))
    });
    let pixels = pixmap.pixels_mut();
    for j in 0..view.height {
        for i in 0..view.width {
            let (x, y) = match steps {
                Some((o, di, dj)) => {
                    let (i, j) = (f64::from(i), f64::from(j));
                    (o.0 + i * di.0 + j * dj.0, o.1 + i * di.1 + j * dj.1)
                }
                None => view.at_px(i, j),
            };
            let known = match input.map {
                Some(m) => m.state_at(x, y) != CellState::Unknown,
                None => true,
            };
            pixels[(oy + j) as usize * w + (ox + i) as usize] = if known { free } else { unknown };
        }
    }
}

fn grid_lines(pen: &mut Pen, view: &View, step_m: f64) {
    let a = view.area;
    let mut pb = PathBuilder::new();
    let k0 = (a[0] / step_m).ceil() as i64;
    let k1 = (a[2] / step_m).floor() as i64;
    for k in k0..=k1 {
        // On a pixel centre, so a 1 px line stays 1 px.
        let (x, _) = view.to_px(k as f64 * step_m, 0.0);
        let x = x.floor() as f32 + 0.5;
        pb.move_to(x, 0.0);
        pb.line_to(x, view.height as f32);
    }
    for k in (a[1] / step_m).ceil() as i64..=(a[3] / step_m).floor() as i64 {
        let (_, y) = view.to_px(0.0, k as f64 * step_m);
        let y = y.floor() as f32 + 0.5;
        pb.move_to(0.0, y);
        pb.line_to(view.width as f32, y);
    }
    if let Some(p) = pb.finish() {
        let s = Stroke::default();
        let mut pt = paint(GRID);
        pt.anti_alias = false;
        pen.pixmap.stroke_path(&p, &pt, &s, pen.at, pen.mask);
    }
}

/// The true world's obstacles: one translucent union, then its outline.
fn obstacles(pen: &mut Pen, input: &PictureInput, view: &View) {
    let p = |x: f64, y: f64| {
        let (a, b) = view.to_px(x, y);
        (a as f32, b as f32)
    };
    let mut fill = PathBuilder::new();
    let mut edges = PathBuilder::new();
    match input.world.geometry() {
        Geometry::Vector(v) => {
            for shape in v.shapes() {
                match shape {
                    Shape::Rect(r) => {
                        let c = r.corners().map(|(x, y)| p(x, y));
                        fill.move_to(c[0].0, c[0].1);
                        for q in &c[1..] {
                            fill.line_to(q.0, q.1);
                        }
                        fill.close();
                    }
                    Shape::Disc(d) => {
                        let (cx, cy) = p(d.cx, d.cy);
                        fill.push_circle(cx, cy, (d.r * view.scale) as f32);
                    }
                }
            }
        }
        Geometry::Grid(g) => {
            let (gw, gh, m) = g.dims();
            let e = g.extent();
            let corner = |c: usize, r: usize| p(e[0] + c as f64 * m, e[3] - r as f64 * m);
            let blocked =
                |c: i64, r: i64| c >= 0 && r >= 0 && g.cell_blocked(c as usize, r as usize);
            for (row, c0, c1) in g.blocked_runs() {
                let (x0, y0) = corner(c0, row);
                let (x1, y1) = corner(c1, row + 1);
                if let Some(r) = Rect::from_ltrb(x0, y0, x1, y1) {
                    fill.push_rect(r);
                }
            }
            for row in 0..gh {
                // The outline: every side of a blocked cell that faces a free one.
                for c in 0..gw {
                    if !g.cell_blocked(c, row) {
                        continue;
                    }
                    let (ci, ri) = (c as i64, row as i64);
                    let sides = [
                        (!blocked(ci, ri - 1), (c, row), (c + 1, row)),
                        (!blocked(ci, ri + 1), (c, row + 1), (c + 1, row + 1)),
                        (!blocked(ci - 1, ri), (c, row), (c, row + 1)),
                        (!blocked(ci + 1, ri), (c + 1, row), (c + 1, row + 1)),
                    ];
                    for (open, a, b) in sides {
                        if open {
                            let (a, b) = (corner(a.0, a.1), corner(b.0, b.1));
                            edges.move_to(a.0, a.1);
                            edges.line_to(b.0, b.1);
                        }
                    }
                }
            }
        }
    }
    let fill = fill.finish();
    if let Some(f) = &fill {
        pen.fill(f, OBSTACLE);
    }
    // Outside the bounds: wall.
    let b = input.world.bounds();
    let (bx0, by0) = p(b[0], b[3]);
    let (bx1, by1) = p(b[2], b[1]);
    let mut out = PathBuilder::new();
    if let (Some(all), Some(inner)) = (
        Rect::from_xywh(
            -2.0,
            -2.0,
            view.width as f32 + 4.0,
            view.height as f32 + 4.0,
        ),
        Rect::from_ltrb(bx0, by0, bx1, by1),
    ) {
        out.push_rect(all);
        out.push_rect(inner);
        if let Some(o) = out.finish() {
            pen.fill_rule(&o, OBSTACLE, FillRule::EvenOdd);
            pen.stroke(&PathBuilder::from_rect(inner), OBSTACLE_EDGE, &stroke(1.5));
        }
    }
    let edge = stroke(1.5);
    match input.world.geometry() {
        Geometry::Vector(_) => {
            if let Some(f) = &fill {
                pen.stroke(f, OBSTACLE_EDGE, &edge);
            }
        }
        Geometry::Grid(_) => {
            if let Some(e) = edges.finish() {
                let mut s = edge;
                s.line_cap = LineCap::Square;
                pen.stroke(&e, OBSTACLE_EDGE, &s);
            }
        }
    }
}

/// The firmware's occupied cells, each at least 3 px so a 1 cm cell shows at 100 px/m.
fn occupied(pen: &mut Pen, input: &PictureInput, view: &View) {
    let side = occupied_side_px(input.map_cell_m, view.scale) as f32;
    let half = 0.5 * side;
    let mut pb = PathBuilder::new();
    for (x, y) in to_px(view, &input.occupied_drawn()) {
        if let Some(r) = Rect::from_xywh(x - half, y - half, side, side) {
            pb.push_rect(r);
        }
    }
    if let Some(p) = pb.finish() {
        pen.fill(&p, OCCUPIED);
    }
}

fn layers(pen: &mut Pen, input: &PictureInput, view: &View) {
    // Driven path.
    let path = to_px(view, input.trajectory);
    pen.polyline(&path, HALO, &stroke(5.0));
    pen.polyline(&path, PATH, &stroke(3.0));
    // Planned route and its corners.
    let route = to_px(view, &input.waypoints_drawn());
    route_line(pen, &route_from_robot(input, view, &route));
    for &(x, y) in &route {
        pen.circle(x, y, 5.5, HALO);
        pen.circle(x, y, 4.0, ROUTE);
    }
    for (x, y) in to_px(view, &input.tree_nodes_drawn()) {
        pen.ring(x, y, 6.5, 4.5, HALO);
        pen.ring(x, y, 6.5, 2.5, NODE);
    }
    for (x, y) in to_px(view, &input.dead_nodes_drawn()) {
        pen.cross(x, y, 5.5, DEAD);
    }
    if let Some(p) = input
        .footprint_at_end
        .filter(|p| p.x.is_finite() && p.y.is_finite() && p.theta.is_finite())
    {
        let c = to_px(view, &footprint_corners(p));
        if c.len() == 4 {
            let front = ((c[0].0 + c[3].0) / 2.0, (c[0].1 + c[3].1) / 2.0);
            let (cx, cy) = to_px(view, &[(p.x, p.y)]).first().copied().unwrap_or(front);
            if let Some(r) = polyline(&c, true) {
                pen.stroke(&r, HALO, &stroke(4.0));
                pen.stroke(&r, FOOTPRINT, &stroke(2.0));
            }
            pen.polyline(&[(cx, cy), front], FOOTPRINT, &stroke(2.0));
        }
    }
    if let Some(&(x, y)) = to_px(view, &[input.start]).first() {
        pen.start(x, y);
    }
    if let Some(&(x, y)) = to_px(view, &[input.goal]).first() {
        pen.target(x, y);
    }
    // Over the true goal: where the two overlap, the diamond still shows around the target.
    if let Some(&(x, y)) = to_px(view, input.gps_goal_drawn().as_slice()).first() {
        pen.diamond(x, y);
    }
}

/// The route as driven next: from the robot (the footprint's pose) through the corners.
fn route_from_robot(input: &PictureInput, view: &View, corners: &[(f32, f32)]) -> Vec<(f32, f32)> {
    let robot = input
        .footprint_at_end
        .map(|p| to_px(view, &[(p.x, p.y)]))
        .unwrap_or_default();
    if corners.is_empty() {
        return Vec::new();
    }
    robot.into_iter().chain(corners.iter().copied()).collect()
}

fn route_line(pen: &mut Pen, pts: &[(f32, f32)]) {
    pen.polyline(pts, HALO, &stroke(5.0));
    let mut s = stroke(2.5);
    s.line_cap = LineCap::Butt;
    s.dash = StrokeDash::new(vec![9.0, 6.0], 0.0);
    pen.polyline(pts, ROUTE, &s);
}

fn legend(pen: &mut Pen, l: &Layout) {
    let [x, y, w, h] = l.legend_box;
    if let Some(r) = Rect::from_xywh(x as f32, y as f32, w as f32, h as f32) {
        let r = PathBuilder::from_rect(r);
        pen.fill(&r, [255, 255, 255, 255]);
        pen.stroke(&r, [150, 150, 150, 255], &Stroke::default());
    }
    let sx = (l.label_x - 38) as f32;
    for e in &l.legend {
        let cy = e.y as f32 + TextStyle::Label.line_px() as f32 / 2.0;
        let (x0, x1) = (sx, sx + 30.0);
        let cx = (x0 + x1) / 2.0;
        match e.swatch {
            Swatch::Fill(c, edge) => {
                if let Some(r) = Rect::from_xywh(x0 + 3.0, cy - 8.0, 24.0, 16.0) {
                    let r = PathBuilder::from_rect(r);
                    pen.fill(&r, c);
                    if let Some(e) = edge {
                        pen.stroke(&r, e, &stroke(1.5));
                    }
                }
            }
            Swatch::Line(c, width, _) => {
                pen.polyline(&[(x0, cy), (x1, cy)], c, &stroke(width));
            }
            Swatch::Route => {
                route_line(pen, &[(x0, cy), (x1, cy)]);
                pen.circle(cx, cy, 5.5, HALO);
                pen.circle(cx, cy, 4.0, ROUTE);
            }
            Swatch::Ring(c) => pen.ring(cx, cy, 6.5, 2.5, c),
            Swatch::Cross(c) => pen.cross(cx, cy, 5.5, c),
            Swatch::Disc(_) => pen.start(cx, cy),
            Swatch::Target(_) => pen.target(cx, cy),
            Swatch::Diamond(_) => pen.diamond(cx, cy),
            Swatch::Footprint(c) => {
                let pts = [
                    (x0 + 1.0, cy - 6.0),
                    (x1 - 1.0, cy - 6.0),
                    (x1 - 1.0, cy + 6.0),
                    (x0 + 1.0, cy + 6.0),
                ];
                if let Some(r) = polyline(&pts, true) {
                    pen.stroke(&r, c, &stroke(2.0));
                }
                pen.polyline(&[(cx, cy), (x1 - 1.0, cy)], c, &stroke(2.0));
            }
        }
        for (k, line) in e.label.iter().enumerate() {
            draw_text(
                pen.pixmap,
                &TextItem {
                    x: l.label_x,
                    y: e.y + k as u32 * TextStyle::Label.line_px(),
                    text: line.clone(),
                    style: TextStyle::Label,
                },
            );
        }
    }
    scale_bar(pen, &l.scale_bar);
}

fn scale_bar(pen: &mut Pen, b: &ScaleBar) {
    let (x, y, len) = (b.x as f32, b.y as f32, b.len_px as f32);
    let half = len / 2.0;
    for (k, c) in [(0, [20, 20, 20, 255]), (1, [255, 255, 255, 255])] {
        if let Some(r) = Rect::from_xywh(x + k as f32 * half, y, half, 8.0) {
            pen.fill(&PathBuilder::from_rect(r), c);
        }
    }
    if let Some(r) = Rect::from_xywh(x, y, len, 8.0) {
        pen.stroke(
            &PathBuilder::from_rect(r),
            [20, 20, 20, 255],
            &Stroke::default(),
        );
    }
    let label_y = b.y + 12;
    draw_text(
        pen.pixmap,
        &TextItem {
            x: b.x.saturating_sub(TextStyle::Label.advance_px() / 2),
            y: label_y,
            text: "0".into(),
            style: TextStyle::Label,
        },
    );
    let lw = TextStyle::Label.width_px(&b.label);
    draw_text(
        pen.pixmap,
        &TextItem {
            x: (b.x + b.len_px.round() as u32).saturating_sub(lw / 2),
            y: label_y,
            text: b.label.clone(),
            style: TextStyle::Label,
        },
    );
}
