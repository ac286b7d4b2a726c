//! The map the robot builds as it drives.
//!
//! - [`grid`]: the fine occupancy grid (default 1001 x 1001 cells of 1 cm, the thesis's map), holding
//!   hit/miss evidence per cell and a log of cells whose occupancy changed, so that derived maps
//!   (inflation, clearance, the thesis planner's dilation) are kept up to date incrementally.
//! - [`clearance`]: a coarse grid of exact distances from each planning cell's centre to the nearest
//!   occupied fine cell, kept incrementally from the change log; the default planner plans on it.

pub mod clearance;
pub mod grid;

pub use clearance::ClearanceGrid;
pub use grid::{Cell, CellChange, GridGeometry, OccupancyGrid};
