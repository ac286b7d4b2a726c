//! The SVG picture: the same layout and layers as the PNG, as vector shapes; the firmware's
//! free/unknown raster is an embedded PNG (one pixel per cell), its occupied cells are squares.

use std::fmt::Write as _;

use super::canvas::encode_png;
use super::layout::{Layout, Swatch, TextItem};
use super::palette::*;
use super::text::TextStyle;
use super::{finite, footprint_corners, occupied_side_px, CellState, PictureInput, Rgba};
use crate::world::shapes::Shape;
use crate::world::Geometry;

fn rgb(c: Rgba) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

fn opacity(c: Rgba) -> String {
    format!("{:.3}", f64::from(c[3]) / 255.0)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Standard base64 (RFC 4648, with padding).
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                s.push(A[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

fn text(s: &mut String, t: &TextItem) {
    let (size, weight) = match t.style {
        TextStyle::Title => (20, "bold"),
        TextStyle::Subtitle => (16, "normal"),
        TextStyle::Label => (13, "normal"),
    };
    // SVG places text by its baseline: about four fifths down the line.
    let base = t.y + t.style.line_px() * 4 / 5;
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{base}\" font-family=\"DejaVu Sans Mono, monospace\" font-size=\"{size}\" font-weight=\"{weight}\" fill=\"{}\">{}</text>",
        t.x,
        rgb(INK),
        escape(&t.text)
    );
}

fn circle(s: &mut String, x: f64, y: f64, r: f64, fill: Rgba) {
    let _ = writeln!(
        s,
        "<circle cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"{r}\" fill=\"{}\"/>",
        rgb(fill)
    );
}

fn ring(s: &mut String, x: f64, y: f64, r: f64, width: f64, c: Rgba) {
    let _ = writeln!(
        s,
        "<circle cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"{r}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{width}\"/>",
        rgb(c)
    );
}

fn start(s: &mut String, x: f64, y: f64) {
    circle(s, x, y, 9.5, HALO);
    circle(s, x, y, 7.5, START);
}

fn target(s: &mut String, x: f64, y: f64) {
    circle(s, x, y, 12.0, HALO);
    ring(s, x, y, 9.0, 3.0, GOAL);
    circle(s, x, y, 3.5, GOAL);
}

/// The GPS goal: a diamond outline and dot (as the PNG draws it).
fn diamond(s: &mut String, x: f64, y: f64) {
    let r = 10.0;
    let d = format!(
        "M{:.2} {:.2}L{:.2} {:.2}L{:.2} {:.2}L{:.2} {:.2}Z",
        x,
        y - r,
        x + r,
        y,
        x,
        y + r,
        x - r,
        y
    );
    for (c, w) in [(HALO, 6.0), (GPS_GOAL, 3.0)] {
        let _ = writeln!(
            s,
            "<path fill=\"none\" stroke=\"{}\" stroke-width=\"{w}\" stroke-linejoin=\"round\" d=\"{d}\"/>",
            rgb(c)
        );
    }
    circle(s, x, y, 3.5, GPS_GOAL);
}

fn cross(s: &mut String, x: f64, y: f64, r: f64, c: Rgba) {
    for (c, w) in [(HALO, 4.5), (c, 2.5)] {
        let _ = writeln!(
            s,
            "<path stroke=\"{}\" stroke-width=\"{w}\" stroke-linecap=\"round\" d=\"M{:.2} {:.2}L{:.2} {:.2}M{:.2} {:.2}L{:.2} {:.2}\"/>",
            rgb(c), x - r, y - r, x + r, y + r, x - r, y + r, x + r, y - r
        );
    }
}

fn polyline(s: &mut String, pts: &[(f64, f64)], c: Rgba, width: f64, extra: &str) {
    if pts.is_empty() {
        return;
    }
    let p: Vec<String> = pts.iter().map(|(x, y)| format!("{x:.2},{y:.2}")).collect();
    let _ = writeln!(
        s,
        "<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"{width}\" stroke-linejoin=\"round\" stroke-linecap=\"round\" {extra}points=\"{}\"/>",
        rgb(c),
        p.join(" ")
    );
}

fn route(s: &mut String, pts: &[(f64, f64)]) {
    polyline(s, pts, HALO, 5.0, "");
    polyline(
        s,
        pts,
        ROUTE,
        2.5,
        "stroke-dasharray=\"9 6\" style=\"stroke-linecap:butt\" ",
    );
}

/// The SVG document of `input` laid out as `l`.
pub(super) fn svg(input: &PictureInput, l: &Layout) -> String {
    let view = l.view;
    let (ox, oy) = (f64::from(l.map_origin.0), f64::from(l.map_origin.1));
    let p = |x: f64, y: f64| {
        let (a, b) = view.to_px(x, y);
        (a + ox, b + oy)
    };
    let pts = |v: &[(f64, f64)]| -> Vec<(f64, f64)> {
        v.iter()
            .filter(|q| finite(**q))
            .map(|&(x, y)| p(x, y))
            .filter(|q| q.0.abs() < 1e7 && q.1.abs() < 1e7)
            .collect()
    };
    let (w, h) = (l.width, l.height);
    let (mw, mh) = (view.width, view.height);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">"
    );
    let _ = writeln!(s, "<title>{}</title>", escape(&input.title.join(" | ")));
    let _ = writeln!(
        s,
        "<rect width=\"{w}\" height=\"{h}\" fill=\"{}\"/>",
        rgb(PAGE)
    );
    let _ = writeln!(
        s,
        "<defs><clipPath id=\"map\"><rect x=\"{ox}\" y=\"{oy}\" width=\"{mw}\" height=\"{mh}\"/></clipPath></defs>"
    );
    s.push_str("<g clip-path=\"url(#map)\">\n");
    // The firmware's floor: unknown everywhere, the known box as an image.
    let floor = if input.map.is_some() { UNKNOWN } else { FREE };
    let _ = writeln!(
        s,
        "<rect x=\"{ox}\" y=\"{oy}\" width=\"{mw}\" height=\"{mh}\" fill=\"{}\"/>",
        rgb(floor)
    );
    if let Some(m) = input.map.filter(|m| m.cols > 0 && m.rows > 0) {
        let mut img = Vec::with_capacity(3 * m.cells.len());
        for c in &m.cells {
            let c = if *c == CellState::Unknown {
                UNKNOWN
            } else {
                FREE
            };
            img.extend_from_slice(&c[..3]);
        }
        let mut png = Vec::new();
        if encode_png(&mut png, m.cols as u32, m.rows as u32, &img, &[]).is_ok() {
            // Placed by its firmware-frame north-west corner, then turned into the true frame.
            let place = match input.firmware_frame {
                None => {
                    let (x0, y0) = p(m.west_m, m.north_m);
                    format!("x=\"{x0:.2}\" y=\"{y0:.2}\"")
                }
                Some(f) => {
                    let (tx, ty) = f.to_true(m.west_m, m.north_m);
                    let (e, g) = p(tx, ty);
                    // Pixels have y down, so a counter-clockwise turn in the world is clockwise
                    // on the page: x' = c·x + s·y + e, y' = −s·x + c·y + g.
                    let (sn, c) = f.rotation_rad().sin_cos();
                    format!(
                        "x=\"0\" y=\"0\" transform=\"matrix({c:.9} {:.9} {sn:.9} {c:.9} {e:.2} {g:.2})\"",
                        -sn
                    )
                }
            };
            let _ = writeln!(
                s,
                "<image {place} width=\"{:.2}\" height=\"{:.2}\" preserveAspectRatio=\"none\" style=\"image-rendering:pixelated\" href=\"data:image/png;base64,{}\"/>",
                m.cols as f64 * m.cell_m * view.scale,
                m.rows as f64 * m.cell_m * view.scale,
                base64(&png)
            );
        }
    }
    // Grid lines.
    let a = view.area;
    let _ = writeln!(
        s,
        "<g stroke=\"{}\" stroke-opacity=\"{}\" stroke-width=\"1\">",
        rgb(GRID),
        opacity(GRID)
    );
    let g = l.grid_m;
    for k in (a[0] / g).ceil() as i64..=(a[2] / g).floor() as i64 {
        let (x, _) = p(k as f64 * g, 0.0);
        let _ = writeln!(
            s,
            "<line x1=\"{x:.2}\" y1=\"{oy}\" x2=\"{x:.2}\" y2=\"{}\"/>",
            oy + f64::from(mh)
        );
    }
    for k in (a[1] / g).ceil() as i64..=(a[3] / g).floor() as i64 {
        let (_, y) = p(0.0, k as f64 * g);
        let _ = writeln!(
            s,
            "<line x1=\"{ox}\" y1=\"{y:.2}\" x2=\"{}\" y2=\"{y:.2}\"/>",
            ox + f64::from(mw)
        );
    }
    s.push_str("</g>\n");
    // True obstacles, translucent, outlined; outside the bounds: wall.
    let b = input.world.bounds();
    let (bx0, by0) = p(b[0], b[3]);
    let (bx1, by1) = p(b[2], b[1]);
    let _ = writeln!(
        s,
        "<path fill=\"{}\" fill-opacity=\"{}\" stroke=\"{}\" stroke-width=\"1.5\" fill-rule=\"evenodd\" d=\"M{ox} {oy}h{mw}v{mh}h-{mw}Z M{bx0:.2} {by0:.2}H{bx1:.2}V{by1:.2}H{bx0:.2}Z\"/>",
        rgb(OBSTACLE),
        opacity(OBSTACLE),
        rgb(OBSTACLE_EDGE)
    );
    // The shapes once as a group at the fill's opacity (so overlaps are not darker), once outlined.
    let mut shapes = String::new();
    let outlined = matches!(input.world.geometry(), Geometry::Vector(_));
    {
        let s = &mut shapes;
        match input.world.geometry() {
            Geometry::Vector(v) => {
                for shape in v.shapes() {
                    match shape {
                        Shape::Rect(r) => {
                            let c = r.corners().map(|(x, y)| p(x, y));
                            let _ = writeln!(
                            *s,
                            "<polygon points=\"{:.2},{:.2} {:.2},{:.2} {:.2},{:.2} {:.2},{:.2}\"/>",
                            c[0].0, c[0].1, c[1].0, c[1].1, c[2].0, c[2].1, c[3].0, c[3].1
                        );
                        }
                        Shape::Disc(d) => {
                            let (cx, cy) = p(d.cx, d.cy);
                            let _ = writeln!(
                                *s,
                                "<circle cx=\"{cx:.2}\" cy=\"{cy:.2}\" r=\"{:.2}\"/>",
                                d.r * view.scale
                            );
                        }
                    }
                }
            }
            Geometry::Grid(g) => {
                // One rectangle per run of blocked cells in a row (no outline: it would show seams).
                let (_, _, m) = g.dims();
                let e = g.extent();
                for (row, c0, col) in g.blocked_runs() {
                    let (x0, y0) = p(e[0] + c0 as f64 * m, e[3] - row as f64 * m);
                    let (x1, y1) = p(e[0] + col as f64 * m, e[3] - (row + 1) as f64 * m);
                    let _ = writeln!(
                        s,
                        "<rect x=\"{x0:.2}\" y=\"{y0:.2}\" width=\"{:.2}\" height=\"{:.2}\"/>",
                        x1 - x0,
                        y1 - y0
                    );
                }
            }
        }
    }
    let _ = writeln!(
        s,
        "<g fill=\"{}\" opacity=\"{}\">\n{shapes}</g>",
        rgb(OBSTACLE),
        opacity(OBSTACLE)
    );
    if outlined {
        let _ = writeln!(
            s,
            "<g fill=\"none\" stroke=\"{}\" stroke-width=\"1.5\">\n{shapes}</g>",
            rgb(OBSTACLE_EDGE)
        );
    }
    // The firmware's occupied cells, at least 3 px.
    let side = occupied_side_px(input.map_cell_m, view.scale);
    let _ = writeln!(s, "<g fill=\"{}\">", rgb(OCCUPIED));
    for (x, y) in pts(&input.occupied_drawn()) {
        let _ = writeln!(
            s,
            "<rect x=\"{:.2}\" y=\"{:.2}\" width=\"{side:.2}\" height=\"{side:.2}\"/>",
            x - side / 2.0,
            y - side / 2.0
        );
    }
    s.push_str("</g>\n");
    let path = pts(input.trajectory);
    polyline(&mut s, &path, HALO, 5.0, "");
    polyline(&mut s, &path, PATH, 3.0, "");
    let corners = pts(&input.waypoints_drawn());
    if !corners.is_empty() {
        // From the robot (the footprint's pose) through the corners, as the PNG draws it.
        let robot = input.footprint_at_end.map(|q| (q.x, q.y));
        let line: Vec<(f64, f64)> = pts(robot.as_slice())
            .into_iter()
            .chain(corners.iter().copied())
            .collect();
        route(&mut s, &line);
    }
    for &(x, y) in &corners {
        circle(&mut s, x, y, 5.5, HALO);
        circle(&mut s, x, y, 4.0, ROUTE);
    }
    for (x, y) in pts(&input.tree_nodes_drawn()) {
        ring(&mut s, x, y, 6.5, 4.5, HALO);
        ring(&mut s, x, y, 6.5, 2.5, NODE);
    }
    for (x, y) in pts(&input.dead_nodes_drawn()) {
        cross(&mut s, x, y, 5.5, DEAD);
    }
    if let Some(pose) = input
        .footprint_at_end
        .filter(|q| q.x.is_finite() && q.y.is_finite() && q.theta.is_finite())
    {
        let c = pts(&footprint_corners(pose));
        if c.len() == 4 {
            let mut ring_pts = c.clone();
            ring_pts.push(c[0]);
            polyline(&mut s, &ring_pts, HALO, 4.0, "");
            polyline(&mut s, &ring_pts, FOOTPRINT, 2.0, "");
            let front = ((c[0].0 + c[3].0) / 2.0, (c[0].1 + c[3].1) / 2.0);
            polyline(&mut s, &[p(pose.x, pose.y), front], FOOTPRINT, 2.0, "");
        }
    }
    if let Some(&(x, y)) = pts(&[input.start]).first() {
        start(&mut s, x, y);
    }
    if let Some(&(x, y)) = pts(&[input.goal]).first() {
        target(&mut s, x, y);
    }
    if let Some(&(x, y)) = pts(input.gps_goal_drawn().as_slice()).first() {
        diamond(&mut s, x, y);
    }
    s.push_str("</g>\n");
    let _ = writeln!(
        s,
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#3c3c3c\"/>",
        ox - 0.5,
        oy - 0.5,
        mw + 1,
        mh + 1
    );
    legend(&mut s, l);
    for t in l.title.iter().chain(l.notes.iter()) {
        text(&mut s, t);
    }
    s.push_str("</svg>\n");
    s
}

fn legend(s: &mut String, l: &Layout) {
    let [x, y, w, h] = l.legend_box;
    let _ = writeln!(
        s,
        "<rect x=\"{x}\" y=\"{y}\" width=\"{w}\" height=\"{h}\" fill=\"#ffffff\" stroke=\"#969696\"/>"
    );
    let sx = f64::from(l.label_x - 38);
    for e in &l.legend {
        let cy = f64::from(e.y) + f64::from(TextStyle::Label.line_px()) / 2.0;
        let (x0, x1) = (sx, sx + 30.0);
        let cx = (x0 + x1) / 2.0;
        match e.swatch {
            Swatch::Fill(c, edge) => {
                let stroke = edge.map_or(String::new(), |e| {
                    format!(" stroke=\"{}\" stroke-width=\"1.5\"", rgb(e))
                });
                let _ = writeln!(
                    s,
                    "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"24\" height=\"16\" fill=\"{}\" fill-opacity=\"{}\"{stroke}/>",
                    x0 + 3.0,
                    cy - 8.0,
                    rgb(c),
                    opacity(c)
                );
            }
            Swatch::Line(c, width, _) => {
                polyline(s, &[(x0, cy), (x1, cy)], c, f64::from(width), "")
            }
            Swatch::Route => {
                route(s, &[(x0, cy), (x1, cy)]);
                circle(s, cx, cy, 5.5, HALO);
                circle(s, cx, cy, 4.0, ROUTE);
            }
            Swatch::Ring(c) => ring(s, cx, cy, 6.5, 2.5, c),
            Swatch::Cross(c) => cross(s, cx, cy, 5.5, c),
            Swatch::Disc(_) => start(s, cx, cy),
            Swatch::Target(_) => target(s, cx, cy),
            Swatch::Diamond(_) => diamond(s, cx, cy),
            Swatch::Footprint(c) => {
                let pts = [
                    (x0 + 1.0, cy - 6.0),
                    (x1 - 1.0, cy - 6.0),
                    (x1 - 1.0, cy + 6.0),
                    (x0 + 1.0, cy + 6.0),
                    (x0 + 1.0, cy - 6.0),
                ];
                polyline(s, &pts, c, 2.0, "");
                polyline(s, &[(cx, cy), (x1 - 1.0, cy)], c, 2.0, "");
            }
        }
        for (k, line) in e.label.iter().enumerate() {
            text(
                s,
                &TextItem {
                    x: l.label_x,
                    y: e.y + k as u32 * TextStyle::Label.line_px(),
                    text: line.clone(),
                    style: TextStyle::Label,
                },
            );
        }
    }
    let b = &l.scale_bar;
    let half = b.len_px / 2.0;
    let _ = writeln!(
        s,
        "<rect x=\"{}\" y=\"{}\" width=\"{half:.2}\" height=\"8\" fill=\"#141414\"/><rect x=\"{:.2}\" y=\"{}\" width=\"{half:.2}\" height=\"8\" fill=\"#ffffff\"/><rect x=\"{}\" y=\"{}\" width=\"{:.2}\" height=\"8\" fill=\"none\" stroke=\"#141414\"/>",
        b.x, b.y, f64::from(b.x) + half, b.y, b.x, b.y, b.len_px
    );
    let lw = TextStyle::Label.width_px(&b.label);
    for (x, t) in [
        (
            b.x.saturating_sub(TextStyle::Label.advance_px() / 2),
            "0".to_string(),
        ),
        (
            (b.x + b.len_px.round() as u32).saturating_sub(lw / 2),
            b.label.clone(),
        ),
    ] {
        text(
            s,
            &TextItem {
                x,
                y: b.y + 12,
                text: t,
                style: TextStyle::Label,
            },
        );
    }
}

#[cfg(test)]
mod tests {
    use super::base64;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
    }
}
