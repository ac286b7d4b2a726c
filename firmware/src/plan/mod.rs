//! Route planners, behind one trait so the navigation loop does not care which one runs.
//!
//! - [`thesis`]: the thesis's planner as written (skeleton vertices, `configuration_lane`,
//!   `newmiddle`, the depth-4 backtracking tree). It fails where the thesis says it fails.
//! - [`clearway`]: Rota's default, complete in unknown terrain (unknown counts as free, re-checked
//!   every scan, re-planned when blocked, "impossible" only when no route exists).
//!
//! A planner owns the whole mission's route logic: it advances through its own waypoints as the
//! pose reaches them, and after declaring the goal impossible it leads the robot back to the start.
//! The navigation loop ([`crate::nav`]) only turns and drives towards the target it is given.

pub mod clearway;
pub mod thesis;

use crate::geometry::{Point2, Pose2};
use crate::map::{ClearanceGrid, OccupancyGrid};

/// What the planner wants the robot to do this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// Drive towards `target` (world frame, metres). `returning` is true once the goal has been
    /// declared impossible and the robot is on its way back to the start.
    Drive {
        /// Next waypoint, metres.
        target: Point2,
        /// True on the way back after an "impossible" verdict.
        returning: bool,
    },
    /// Stand still this cycle (nothing safe to do yet, e.g. waiting for a first scan).
    Hold,
    /// The goal is reached.
    Arrived,
    /// The given goal is out of reach, and the robot stands at the reachable point nearest to it
    /// within the goal's uncertainty (the GPS error of a goal given as latitude/longitude).
    NearGoal {
        /// Distance from the robot to the given goal, metres.
        distance_m: f32,
    },
    /// The goal was declared impossible and the robot is back at its start.
    BackAtStart,
}

/// The maps a planner reads, all kept by the controller: a `W` x `H` fine grid and the
/// `PW` x `PH` planning grid derived from it (defaults: the deployed 1001 x 1001 and 251 x 251;
/// [`crate::controller::Maps`] checks the two agree).
pub struct MapView<
    'a,
    const W: usize = 1001,
    const H: usize = 1001,
    const PW: usize = 251,
    const PH: usize = 251,
> {
    /// The fine occupancy grid; its change log holds this scan's changes while the planner runs.
    pub grid: &'a OccupancyGrid<W, H>,
    /// Distances from planning cells to the nearest obstacle, already updated for this scan.
    pub clearance: &'a ClearanceGrid<PW, PH>,
}

/// A point a planner wants drawn in pictures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker {
    /// Position, metres, world frame.
    pub position: Point2,
    /// What it is.
    pub kind: MarkerKind,
}

/// Kinds of [`Marker`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MarkerKind {
    /// A waypoint of the current route.
    Waypoint,
    /// A node of the thesis planner's backtracking tree that is still open.
    TreeNode,
    /// A tree node ruled out (status 3, "impossible").
    DeadNode,
}

/// A route planner (see the module docs for the division of work with the navigation loop) over
/// the maps of a [`MapView`] with the same sizes (`Planner` alone: the deployed sizes).
pub trait Planner<
    const W: usize = 1001,
    const H: usize = 1001,
    const PW: usize = 251,
    const PH: usize = 251,
>
{
    /// Short name, as given to `--planner`.
    fn name(&self) -> &'static str;

    /// Starts a mission from `start` to `goal`, world frame, metres. Forgets any previous mission.
    fn begin(&mut self, start: Point2, goal: Point2);

    /// Called once per scan, after the map update, with the robot's current pose estimate; and
    /// while [`Self::busy`], on every cycle in between too (the change log then empty).
    fn step(&mut self, maps: &MapView<'_, W, H, PW, PH>, pose: &Pose2) -> Decision;

    /// True while the planner is part-way through a computation it slices across steps (so that
    /// no cycle of the loop takes long) and its last step returned [`Decision::Hold`] for it: the
    /// loop then calls [`Self::step`] again on its next cycle, scan or not. The default: never.
    fn busy(&self) -> bool {
        false
    }

    /// True once the goal has been declared impossible in this mission.
    fn impossible_declared(&self) -> bool;

    /// Reports the points worth drawing (route waypoints, tree nodes) to `f`.
    fn markers(&self, f: &mut dyn FnMut(Marker));

    /// How far the true goal may lie from the one given, metres (the GPS's error for a goal given
    /// as latitude/longitude); 0 for a planner that takes the goal as exact.
    fn goal_uncertainty_m(&self) -> f32 {
        0.0
    }

    /// Where the robot is to stand still at the end of the current drive (the goal, the goal's
    /// stand-in or the start), when the current target is that point and not a waypoint to pass;
    /// the navigator then turns the body to the heading with the most room there (an omni base can
    /// park sideways beside a wall where it could not stand facing it). World frame, metres. The
    /// default: never (every target is passed through).
    fn stop_point(&self) -> Option<Point2> {
        None
    }

    /// Told by the loop that the robot has been unable to move towards `target` from `pose` for
    /// a while (the safety check refuses every motion the footprint would need). A planner may
    /// avoid that spot from now on; the default ignores it (the thesis's planner has no such
    /// notion).
    fn report_blocked(&mut self, pose: &Pose2, target: Point2) {
        let _ = (pose, target);
    }
}

/// The planners that can be chosen at start-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlannerKind {
    /// [`clearway`], the default.
    #[default]
    Clearway,
    /// [`thesis`], the thesis's planner.
    Thesis,
}

impl PlannerKind {
    /// Parses a `--planner` name (`clearway` or `thesis`).
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "clearway" | "default" => Some(Self::Clearway),
            "thesis" => Some(Self::Thesis),
            _ => None,
        }
    }

    /// The `--planner` name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Clearway => "clearway",
            Self::Thesis => "thesis",
        }
    }
}
