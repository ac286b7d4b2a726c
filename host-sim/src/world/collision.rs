//! Footprint clearance and continuous (swept) collision of the robot's rectangle.

use super::shapes::Rect;
use super::{Geometry, Pose};

/// Smallest sub-step of a swept check, metres of point travel: grazing contact closer than this
/// may be stepped over, so only obstacles thinner than this could be tunnelled.
const MIN_STEP_M: f64 = 1e-4;
/// First search radius of an exact clearance query, metres (doubled until it covers the answer).
const FIRST_RADIUS_M: f64 = 0.25;

/// The footprint rectangle at `pose`.
pub(crate) fn footprint(pose: Pose, half_length: f64, half_width: f64) -> Rect {
    Rect::new(
        pose.x,
        pose.y,
        half_length.abs(),
        half_width.abs(),
        pose.theta,
    )
}

fn capped(g: &Geometry, fp: &Rect, cap: f64) -> f64 {
    match g {
        Geometry::Vector(v) => v.clearance_capped(fp, cap),
        Geometry::Grid(m) => m.clearance_capped(fp, cap),
    }
}

fn upper(g: &Geometry, fp: &Rect) -> f64 {
    match g {
        Geometry::Vector(v) => v.clearance_upper_bound(fp),
        Geometry::Grid(m) => m.clearance_upper_bound(fp),
    }
}

/// Exact clearance: search windows that double until one holds the nearest obstacle; the
/// distance to the bounds caps the search.
pub(crate) fn clearance(g: &Geometry, fp: &Rect) -> f64 {
    if !(fp.cx.is_finite()
        && fp.cy.is_finite()
        && fp.cos.is_finite()
        && fp.hx.is_finite()
        && fp.hy.is_finite())
    {
        return 0.0;
    }
    let top = upper(g, fp);
    let mut r = FIRST_RADIUS_M;
    loop {
        if r >= top {
            return capped(g, fp, top);
        }
        let c = capped(g, fp, r);
        if c < r {
            return c;
        }
        r *= 2.0;
    }
}

/// Continuous collision check by conservative advancement.
pub(crate) fn swept(g: &Geometry, from: Pose, to: Pose, hl: f64, hw: f64) -> bool {
    let vals = [from.x, from.y, from.theta, to.x, to.y, to.theta, hl, hw];
    if !vals.iter().all(|v| v.is_finite()) {
        return true;
    }
    let dx = to.x - from.x;
    let dy = to.y - from.y;
    let dtheta = wrap(to.theta - from.theta);
    let radius = (hl * hl + hw * hw).sqrt();
    // Upper bound on how far any footprint point travels over the whole motion.
    let travel = (dx * dx + dy * dy).sqrt() + dtheta.abs() * radius;
    let at = |s: f64| Pose {
        x: from.x + dx * s,
        y: from.y + dy * s,
        theta: from.theta + dtheta * s,
    };
    let mut s = 0.0f64;
    loop {
        let remaining = travel * (1.0 - s);
        let c = capped(g, &footprint(at(s), hl, hw), remaining + MIN_STEP_M);
        if c <= 0.0 {
            return true;
        }
        if s >= 1.0 || travel <= 0.0 {
            return false;
        }
        if c > remaining {
            // Every point stays within `remaining` of where it is now: the rest is free.
            return false;
        }
        s = (s + c.max(MIN_STEP_M) / travel).min(1.0);
    }
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut a = a % t;
    if a > std::f64::consts::PI {
        a -= t;
    } else if a <= -std::f64::consts::PI {
        a += t;
    }
    a
}
