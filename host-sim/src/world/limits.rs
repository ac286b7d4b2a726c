//! What a world may declare (worlds/README.md "Limits"): bounds within ±[`MAX_COORD_M`] and at
//! most [`MAX_AREA_M2`], at most [`MAX_SHAPES`] shapes, each finite, within the coordinate limit
//! and no larger than the bounds (plus [`MAX_SHAPE_OVERHANG_M`]). The spatial index of vector
//! worlds is bounded by construction ([`MAX_INDEX_ENTRIES`], see `vector.rs`), whatever the
//! shapes.
//!
//! Without these, a world file can make the simulator take gigabytes (large cylinders land in
//! every bucket of the index), wrap the index's offsets, or overflow the bounds' width to
//! infinity (bounds of ±1e308), which turns reachable goals into "impossible" ones.

use std::fmt;

use super::shapes::{Aabb, Shape};

/// Largest absolute coordinate of the bounds and of any shape's box, metres (100 km).
pub const MAX_COORD_M: f64 = 1e5;
/// Largest area of the bounds, square metres (10 x 10 km).
pub const MAX_AREA_M2: f64 = 1e8;
/// Most shapes a vector world may hold (each wall segment counts as one).
pub const MAX_SHAPES: usize = 100_000;
/// How far a shape's box side may exceed the bounds' longer side, metres: walls drawn along the
/// bounds stick out by half their thickness at each end.
pub const MAX_SHAPE_OVERHANG_M: f64 = 10.0;
/// Most (bucket, shape) entries in a vector world's spatial index (16 MB of `u32`s): the
/// buckets are made coarser until the index fits.
pub const MAX_INDEX_ENTRIES: usize = 4 * 1024 * 1024;

/// Largest world file read, bytes (128 MiB: the largest `.map` allowed, 64 Mi cells, is about
/// 64 MiB of text). Only regular files are read ([`crate::files`]).
pub const MAX_WORLD_FILE_LEN: u64 = 128 << 20;

/// A limit a world exceeds (each names what and by how much).
#[derive(Debug, Clone, PartialEq)]
pub enum LimitError {
    /// A bounds coordinate beyond ±[`MAX_COORD_M`].
    BoundsCoordinate {
        /// The coordinate, metres.
        value: f64,
    },
    /// The bounds enclose more than [`MAX_AREA_M2`].
    BoundsArea {
        /// Width, metres.
        width_m: f64,
        /// Height, metres.
        height_m: f64,
    },
    /// More than [`MAX_SHAPES`] shapes.
    TooManyShapes {
        /// Shapes declared (wall segments counted one by one).
        count: usize,
    },
    /// A shape's box is not finite or reaches beyond ±[`MAX_COORD_M`].
    ShapeCoordinate {
        /// Which shape: `cylinder` or `rectangle` (boxes and wall segments).
        kind: &'static str,
        /// 0-based index among the world's shapes.
        index: usize,
        /// Its bounding box, x0, y0, x1, y1, metres.
        aabb: [f64; 4],
    },
    /// A shape larger than the bounds: a side of its box exceeds the bounds' longer side plus
    /// [`MAX_SHAPE_OVERHANG_M`].
    ShapeTooLarge {
        /// Which shape: `cylinder` or `rectangle`.
        kind: &'static str,
        /// 0-based index among the world's shapes.
        index: usize,
        /// The longer side of its box, metres.
        side_m: f64,
        /// The most allowed here, metres.
        max_m: f64,
    },
}

/// A length for a message: plain up to a million, in exponent form beyond (1e308 has 309
/// digits).
struct Num(f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.abs() < 1e6 {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

impl fmt::Display for LimitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            LimitError::BoundsCoordinate { value } => write!(
                f,
                "bounds coordinate {} m is beyond the limit of ±{MAX_COORD_M} m",
                Num(value)
            ),
            LimitError::BoundsArea { width_m, height_m } => write!(
                f,
                "bounds of {} x {} m exceed the limit of {} m²",
                Num(width_m),
                Num(height_m),
                Num(MAX_AREA_M2)
            ),
            LimitError::TooManyShapes { count } => write!(
                f,
                "{count} shapes (wall segments counted one by one) exceed the limit of \
                 {MAX_SHAPES}"
            ),
            LimitError::ShapeCoordinate { kind, index, aabb } => write!(
                f,
                "{kind} #{index} spans x {} .. {}, y {} .. {} m: not finite or beyond \
                 ±{MAX_COORD_M} m",
                Num(aabb[0]),
                Num(aabb[2]),
                Num(aabb[1]),
                Num(aabb[3])
            ),
            LimitError::ShapeTooLarge {
                kind,
                index,
                side_m,
                max_m,
            } => write!(
                f,
                "{kind} #{index} is {} m across, larger than the bounds allow ({} m: their \
                 longer side plus {MAX_SHAPE_OVERHANG_M} m)",
                Num(side_m),
                Num(max_m)
            ),
        }
    }
}

impl std::error::Error for LimitError {}

/// Checks finite, ordered bounds against the coordinate and area limits.
pub(crate) fn check_bounds(b: Aabb) -> Result<(), LimitError> {
    if let Some(&value) = b.iter().find(|v| v.is_nan() || v.abs() > MAX_COORD_M) {
        return Err(LimitError::BoundsCoordinate { value });
    }
    let (width_m, height_m) = (b[2] - b[0], b[3] - b[1]);
    if width_m * height_m > MAX_AREA_M2 {
        return Err(LimitError::BoundsArea { width_m, height_m });
    }
    Ok(())
}

/// Checks the shapes of a vector world inside `bounds` (already checked).
pub(crate) fn check_shapes(shapes: &[Shape], bounds: Aabb) -> Result<(), LimitError> {
    if shapes.len() > MAX_SHAPES {
        return Err(LimitError::TooManyShapes {
            count: shapes.len(),
        });
    }
    let max_m = (bounds[2] - bounds[0]).max(bounds[3] - bounds[1]) + MAX_SHAPE_OVERHANG_M;
    for (index, s) in shapes.iter().enumerate() {
        let kind = match s {
            Shape::Rect(_) => "rectangle",
            Shape::Disc(_) => "cylinder",
        };
        let aabb = s.aabb();
        if aabb.iter().any(|v| v.is_nan() || v.abs() > MAX_COORD_M) {
            return Err(LimitError::ShapeCoordinate { kind, index, aabb });
        }
        let side_m = (aabb[2] - aabb[0]).max(aabb[3] - aabb[1]);
        if side_m > max_m {
            return Err(LimitError::ShapeTooLarge {
                kind,
                index,
                side_m,
                max_m,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::shapes::{Disc, Rect};

    #[test]
    fn bounds_beyond_the_coordinate_limit_are_named() {
        assert_eq!(
            check_bounds([-1e308, -5.0, 1e308, 5.0]),
            Err(LimitError::BoundsCoordinate { value: -1e308 })
        );
        assert_eq!(
            check_bounds([0.0, 0.0, 100_001.0, 1.0]),
            Err(LimitError::BoundsCoordinate { value: 100_001.0 })
        );
        assert_eq!(check_bounds([-1e5, -1.0, 1e5, 1.0]), Ok(()));
    }

    #[test]
    fn messages_stay_short_for_huge_values() {
        let e = LimitError::BoundsCoordinate { value: -1e308 };
        assert_eq!(
            e.to_string(),
            "bounds coordinate -1e308 m is beyond the limit of ±100000 m"
        );
        let e = LimitError::ShapeCoordinate {
            kind: "cylinder",
            index: 2,
            aabb: [1e300, -0.5, f64::INFINITY, 0.5],
        };
        assert_eq!(
            e.to_string(),
            "cylinder #2 spans x 1e300 .. inf, y -0.5 .. 0.5 m: not finite or beyond ±100000 m"
        );
    }

    #[test]
    fn bounds_over_the_area_limit_are_refused() {
        // 20 x 10 km: every coordinate within the limit, the area twice too much.
        assert_eq!(
            check_bounds([-10_000.0, -5_000.0, 10_000.0, 5_000.0]),
            Err(LimitError::BoundsArea {
                width_m: 20_000.0,
                height_m: 10_000.0
            })
        );
        assert_eq!(check_bounds([0.0, 0.0, 10_000.0, 10_000.0]), Ok(()));
    }

    #[test]
    fn shapes_are_counted_sized_and_placed() {
        let b = [0.0, 0.0, 1000.0, 1000.0];
        let disc = |r: f64| {
            Shape::Disc(Disc {
                cx: 500.0,
                cy: 500.0,
                r,
            })
        };
        assert_eq!(check_shapes(&[disc(1.0), disc(500.0)], b), Ok(()));
        assert!(matches!(
            check_shapes(&[disc(1.0), disc(1e4)], b),
            Err(LimitError::ShapeTooLarge {
                kind: "cylinder",
                index: 1,
                ..
            })
        ));
        let far = Shape::Rect(Rect::new(2e5, 0.0, 1.0, 1.0, 0.0));
        assert!(matches!(
            check_shapes(&[far], b),
            Err(LimitError::ShapeCoordinate {
                kind: "rectangle",
                index: 0,
                ..
            })
        ));
        let many = vec![disc(1.0); MAX_SHAPES + 1];
        assert_eq!(
            check_shapes(&many, b),
            Err(LimitError::TooManyShapes {
                count: MAX_SHAPES + 1
            })
        );
        assert_eq!(check_shapes(&many[..MAX_SHAPES], b), Ok(()));
    }
}
