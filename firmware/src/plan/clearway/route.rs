//! Turning a grid route into the polyline the robot drives.
//!
//! Line-of-sight string pulling over the A* cells: from each vertex, the route runs straight to the
//! farthest following cell it can reach with every point of the segment keeping the pass radius.
//! Where that cell has less room than the turn radius (the whole footprint turning in place), the
//! vertex slides back along the route to the last reachable cell that has it, if any.

use crate::geometry::Point2;
use crate::map::ClearanceGrid;

/// Most vertices a route holds.
pub const MAX_VERTICES: usize = 128;

/// A polyline route, robot end first; its last vertex is the destination.
#[derive(Debug, Clone, Default)]
pub struct Route {
    vertices: heapless::Vec<Point2, MAX_VERTICES>,
    head: usize,
}

impl Route {
    /// An empty route.
    pub const fn new() -> Self {
        Self {
            vertices: heapless::Vec::new(),
            head: 0,
        }
    }

    /// Forgets the route.
    pub fn clear(&mut self) {
        self.vertices.clear();
        self.head = 0;
    }

    /// The vertices still ahead, next first, metres.
    pub fn vertices(&self) -> &[Point2] {
        self.vertices.get(self.head..).unwrap_or(&[])
    }

    /// Number of vertices ahead.
    pub fn len(&self) -> usize {
        self.vertices().len()
    }

    /// True when no vertex is ahead.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Marks the next vertex as reached.
    pub fn pop_front(&mut self) {
        if self.head < self.vertices.len() {
            self.head += 1;
        }
    }

    /// True if the segments from `here` through every vertex ahead keep `pass_radius_m` of
    /// clearance, metres.
    pub fn is_clear<const W: usize, const H: usize>(
        &self,
        grid: &ClearanceGrid<W, H>,
        here: Point2,
        pass_radius_m: f32,
    ) -> bool {
        let mut from = here;
        for (i, &v) in self.vertices().iter().enumerate() {
            // The robot itself may stand closer than the pass radius (it is leaving): check the
            // first segment from a little ahead of it.
            let a = if i == 0 {
                advance(from, v, START_LEAD_M)
            } else {
                from
            };
            if grid.segment_clearance(a, v) < pass_radius_m {
                return false;
            }
            from = v;
        }
        true
    }

    /// Builds the polyline for the A* `cells` (start first) from `from` to `to`, metres.
    pub fn build<const W: usize, const H: usize, const N: usize>(
        &mut self,
        grid: &ClearanceGrid<W, H>,
        cells: &heapless::Vec<(u16, u16), N>,
        from: Point2,
        to: Point2,
        pass_radius_m: f32,
        turn_radius_m: f32,
    ) {
        self.clear();
        let n = cells.len();
        let point = |i: usize| -> Point2 {
            if i + 1 == n {
                to
            } else {
                let (c, r) = cells[i];
                grid.cell_centre(c as usize, r as usize)
            }
        };
        let mut anchor = from;
        let mut i = 0usize;
        while i + 1 < n {
            // Farthest cell visible from the anchor, walking forward until the first failure. A
            // shortcut may not come closer to obstacles than the grid route it replaces did (up to
            // the turn radius): the search paid for that clearance, pulling the string must not
            // throw it away.
            let lead = if i == 0 { START_LEAD_M } else { 0.0 };
            let mut bottleneck = grid.clearance_at(point(i + 1));
            let mut j = i + 1;
            while j + 1 < n {
                let next = bottleneck.min(grid.clearance_at(point(j + 1)));
                let need = pass_radius_m.max(next.min(turn_radius_m) - PULL_SLACK_M);
                if !visible(grid, anchor, point(j + 1), need, lead) {
                    break;
                }
                bottleneck = next;
                j += 1;
            }
            if j + 1 < n && grid.clearance_at(point(j)) < turn_radius_m {
                // Slide back to a cell with room to turn, if one is visible.
                let mut k = j;
                while k > i + 1 && grid.clearance_at(point(k)) < turn_radius_m {
                    k -= 1;
                }
                if grid.clearance_at(point(k)) >= turn_radius_m {
                    j = k;
                }
            }
            let v = point(j);
            if self.vertices.push(v).is_err() {
                return;
            }
            anchor = v;
            i = j;
        }
        if self.vertices.last() != Some(&to) {
            let _ = self.vertices.push(to);
        }
    }
}

/// The robot may stand closer to an obstacle than the pass radius; its first segment is checked
/// from this far ahead of it, metres (the same allowance [`Route::is_clear`] makes).
const START_LEAD_M: f32 = 0.1;
/// Quantisation allowance when comparing a shortcut's clearance with the grid route's, metres.
const PULL_SLACK_M: f32 = 0.02;

fn visible<const W: usize, const H: usize>(
    grid: &ClearanceGrid<W, H>,
    a: Point2,
    b: Point2,
    need_m: f32,
    lead_m: f32,
) -> bool {
    grid.segment_clearance(advance(a, b, lead_m), b) >= need_m
}

/// The point `d` metres from `a` towards `b` (or `b` itself if closer).
fn advance(a: Point2, b: Point2, d: f32) -> Point2 {
    let len = a.distance(b);
    if len <= d || len == 0.0 {
        b
    } else {
        a + (b - a) * (d / len)
    }
}
