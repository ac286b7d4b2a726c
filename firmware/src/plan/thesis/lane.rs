//! Route check, `configuration_lane` / `testobject` (thesis 4.2.4, eq. 4.15).
//!
//! A straight route P1→P2 is free when three parallel segments are free of dilated cells: the
//! right side (P5→P4 in the thesis's figure, `rro→rta`), the left side (`lro→lta`), both offset by
//! the robot's half width (0.195 m) perpendicular to the route, then the centre line. They are tested
//! in the thesis's order and the first blocked one answers.
//!
//! Each segment is walked cell by cell along its dominant axis: by x with the line's slope, or by
//! y when the line is steeper than 45°. The thesis switches to y only for vertical lines, which
//! skips rows on steep lines; walking the dominant axis visits every row and column crossed.
//! Instead of a global `bwlabel` image the walk returns the first dilated cell it meets: the
//! obstacle's label is that cell's 8-connected component, extracted only when needed
//! ([`super::skeleton::Component::label`]).

use super::dilation::Dilation;
use crate::geometry::Point2;
use crate::map::OccupancyGrid;

/// Walks the cells from `a` to `b` (metres, world frame); the first dilated cell (col, row), or
/// `None` if the whole segment is free (`testobject` returning 0). Off the grid nothing is
/// dilated, so only the part of the segment on the grid is walked: the work is bounded by the
/// grid's size whatever the segment's length.
pub fn test_object(
    grid: &OccupancyGrid,
    dil: &Dilation,
    a: Point2,
    b: Point2,
) -> Option<(i32, i32)> {
    let (a, b) = grid.clip_segment(a, b)?;
    let (c0, r0) = grid.cell_coords(a);
    let (c1, r1) = grid.cell_coords(b);
    let (dc, dr) = (i64::from(c1) - i64::from(c0), i64::from(r1) - i64::from(r0));
    let n = dc.abs().max(dr.abs());
    if n == 0 {
        return dil.is_dilated(c0, r0).then_some((c0, r0));
    }
    for i in 0..=n {
        // Integer rounding of i·d/n, symmetric for negative d (i64: no overflow on the grid).
        let step = |d: i64| -> i32 {
            let num = 2 * i * d;
            let den = 2 * n;
            let s = if num >= 0 {
                (num + n) / den
            } else {
                -((-num + n) / den)
            };
            s as i32
        };
        let (c, r) = (c0 + step(dc), r0 + step(dr));
        if dil.is_dilated(c, r) {
            return Some((c, r));
        }
    }
    None
}

/// `configuration_lane(p1, p2)`: the first dilated cell on the robot's lane from `p1` to `p2` of
/// half width `half_width_m` (metres), or `None` if the route is free.
pub fn configuration_lane(
    grid: &OccupancyGrid,
    dil: &Dilation,
    p1: Point2,
    p2: Point2,
    half_width_m: f32,
) -> Option<(i32, i32)> {
    let d = p1.distance(p2);
    if d <= f32::EPSILON {
        return test_object(grid, dil, p1, p2);
    }
    // Right-hand unit normal of the route (v'_y, −v'_x), scaled to the half width.
    let right = Point2::new((p2.y - p1.y) / d, (p1.x - p2.x) / d) * half_width_m;
    test_object(grid, dil, p1 + right, p2 + right)
        .or_else(|| test_object(grid, dil, p1 - right, p2 - right))
        .or_else(|| test_object(grid, dil, p1, p2))
}

#[cfg(test)]
mod tests {
    use super::super::dilation::tests::{boxed_zeroed, empty_grid, hit};
    use super::*;

    /// Hits along the segment a→b every centimetre.
    fn wall(grid: &mut OccupancyGrid, a: Point2, b: Point2) {
        let n = (a.distance(b) / 0.01) as usize;
        for i in 0..=n {
            let t = i as f32 / n.max(1) as f32;
            hit(grid, a + (b - a) * t);
        }
    }

    #[test]
    fn lane_free_blocked_and_narrow_gap() {
        let mut grid = empty_grid();
        let mut dil = boxed_zeroed::<Dilation>();
        dil.update(&grid, 0.35);
        let (a, b) = (Point2::new(0.0, -2.0), Point2::new(0.0, 2.0));
        assert_eq!(configuration_lane(&grid, &dil, a, b, 0.195), None);

        // A wall across the route with a 1.3 m gap centred on it: dilated by 0.35 m the gap is
        // 0.6 m, wide enough for the 0.39 m lane.
        wall(&mut grid, Point2::new(-3.0, 0.0), Point2::new(-0.65, 0.0));
        wall(&mut grid, Point2::new(0.65, 0.0), Point2::new(3.0, 0.0));
        dil.update(&grid, 0.35);
        grid.clear_changes();
        assert_eq!(configuration_lane(&grid, &dil, a, b, 0.195), None);
        // Shifted 0.15 m east, the right side line (x = 0.345) enters the dilated wall (x ≥ 0.30).
        let (a2, b2) = (Point2::new(0.15, -2.0), Point2::new(0.15, 2.0));
        let hitc = configuration_lane(&grid, &dil, a2, b2, 0.195).expect("blocked");
        let p = grid.cell_centre(crate::map::Cell::new(hitc.0 as u16, hitc.1 as u16));
        assert!(p.x > 0.29 && (p.y + 0.35).abs() < 0.02, "{p:?}");
        // The centre line alone would still pass there.
        assert_eq!(test_object(&grid, &dil, a2, b2), None);

        // Narrow the gap to 1.0 m: the dilated gap is 0.3 m, narrower than the robot's 0.39 m.
        wall(&mut grid, Point2::new(-0.65, 0.0), Point2::new(-0.5, 0.0));
        wall(&mut grid, Point2::new(0.5, 0.0), Point2::new(0.65, 0.0));
        dil.update(&grid, 0.35);
        grid.clear_changes();
        assert!(
            test_object(&grid, &dil, a, b).is_none(),
            "centre still fits"
        );
        assert!(configuration_lane(&grid, &dil, a, b, 0.195).is_some());
        // A diagonal route through the wall is blocked, a route beside it is free.
        assert!(configuration_lane(
            &grid,
            &dil,
            Point2::new(-2.0, -1.0),
            Point2::new(2.0, 1.0),
            0.195
        )
        .is_some());
        assert!(configuration_lane(
            &grid,
            &dil,
            Point2::new(-2.0, -1.0),
            Point2::new(2.0, -1.5),
            0.195
        )
        .is_none());
    }
}
