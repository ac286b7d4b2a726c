//! Checks that a mission makes sense in its world before anything runs: a start the robot can
//! stand at and a goal inside the world. A mission that fails these would otherwise run to a
//! misleading outcome (`collision` at t = 0, `impossible` for a goal beyond the bounds), which
//! scripts would count as the planner's result.

use std::fmt;

use rota_firmware::geometry::{BODY_HALF_LENGTH_M, BODY_HALF_WIDTH_M};

use super::{Pose, World, WorldFormat, WorldOptions};

/// The smallest `.map` cell size taken, metres: below a millimetre a Moving AI map is smaller
/// than the robot, a typo for a larger figure.
pub const MIN_CELL_SIZE_M: f64 = 0.001;
/// The largest `.map` cell size taken, metres: a cell wider than the URG's 5.6 m range is not
/// a grid the robot can navigate by.
pub const MAX_CELL_SIZE_M: f64 = 5.0;

/// Why a mission (or the options of its world) was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum MissionError {
    /// A coordinate of the start or the goal is NaN or infinite.
    NotFinite(&'static str),
    /// The start's centre lies outside the world's bounds, `[x0, y0, x1, y1]` metres.
    StartOutside {
        /// The start (x, y), metres.
        start: (f64, f64),
        /// The world's bounds, metres.
        bounds: [f64; 4],
    },
    /// The robot's footprint at the start pose touches or overlaps an obstacle or the bounds.
    StartBlocked {
        /// The start pose.
        start: Pose,
    },
    /// The goal lies outside the world's bounds, `[x0, y0, x1, y1]` metres.
    GoalOutside {
        /// The goal (x, y), metres.
        goal: (f64, f64),
        /// The world's bounds, metres.
        bounds: [f64; 4],
    },
    /// The goal lies inside an obstacle.
    GoalBlocked {
        /// The goal (x, y), metres.
        goal: (f64, f64),
    },
    /// `--cell-size` was given for a world whose format has no cells (`.toml`, `.csv`).
    CellSizeNotApplicable,
    /// The cell size (metres) is outside [`MIN_CELL_SIZE_M`, `MAX_CELL_SIZE_M`].
    CellSizeOutOfRange(f64),
}

impl fmt::Display for MissionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let b = |b: &[f64; 4]| format!("x {} to {}, y {} to {}", b[0], b[2], b[1], b[3]);
        match self {
            Self::NotFinite(what) => write!(f, "the {what} has a coordinate that is not a number"),
            Self::StartOutside { start, bounds } => write!(
                f,
                "the start ({}, {}) is outside the world ({} m)",
                start.0,
                start.1,
                b(bounds)
            ),
            Self::StartBlocked { start } => write!(
                f,
                "the start ({}, {}, {}) puts the robot's {:.2} x {:.2} m footprint into an obstacle \
                 or the world's edge",
                start.x,
                start.y,
                start.theta,
                2.0 * f64::from(BODY_HALF_LENGTH_M),
                2.0 * f64::from(BODY_HALF_WIDTH_M)
            ),
            Self::GoalOutside { goal, bounds } => write!(
                f,
                "the goal ({}, {}) is outside the world ({} m; a .csv world takes --bounds)",
                goal.0,
                goal.1,
                b(bounds)
            ),
            Self::GoalBlocked { goal } => {
                write!(f, "the goal ({}, {}) is inside an obstacle", goal.0, goal.1)
            }
            Self::CellSizeNotApplicable => write!(
                f,
                "--cell-size applies to .map worlds only (.toml and .csv worlds are in metres)"
            ),
            Self::CellSizeOutOfRange(m) => write!(
                f,
                "--cell-size {m} m is out of range ({MIN_CELL_SIZE_M} to {MAX_CELL_SIZE_M} m)"
            ),
        }
    }
}

impl std::error::Error for MissionError {}

/// Checks the loading options against the world's format: a cell size only for `.map` worlds,
/// and within [`MIN_CELL_SIZE_M`, `MAX_CELL_SIZE_M`].
pub fn check_options(format: WorldFormat, options: &WorldOptions) -> Result<(), MissionError> {
    match (format, options.cell_size_m) {
        (_, None) => Ok(()),
        (WorldFormat::MovingAi, Some(m)) => {
            if (MIN_CELL_SIZE_M..=MAX_CELL_SIZE_M).contains(&m) {
                Ok(())
            } else {
                Err(MissionError::CellSizeOutOfRange(m))
            }
        }
        (_, Some(_)) => Err(MissionError::CellSizeNotApplicable),
    }
}

/// Checks a mission against its world: the start's centre inside the bounds with the robot's
/// footprint (0.58 x 0.38 m at the start heading) clear of every obstacle, and the goal (if
/// given) inside the bounds and not inside an obstacle. A goal enclosed by walls is allowed:
/// finding that out is the planner's job (`impossible`).
pub fn check_mission(
    world: &World,
    start: Pose,
    goal: Option<(f64, f64)>,
) -> Result<(), MissionError> {
    if !(start.x.is_finite() && start.y.is_finite() && start.theta.is_finite()) {
        return Err(MissionError::NotFinite("start"));
    }
    let bounds = world.bounds();
    let inside =
        |x: f64, y: f64| x >= bounds[0] && x <= bounds[2] && y >= bounds[1] && y <= bounds[3];
    if !inside(start.x, start.y) {
        return Err(MissionError::StartOutside {
            start: (start.x, start.y),
            bounds,
        });
    }
    let clearance = world.footprint_clearance(
        start,
        f64::from(BODY_HALF_LENGTH_M),
        f64::from(BODY_HALF_WIDTH_M),
    );
    if clearance <= 0.0 {
        return Err(MissionError::StartBlocked { start });
    }
    if let Some(g) = goal {
        if !(g.0.is_finite() && g.1.is_finite()) {
            return Err(MissionError::NotFinite("goal"));
        }
        if !inside(g.0, g.1) {
            return Err(MissionError::GoalOutside { goal: g, bounds });
        }
        if world.is_blocked(g.0, g.1) {
            return Err(MissionError::GoalBlocked { goal: g });
        }
    }
    Ok(())
}
