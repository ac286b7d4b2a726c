//! The thesis's planner (section 4.2.4), implemented as written. Work in progress.
