//! BARN cylinder worlds as CSV (`x_m,y_m,radius_m`, ../barn/README.md; docs/interfaces.md).

use super::shapes::{Aabb, Disc, Shape};
use super::WorldError;

/// Margin around the cylinders' bounding box when no bounds are given, metres (docs/interfaces.md).
pub(crate) const DEFAULT_MARGIN_M: f64 = 1.0;

/// Parses the CSV; returns the discs and their bounding box (None when there are none).
pub(crate) fn parse(text: &str) -> Result<(Vec<Shape>, Option<Aabb>), WorldError> {
    let err = |line: usize, message: String| WorldError::Parse { line, message };
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim()));
    let header = loop {
        match lines.next() {
            Some((_, "")) => continue,
            Some((n, l)) => break (n, l.trim_start_matches('\u{feff}')),
            None => {
                return Err(err(
                    1,
                    "empty file, expected header `x_m,y_m,radius_m`".into(),
                ))
            }
        }
    };
    let cols: Vec<&str> = header.1.split(',').map(str::trim).collect();
    if cols != ["x_m", "y_m", "radius_m"] {
        return Err(err(
            header.0,
            format!("expected header `x_m,y_m,radius_m`, found `{}`", header.1),
        ));
    }
    let mut shapes = Vec::new();
    let mut bbox: Option<Aabb> = None;
    for (n, line) in lines {
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != 3 {
            return Err(err(n, format!("expected 3 fields, found {}", fields.len())));
        }
        let mut v = [0.0f64; 3];
        for (slot, f) in v.iter_mut().zip(&fields) {
            *slot = f
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| err(n, format!("`{f}` is not a finite number")))?;
        }
        if v[2] <= 0.0 {
            return Err(err(n, format!("radius {} must be positive", v[2])));
        }
        let d = Disc {
            cx: v[0],
            cy: v[1],
            r: v[2],
        };
        let a = d.aabb();
        bbox = Some(match bbox {
            None => a,
            Some(b) => [
                b[0].min(a[0]),
                b[1].min(a[1]),
                b[2].max(a[2]),
                b[3].max(a[3]),
            ],
        });
        shapes.push(Shape::Disc(d));
    }
    Ok((shapes, bbox))
}
