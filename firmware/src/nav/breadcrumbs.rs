//! The way back to the start: the driven path, loop-erased, in bounded memory.
//!
//! After an "impossible" verdict the planner routes the robot back to its start over the map. Under
//! heavy sensor noise that map can close behind the robot (phantom cells from spurious returns,
//! a smeared doorway), and then no route exists even though the robot has just driven the way.
//! The driven path is known free: the body was there. [`Breadcrumbs`] keeps it, so the controller
//! can retrace it when the planner finds nothing.
//!
//! Why a straight line between two crumbs is free: every obstacle point lies outside the body,
//! so at least the body's half width (0.19 m for the youBot) from its centre. If the segment
//! between two centres `a` and `b` passed through an obstacle point `o`, then
//! `|ab| = |ao| + |ob| ≥ 2 × 0.19 m`. Crumbs are recorded [`CRUMB_SPACING_M`] apart and a loop is
//! cut only between crumbs within [`LOOP_RADIUS_M`], both well under 0.38 m even with a
//! centimetres-wrong pose estimate, so every segment of the kept path is one the body could
//! sweep. (Only when the buffer is full are crumbs thinned, and the lines between them get
//! longer; the controller's safety checks still stand between the robot and anything it sees.)
//!
//! Loop erasure keeps the path short: when the robot comes back within [`LOOP_RADIUS_M`] of an
//! older crumb, everything recorded after that crumb is a detour that ended where it began, and
//! is dropped. So the way back is never longer than the way out, and a robot exploring a
//! cul-de-sac and returning does not fill the buffer.

use crate::geometry::Point2;

/// Distance between recorded crumbs, metres.
pub const CRUMB_SPACING_M: f32 = 0.15;
/// A new position this near an older crumb closes a loop there, metres.
pub const LOOP_RADIUS_M: f32 = 0.15;

/// The loop-erased driven path, oldest (the start) first: up to `N` crumbs (8 bytes each), world
/// frame, metres.
#[derive(Debug, Clone, Default)]
pub struct Breadcrumbs<const N: usize> {
    crumbs: heapless::Vec<Point2, N>,
}

impl<const N: usize> Breadcrumbs<N> {
    /// No path yet.
    pub const fn new() -> Self {
        Self {
            crumbs: heapless::Vec::new(),
        }
    }

    /// Forgets the path (a new mission).
    pub fn clear(&mut self) {
        self.crumbs.clear();
    }

    /// The crumbs, oldest first.
    pub fn as_slice(&self) -> &[Point2] {
        &self.crumbs
    }

    /// Records the robot at `here` (metres). Non-finite positions are ignored.
    pub fn record(&mut self, here: Point2) {
        if !(here.x.is_finite() && here.y.is_finite()) {
            return;
        }
        let Some(&last) = self.crumbs.last() else {
            let _ = self.crumbs.push(here);
            return;
        };
        // Checked once per crumb's worth of motion, so the loop search below (over the whole
        // path) runs once per 0.15 m driven, not once per control cycle.
        if last.distance(here) < CRUMB_SPACING_M {
            return;
        }
        // The oldest crumb near `here` closes a loop: the path after it came back to it.
        let older = self.crumbs.len() - 1;
        if let Some(i) = self.crumbs[..older]
            .iter()
            .position(|c| c.distance(here) <= LOOP_RADIUS_M)
        {
            self.crumbs.truncate(i + 1);
            return;
        }
        if self.crumbs.is_full() {
            self.thin();
        }
        let _ = self.crumbs.push(here);
    }

    /// Where to drive next on the way back from `here`: the newest crumb farther than
    /// `tolerance_m` from it (nearer ones are reached and dropped); `None` once only the start is
    /// left and it is within `tolerance_m`, or without a path.
    pub fn next_back(&mut self, here: Point2, tolerance_m: f32) -> Option<Point2> {
        while let Some(&c) = self.crumbs.last() {
            if c.distance(here) > tolerance_m {
                return Some(c);
            }
            if self.crumbs.len() == 1 {
                return None;
            }
            self.crumbs.pop();
        }
        None
    }

    /// Halves the path, keeping the start and every other crumb after it.
    fn thin(&mut self) {
        let n = self.crumbs.len();
        let mut kept = 1;
        for i in (2..n).step_by(2) {
            self.crumbs[kept] = self.crumbs[i];
            kept += 1;
        }
        self.crumbs.truncate(kept);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walk(b: &mut Breadcrumbs<64>, from: Point2, to: Point2, steps: usize) {
        for k in 0..=steps {
            b.record(from + (to - from) * (k as f32 / steps as f32));
        }
    }

    #[test]
    fn crumbs_are_spaced_and_consecutive_ones_are_near() {
        let mut b = Breadcrumbs::<64>::new();
        walk(&mut b, Point2::new(0.0, 0.0), Point2::new(3.0, 0.0), 300);
        let c = b.as_slice();
        assert_eq!(c[0], Point2::new(0.0, 0.0));
        assert!(c.len() >= 19 && c.len() <= 21, "{}", c.len());
        for w in c.windows(2) {
            let d = w[0].distance(w[1]);
            assert!(
                (CRUMB_SPACING_M..CRUMB_SPACING_M + 0.011).contains(&d),
                "{d}"
            );
        }
    }

    #[test]
    fn a_detour_that_comes_back_is_erased() {
        let mut b = Breadcrumbs::<64>::new();
        let (a, c, d) = (
            Point2::new(0.0, 0.0),
            Point2::new(2.0, 0.0),
            Point2::new(2.0, 3.0),
        );
        walk(&mut b, a, c, 200);
        let before = b.as_slice().len();
        // Up a dead end and back down it.
        walk(&mut b, c, d, 300);
        walk(&mut b, d, c, 300);
        assert!(b.as_slice().len() <= before + 1, "{:?}", b.as_slice());
        assert!(b.as_slice().iter().all(|p| p.y < 0.2));
    }

    #[test]
    fn the_way_back_visits_the_crumbs_newest_first_and_ends_at_the_start() {
        let mut b = Breadcrumbs::<64>::new();
        walk(&mut b, Point2::new(0.0, 0.0), Point2::new(1.5, 0.0), 150);
        walk(&mut b, Point2::new(1.5, 0.0), Point2::new(1.5, 1.5), 150);
        let mut here = Point2::new(1.5, 1.5);
        let mut visited = 0;
        // Drive to each target as the controller would, recording on the way.
        while let Some(t) = b.next_back(here, 0.05) {
            assert!(t.distance(here) <= CRUMB_SPACING_M + 0.05, "{t:?} {here:?}");
            for k in 1..=10 {
                b.record(here + (t - here) * (k as f32 / 10.0));
            }
            here = t;
            visited += 1;
            assert!(visited < 100);
        }
        assert!(here.distance(Point2::new(0.0, 0.0)) <= 0.05, "{here:?}");
        assert!(visited >= 15, "{visited}");
    }

    #[test]
    fn a_full_buffer_is_thinned_and_keeps_the_start() {
        let mut b = Breadcrumbs::<8>::new();
        for k in 0..40 {
            b.record(Point2::new(k as f32 * 0.2, 0.0));
        }
        let c = b.as_slice();
        assert_eq!(c[0], Point2::new(0.0, 0.0));
        assert!(c.len() <= 8);
        assert_eq!(*c.last().unwrap(), Point2::new(39.0 * 0.2, 0.0));
        assert!(c.windows(2).all(|w| w[0].x < w[1].x));
    }

    #[test]
    fn non_finite_positions_are_ignored() {
        let mut b = Breadcrumbs::<8>::new();
        b.record(Point2::new(f32::NAN, 0.0));
        b.record(Point2::new(f32::INFINITY, 1.0));
        assert!(b.as_slice().is_empty());
        assert_eq!(b.next_back(Point2::new(0.0, 0.0), 0.05), None);
    }
}
