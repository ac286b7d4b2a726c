//! Primitive shapes of vector worlds: oriented rectangles and discs, with the exact
//! distance, containment and ray tests the world needs. All lengths in metres, angles in radians.

/// An oriented rectangle: centre, half extents along its own axes, and the unit vector of its
/// local x axis (cos, sin of its rotation, CCW from east).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rect {
    pub cx: f64,
    pub cy: f64,
    pub hx: f64,
    pub hy: f64,
    pub cos: f64,
    pub sin: f64,
}

/// A disc (the footprint of a vertical cylinder).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Disc {
    pub cx: f64,
    pub cy: f64,
    pub r: f64,
}

/// One obstacle of a vector world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Shape {
    Rect(Rect),
    Disc(Disc),
}

/// Axis-aligned bounding box, x0, y0, x1, y1 (m).
pub(crate) type Aabb = [f64; 4];

impl Rect {
    /// Rectangle centred at (`cx`, `cy`), half extents `hx`, `hy` (m), rotated `theta` rad CCW.
    pub fn new(cx: f64, cy: f64, hx: f64, hy: f64, theta: f64) -> Self {
        Rect {
            cx,
            cy,
            hx,
            hy,
            cos: theta.cos(),
            sin: theta.sin(),
        }
    }

    /// An axis-aligned rectangle from its corners.
    pub fn from_aabb(b: Aabb) -> Self {
        Rect {
            cx: 0.5 * (b[0] + b[2]),
            cy: 0.5 * (b[1] + b[3]),
            hx: 0.5 * (b[2] - b[0]),
            hy: 0.5 * (b[3] - b[1]),
            cos: 1.0,
            sin: 0.0,
        }
    }

    /// World point to the rectangle's local frame.
    #[inline]
    fn local(&self, x: f64, y: f64) -> (f64, f64) {
        let dx = x - self.cx;
        let dy = y - self.cy;
        (
            self.cos * dx + self.sin * dy,
            -self.sin * dx + self.cos * dy,
        )
    }

    /// The four corners, counter-clockwise.
    pub fn corners(&self) -> [(f64, f64); 4] {
        let ax = (self.cos * self.hx, self.sin * self.hx);
        let ay = (-self.sin * self.hy, self.cos * self.hy);
        [
            (self.cx + ax.0 + ay.0, self.cy + ax.1 + ay.1),
            (self.cx - ax.0 + ay.0, self.cy - ax.1 + ay.1),
            (self.cx - ax.0 - ay.0, self.cy - ax.1 - ay.1),
            (self.cx + ax.0 - ay.0, self.cy + ax.1 - ay.1),
        ]
    }

    /// Bounding box.
    pub fn aabb(&self) -> Aabb {
        let ex = (self.cos * self.hx).abs() + (self.sin * self.hy).abs();
        let ey = (self.sin * self.hx).abs() + (self.cos * self.hy).abs();
        [self.cx - ex, self.cy - ey, self.cx + ex, self.cy + ey]
    }

    /// True if the point is inside or on the boundary.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let (lx, ly) = self.local(x, y);
        lx.abs() <= self.hx && ly.abs() <= self.hy
    }

    /// Distance from a point to the rectangle, 0 inside.
    pub fn point_distance(&self, x: f64, y: f64) -> f64 {
        let (lx, ly) = self.local(x, y);
        let dx = (lx.abs() - self.hx).max(0.0);
        let dy = (ly.abs() - self.hy).max(0.0);
        (dx * dx + dy * dy).sqrt()
    }

    /// Distance from a point to the rectangle's boundary (its surface), inside or outside, metres.
    pub fn surface_distance(&self, x: f64, y: f64) -> f64 {
        let (lx, ly) = self.local(x, y);
        let ex = lx.abs() - self.hx;
        let ey = ly.abs() - self.hy;
        if ex <= 0.0 && ey <= 0.0 {
            // Inside: the nearest side.
            (-ex).min(-ey)
        } else {
            let dx = ex.max(0.0);
            let dy = ey.max(0.0);
            (dx * dx + dy * dy).sqrt()
        }
    }

    /// Ray parameter of the first boundary crossing from outside, for a unit direction (dx, dy);
    /// Some(0) when the origin is inside.
    pub fn raycast(&self, ox: f64, oy: f64, dx: f64, dy: f64) -> Option<f64> {
        let (lx, ly) = self.local(ox, oy);
        let ldx = self.cos * dx + self.sin * dy;
        let ldy = -self.sin * dx + self.cos * dy;
        let mut t0 = f64::NEG_INFINITY;
        let mut t1 = f64::INFINITY;
        for (o, d, h) in [(lx, ldx, self.hx), (ly, ldy, self.hy)] {
            if d.abs() < 1e-300 {
                if o.abs() > h {
                    return None;
                }
            } else {
                let a = (-h - o) / d;
                let b = (h - o) / d;
                let (a, b) = if a < b { (a, b) } else { (b, a) };
                t0 = t0.max(a);
                t1 = t1.min(b);
            }
        }
        if t0 > t1 || t1 < 0.0 {
            None
        } else {
            Some(t0.max(0.0))
        }
    }

    /// Separating-axis test: true if the two rectangles overlap or touch.
    pub fn overlaps(&self, other: &Rect) -> bool {
        let axes = [
            (self.cos, self.sin),
            (-self.sin, self.cos),
            (other.cos, other.sin),
            (-other.sin, other.cos),
        ];
        let dcx = other.cx - self.cx;
        let dcy = other.cy - self.cy;
        for (ax, ay) in axes {
            let ra = self.hx * (self.cos * ax + self.sin * ay).abs()
                + self.hy * (-self.sin * ax + self.cos * ay).abs();
            let rb = other.hx * (other.cos * ax + other.sin * ay).abs()
                + other.hy * (-other.sin * ax + other.cos * ay).abs();
            if (dcx * ax + dcy * ay).abs() > ra + rb {
                return false;
            }
        }
        true
    }

    /// Distance between two rectangles, 0 when they overlap. For disjoint convex polygons the
    /// closest pair always includes a corner of one of them, so corner-to-rectangle distances
    /// both ways give the exact answer.
    pub fn distance(&self, other: &Rect) -> f64 {
        if self.overlaps(other) {
            return 0.0;
        }
        let mut best = f64::INFINITY;
        for (x, y) in self.corners() {
            best = best.min(other.point_distance(x, y));
        }
        for (x, y) in other.corners() {
            best = best.min(self.point_distance(x, y));
        }
        best
    }
}

impl Disc {
    /// Bounding box.
    pub fn aabb(&self) -> Aabb {
        [
            self.cx - self.r,
            self.cy - self.r,
            self.cx + self.r,
            self.cy + self.r,
        ]
    }

    /// True if the point is inside or on the boundary.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let dx = x - self.cx;
        let dy = y - self.cy;
        dx * dx + dy * dy <= self.r * self.r
    }

    /// Distance from a point to the disc's circle (its surface), inside or outside, metres.
    pub fn surface_distance(&self, x: f64, y: f64) -> f64 {
        ((x - self.cx).hypot(y - self.cy) - self.r).abs()
    }

    /// Ray parameter of the first crossing for a unit direction; Some(0) when inside.
    pub fn raycast(&self, ox: f64, oy: f64, dx: f64, dy: f64) -> Option<f64> {
        let fx = ox - self.cx;
        let fy = oy - self.cy;
        let c = fx * fx + fy * fy - self.r * self.r;
        if c <= 0.0 {
            return Some(0.0);
        }
        let b = fx * dx + fy * dy;
        if b >= 0.0 {
            return None;
        }
        let disc = b * b - c;
        if disc < 0.0 {
            return None;
        }
        // c > 0 and b < 0: both roots positive; the smaller one, written to avoid cancellation.
        Some(c / (-b + disc.sqrt()))
    }
}

impl Shape {
    /// Bounding box.
    pub fn aabb(&self) -> Aabb {
        match self {
            Shape::Rect(r) => r.aabb(),
            Shape::Disc(d) => d.aabb(),
        }
    }

    /// True if the point is inside or on the boundary.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        match self {
            Shape::Rect(r) => r.contains(x, y),
            Shape::Disc(d) => d.contains(x, y),
        }
    }

    /// First hit along a unit-direction ray.
    pub fn raycast(&self, ox: f64, oy: f64, dx: f64, dy: f64) -> Option<f64> {
        match self {
            Shape::Rect(r) => r.raycast(ox, oy, dx, dy),
            Shape::Disc(d) => d.raycast(ox, oy, dx, dy),
        }
    }

    /// Distance from a point to the shape's surface, inside or outside, metres.
    pub fn surface_distance(&self, x: f64, y: f64) -> f64 {
        match self {
            Shape::Rect(r) => r.surface_distance(x, y),
            Shape::Disc(d) => d.surface_distance(x, y),
        }
    }

    /// Distance to a rectangle (a robot footprint), 0 on overlap.
    pub fn rect_distance(&self, fp: &Rect) -> f64 {
        match self {
            Shape::Rect(r) => r.distance(fp),
            Shape::Disc(d) => (fp.point_distance(d.cx, d.cy) - d.r).max(0.0),
        }
    }
}

/// Distance from a rectangle to the outside of the box `b` (the solid beyond a world's bounds):
/// 0 when any corner is on or outside the box.
pub(crate) fn inside_distance(fp: &Rect, b: &Aabb) -> f64 {
    let mut best = f64::INFINITY;
    for (x, y) in fp.corners() {
        let d = (x - b[0]).min(b[2] - x).min(y - b[1]).min(b[3] - y);
        best = best.min(d);
    }
    best.max(0.0)
}

/// Distance from a point to the boundary of box `b` (the inner faces of a world's bounds walls),
/// from inside or outside, metres.
pub(crate) fn box_surface_distance(b: &Aabb, x: f64, y: f64) -> f64 {
    let inside = x >= b[0] && x <= b[2] && y >= b[1] && y <= b[3];
    if inside {
        (x - b[0]).min(b[2] - x).min(y - b[1]).min(b[3] - y)
    } else {
        let dx = (b[0] - x).max(x - b[2]).max(0.0);
        let dy = (b[1] - y).max(y - b[3]).max(0.0);
        (dx * dx + dy * dy).sqrt()
    }
}

/// Parameter at which a ray from inside box `b` leaves it (unit direction); 0 when outside.
pub(crate) fn exit_distance(b: &Aabb, ox: f64, oy: f64, dx: f64, dy: f64) -> f64 {
    if ox < b[0] || ox > b[2] || oy < b[1] || oy > b[3] {
        return 0.0;
    }
    let mut t = f64::INFINITY;
    if dx > 0.0 {
        t = t.min((b[2] - ox) / dx);
    } else if dx < 0.0 {
        t = t.min((b[0] - ox) / dx);
    }
    if dy > 0.0 {
        t = t.min((b[3] - oy) / dy);
    } else if dy < 0.0 {
        t = t.min((b[1] - oy) / dy);
    }
    t.max(0.0)
}

/// Clips a ray to a box: the (entry, exit) parameters, if the ray meets it at t >= 0.
pub(crate) fn clip_ray(b: &Aabb, ox: f64, oy: f64, dx: f64, dy: f64) -> Option<(f64, f64)> {
    let mut t0: f64 = 0.0;
    let mut t1 = f64::INFINITY;
    for (o, d, lo, hi) in [(ox, dx, b[0], b[2]), (oy, dy, b[1], b[3])] {
        if d.abs() < 1e-300 {
            if o < lo || o > hi {
                return None;
            }
        } else {
            let a = (lo - o) / d;
            let c = (hi - o) / d;
            let (a, c) = if a < c { (a, c) } else { (c, a) };
            t0 = t0.max(a);
            t1 = t1.min(c);
        }
    }
    if t0 > t1 {
        None
    } else {
        Some((t0, t1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rect_raycast_and_distance() {
        let r = Rect::new(2.0, 0.0, 0.5, 1.0, 0.0);
        assert!((r.raycast(0.0, 0.0, 1.0, 0.0).unwrap() - 1.5).abs() < 1e-12);
        assert_eq!(r.raycast(0.0, 0.0, -1.0, 0.0), None);
        assert_eq!(r.raycast(2.0, 0.0, -1.0, 0.0), Some(0.0));
        assert!((r.point_distance(0.0, 0.0) - 1.5).abs() < 1e-12);
        assert!((r.point_distance(3.5, 2.0) - (1.0f64 + 1.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn crossed_rects_overlap_without_corner_inside() {
        let a = Rect::new(0.0, 0.0, 2.0, 0.1, 0.0);
        let b = Rect::new(0.0, 0.0, 0.1, 2.0, 0.0);
        assert!(a.overlaps(&b));
        assert_eq!(a.distance(&b), 0.0);
        let c = Rect::new(0.0, 1.0, 2.0, 0.1, 0.0);
        assert!((a.distance(&c) - 0.8).abs() < 1e-12);
    }

    #[test]
    fn disc_ray() {
        let d = Disc {
            cx: 3.0,
            cy: 0.0,
            r: 1.0,
        };
        assert!((d.raycast(0.0, 0.0, 1.0, 0.0).unwrap() - 2.0).abs() < 1e-12);
        assert_eq!(d.raycast(0.0, 0.0, 0.0, 1.0), None);
    }
}
