//! Coarse clearance grid. Work in progress.

/// Coarse clearance grid (placeholder until implemented).
pub struct ClearanceGrid {
    _private: (),
}
