//! Work budgets for the planner's resumable steps.
//!
//! The thesis's `newmiddle` on a large obstacle (labelling, cropping and thinning up to the whole
//! 1001 x 1001 map) takes far longer than one control cycle may. Its steps therefore run in slices:
//! each call spends at most a [`Budget`] of work units and stops between two granules (a tile, a
//! row, a column, one vertex), leaving its state in the planner for the next call.
//!
//! A unit is one grid cell or image pixel visited (its 3x3 neighbourhood looked at counts as one
//! visit). Units, not wall time, so that a simulation stays deterministic and the firmware needs
//! no clock: the same map and budget always slice at the same places. A granule is never split,
//! so a call runs at least one granule (progress is guaranteed with any budget) and overshoots its
//! budget by at most one granule.

/// Work units left for this call (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Budget {
    left: u64,
}

impl Budget {
    /// No limit: every step runs to its end in one call (the unsliced planner).
    pub const fn unlimited() -> Self {
        Self { left: u64::MAX }
    }

    /// A budget of `units` work units, at least one: every call makes progress.
    pub const fn new(units: u64) -> Self {
        Self {
            left: if units == 0 { 1 } else { units },
        }
    }

    /// Units left.
    pub const fn left(&self) -> u64 {
        self.left
    }

    /// True once nothing is left: the caller stops before its next granule.
    pub const fn is_spent(&self) -> bool {
        self.left == 0
    }

    /// Takes `units` off what is left (down to zero).
    pub fn spend(&mut self, units: u64) {
        self.left = self.left.saturating_sub(units);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spending_saturates_and_unlimited_never_runs_out() {
        let mut b = Budget::new(10);
        b.spend(4);
        assert_eq!(b.left(), 6);
        assert!(!b.is_spent());
        b.spend(100);
        assert!(b.is_spent());
        assert!(!Budget::new(0).is_spent(), "one granule at least");
        let mut u = Budget::unlimited();
        u.spend(1 << 40);
        assert!(!u.is_spent());
    }
}
