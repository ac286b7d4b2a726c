//! Rota's own `.toml` scenes (schema in `worlds/README.md`): boxes, cylinders, thick wall
//! polylines, closed bounds, optional start, goal and GP9 home.

use serde::Deserialize;
use toml::Spanned;

use super::shapes::{Aabb, Disc, Rect, Shape};
use super::{Pose, WorldError};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    #[serde(default)]
    #[allow(dead_code)]
    name: Option<String>,
    #[serde(default)]
    #[allow(dead_code)]
    description: Option<String>,
    bounds: Spanned<[f64; 4]>,
    #[serde(default)]
    start: Option<Spanned<[f64; 3]>>,
    #[serde(default)]
    goal: Option<Spanned<[f64; 2]>>,
    #[serde(default)]
    gp9_home: Option<Spanned<[f64; 2]>>,
    #[serde(default, rename = "box")]
    boxes: Vec<Spanned<BoxSpec>>,
    #[serde(default, rename = "cylinder")]
    cylinders: Vec<Spanned<CylinderSpec>>,
    #[serde(default, rename = "wall")]
    walls: Vec<Spanned<WallSpec>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxSpec {
    centre: [f64; 2],
    size: [f64; 2],
    #[serde(default)]
    rotation_deg: Option<f64>,
    #[serde(default)]
    rotation: Option<f64>,
    #[serde(default)]
    #[allow(dead_code)]
    name: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CylinderSpec {
    centre: [f64; 2],
    radius: f64,
    #[serde(default)]
    #[allow(dead_code)]
    name: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WallSpec {
    points: Vec<[f64; 2]>,
    thickness: f64,
    #[serde(default)]
    #[allow(dead_code)]
    name: Option<String>,
}

/// A parsed scene.
pub(crate) struct Scene {
    pub shapes: Vec<Shape>,
    pub bounds: Aabb,
    pub start: Option<Pose>,
    pub goal: Option<(f64, f64)>,
    pub gp9_home: Option<(f64, f64)>,
}

/// 1-based line of byte `offset` in `text`.
pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Checks that a list of numbers is finite.
fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

pub(crate) fn parse(text: &str) -> Result<Scene, WorldError> {
    let file: SceneFile = toml::from_str(text).map_err(|e| WorldError::Parse {
        line: e.span().map_or(0, |s| line_of(text, s.start)),
        message: e.message().trim().to_string(),
    })?;
    let at = |span: std::ops::Range<usize>, message: String| WorldError::Parse {
        line: line_of(text, span.start),
        message,
    };
    let b = *file.bounds.get_ref();
    if !finite(&b) || b[0] >= b[2] || b[1] >= b[3] {
        return Err(at(
            file.bounds.span(),
            "`bounds` must be finite [x0, y0, x1, y1] with x0 < x1 and y0 < y1".into(),
        ));
    }
    let start = match &file.start {
        Some(s) => {
            let v = *s.get_ref();
            if !finite(&v) {
                return Err(at(s.span(), "`start` must be finite".into()));
            }
            if !inside(&b, v[0], v[1]) {
                return Err(at(s.span(), "`start` lies outside `bounds`".into()));
            }
            Some(Pose {
                x: v[0],
                y: v[1],
                theta: v[2],
            })
        }
        None => None,
    };
    let goal = match &file.goal {
        Some(s) => {
            let v = *s.get_ref();
            if !finite(&v) {
                return Err(at(s.span(), "`goal` must be finite".into()));
            }
            if !inside(&b, v[0], v[1]) {
                return Err(at(s.span(), "`goal` lies outside `bounds`".into()));
            }
            Some((v[0], v[1]))
        }
        None => None,
    };
    let gp9_home = match &file.gp9_home {
        Some(s) => {
            let v = *s.get_ref();
            if !finite(&v) || v[0].abs() > 90.0 || v[1].abs() > 180.0 {
                return Err(at(
                    s.span(),
                    "`gp9_home` must be [latitude, longitude] in degrees".into(),
                ));
            }
            Some((v[0], v[1]))
        }
        None => None,
    };
    let mut shapes = Vec::new();
    for sb in &file.boxes {
        let bx = sb.get_ref();
        let rot = match (bx.rotation_deg, bx.rotation) {
            (Some(_), Some(_)) => {
                return Err(at(
                    sb.span(),
                    "box: give `rotation` (rad) or `rotation_deg`, not both".into(),
                ))
            }
            (Some(d), None) => d.to_radians(),
            (None, Some(r)) => r,
            (None, None) => 0.0,
        };
        if !(finite(&bx.centre) && rot.is_finite() && bx.size[0] > 0.0 && bx.size[1] > 0.0) {
            return Err(at(
                sb.span(),
                "box: finite centre and positive size needed".into(),
            ));
        }
        if !finite(&bx.size) {
            return Err(at(sb.span(), "box: size must be finite".into()));
        }
        shapes.push(Shape::Rect(Rect::new(
            bx.centre[0],
            bx.centre[1],
            0.5 * bx.size[0],
            0.5 * bx.size[1],
            rot,
        )));
    }
    for sc in &file.cylinders {
        let c = sc.get_ref();
        if !(finite(&c.centre) && c.radius > 0.0 && c.radius.is_finite()) {
            return Err(at(
                sc.span(),
                "cylinder: finite centre and positive radius needed".into(),
            ));
        }
        shapes.push(Shape::Disc(Disc {
            cx: c.centre[0],
            cy: c.centre[1],
            r: c.radius,
        }));
    }
    for sw in &file.walls {
        let w = sw.get_ref();
        if !(w.thickness > 0.0 && w.thickness.is_finite()) {
            return Err(at(sw.span(), "wall: positive thickness needed".into()));
        }
        if w.points.len() < 2 || !w.points.iter().all(|p| finite(p)) {
            return Err(at(
                sw.span(),
                "wall: at least two finite points needed".into(),
            ));
        }
        let before = shapes.len();
        wall_shapes(&w.points, w.thickness, &mut shapes);
        if shapes.len() == before {
            return Err(at(
                sw.span(),
                "wall: all its segments have zero length".into(),
            ));
        }
    }
    Ok(Scene {
        shapes,
        bounds: b,
        start,
        goal,
        gp9_home,
    })
}

fn inside(b: &Aabb, x: f64, y: f64) -> bool {
    x >= b[0] && x <= b[2] && y >= b[1] && y <= b[3]
}

/// One rectangle per segment, `thickness` wide and centred on it. Segments are extended by
/// half the thickness past every joint (and past both ends of a closed polyline, whose first
/// and last points coincide) so corners close; open ends stop exactly at the given points.
pub(crate) fn wall_shapes(points: &[[f64; 2]], thickness: f64, out: &mut Vec<Shape>) {
    let n = points.len();
    let closed = n >= 3 && points[0] == points[n - 1];
    let half = 0.5 * thickness;
    for i in 0..n - 1 {
        let (a, b) = (points[i], points[i + 1]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = (dx * dx + dy * dy).sqrt();
        if len <= 1e-12 {
            continue;
        }
        let (ux, uy) = (dx / len, dy / len);
        let ext_a = if i > 0 || closed { half } else { 0.0 };
        let ext_b = if i + 2 < n || closed { half } else { 0.0 };
        let hl = 0.5 * (len + ext_a + ext_b);
        let mid = 0.5 * (ext_b - ext_a);
        let cx = 0.5 * (a[0] + b[0]) + ux * mid;
        let cy = 0.5 * (a[1] + b[1]) + uy * mid;
        out.push(Shape::Rect(Rect {
            cx,
            cy,
            hx: hl,
            hy: half,
            cos: ux,
            sin: uy,
        }));
    }
}
