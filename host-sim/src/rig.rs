//! How the host assembles the firmware for a simulated mission: what the mission is
//! ([`MissionSpec`]), which planner and how it is configured ([`with_planner_for`]), the
//! controller's configuration ([`controller_config_for`]), the goal as the firmware gets it
//! ([`firmware_goal`]) and the map's geometry ([`grid_geometry_for`]). The lockstep runner, replay
//! and capture files all build the firmware through here, so a replay runs the firmware the run
//! ran.

use crate::faults::Outage;
use crate::noise::NoiseModel;
use crate::truth::geodesy::latlon_at;
use crate::world::{Pose, World};
use rota_firmware::controller::{ControllerConfig, Goal};
use rota_firmware::drivers::gp9::{GeoPoint, NEAR_CERTAIN_PER_CEP};
use rota_firmware::geometry::{Footprint, Point2};
use rota_firmware::map::{GridGeometry, OccupancyGrid};
use rota_firmware::nav::NavMode;
use rota_firmware::plan::clearway::{ClearwayConfig, ClearwayPlanner};
use rota_firmware::plan::thesis::{ThesisConfig, ThesisPlanner};
use rota_firmware::plan::{Planner, PlannerKind};

/// Simulated time per control cycle, microseconds.
pub const CYCLE_US: u64 = 10_000;

/// GP9 home used when the world sets none: 38.75° N, 9.125° W (Lisbon). Both are exact in
/// float32, the GP9's register format, so reading the home back loses nothing.
pub const DEFAULT_HOME: GeoPoint = GeoPoint {
    lat_deg: 38.75,
    lon_deg: -9.125,
};

/// Everything a mission needs.
#[derive(Debug, Clone)]
pub struct MissionSpec {
    /// Start pose, world frame.
    pub start: Pose,
    /// Goal, world frame, metres.
    pub goal: (f64, f64),
    /// Which planner.
    pub planner: PlannerKind,
    /// Noise model.
    pub noise: NoiseModel,
    /// Seed for every noise source.
    pub seed: u64,
    /// Longest simulated time before the run ends as `timeout`, seconds.
    pub max_sim_time_s: f64,
    /// Give the firmware the goal as latitude/longitude (through the GP9 home), as on the robot.
    pub goal_as_latlon: bool,
    /// Print progress to stderr.
    pub progress: bool,
    /// Link outages to inject (`--faults`).
    pub faults: Vec<Outage>,
    /// How the firmware reaches the simulated wheel controllers (`--base`).
    pub base: BaseBus,
}

impl MissionSpec {
    /// A mission from `start` to `goal` with `planner` in the thesis's conditions, as the CLI's
    /// defaults make it: no noise, seed 0, 900 s at most, the goal given as latitude/longitude, no
    /// faults, the direct base, no progress output. Change fields with struct update syntax.
    pub fn new(start: Pose, goal: (f64, f64), planner: PlannerKind) -> Self {
        Self {
            start,
            goal,
            planner,
            noise: NoiseModel::None,
            seed: 0,
            max_sim_time_s: 900.0,
            goal_as_latlon: true,
            progress: false,
            faults: Vec::new(),
            base: BaseBus::Direct,
        }
    }
}

/// How the firmware reaches the simulated wheel controllers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BaseBus {
    /// The firmware's `BaseLink` calls go straight to the simulated TMCM-1632s (their process
    /// data and TMCL bytes, no bus).
    #[default]
    Direct,
    /// Through the `rota` program's EtherCAT master (ethercrab) and the emulated EtherCAT
    /// segment, one bus cycle per firmware exchange: the deployed code path.
    EtherCat,
}

impl BaseBus {
    /// Parses `--base`: `direct` or `ethercat`.
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "direct" => Some(Self::Direct),
            "ethercat" => Some(Self::EtherCat),
            _ => None,
        }
    }

    /// The name `--base` takes.
    pub fn name(self) -> &'static str {
        match self {
            Self::Direct => "direct",
            Self::EtherCat => "ethercat",
        }
    }
}

/// The fine grid geometry for a world: the thesis's 1 cm cells where the world fits in 10 m,
/// otherwise the smallest cell that covers the world's bounds. With GPS noise the firmware's frame
/// is off the true one by the GPS error, so the grid covers a margin of three standard deviations
/// around the world too (6.4 m under datasheet noise, 12.7 m under harsh noise), or a biased start
/// would fall off the map.
pub fn grid_geometry_for(world: &World, noise: NoiseModel) -> GridGeometry {
    grid_geometry_in(world, noise, OccupancyGrid::<1001, 1001>::WIDTH)
}

/// [`grid_geometry_for`] for a square grid of `cells` x `cells` (a smaller firmware map: 1 cm
/// cells where the world fits in `(cells - 1)` cm, centred on the origin where that covers it).
pub fn grid_geometry_in(world: &World, noise: NoiseModel, cells: usize) -> GridGeometry {
    let margin = 3.0 * noise.gps_sigma_m();
    let [x0, y0, x1, y1] = world.bounds();
    let (x0, y0, x1, y1) = (x0 - margin, y0 - margin, x1 + margin, y1 + margin);
    let cells = cells as f64 - 1.0;
    let span = (x1 - x0).max(y1 - y0);
    let res = (span / cells).max(0.01);
    // Round up to a tenth of a millimetre so the figure prints cleanly.
    let res = (res * 1e4).ceil() / 1e4;
    // The thesis's map (10 m at 1 cm over the deployed 1001 cells) centred on the origin only where
    // it covers the world: a small world off the origin (a cropped Moving AI map) gets a map
    // centred on itself.
    let fine_span = cells * 0.01;
    let half = fine_span / 2.0;
    let origin_fits = x0 >= -half && y0 >= -half && x1 <= half && y1 <= half;
    let centre = if span <= fine_span && origin_fits {
        Point2::new(0.0, 0.0)
    } else {
        Point2::new(((x0 + x1) / 2.0) as f32, ((y0 + y1) / 2.0) as f32)
    };
    GridGeometry {
        centre,
        resolution_m: res as f32,
    }
}

/// Something to run with the planner a [`PlannerKind`] names (the runner and replay build the
/// firmware the same way through [`with_planner`]).
pub trait PlannerRun {
    /// What the run returns.
    type Output;
    /// Runs with `planner` and the navigation mode that goes with it.
    fn run<P: Planner>(self, planner: &mut P, nav_mode: NavMode) -> Self::Output;
}

/// What the host tells the firmware about the robot, where a test wants it to differ from the
/// firmware's defaults. The simulated robot is always the true one ([`crate::truth`]), so a wrong
/// setting here shows as the contacts and misses it causes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FirmwareSetup {
    /// The footprint the firmware plans routes and checks commands with (default: the firmware's
    /// own youBot constants).
    pub footprint: Footprint,
    /// How far from the given goal clearway may look for a stand-in, metres, instead of the GPS's
    /// 99.9 % radius ([`goal_search_radius_m`]); it never looks less far than the goal's
    /// uncertainty. `Some(0.0)` is the planner before the search radius existed.
    pub goal_search_radius_m: Option<f32>,
}

/// Builds the planner `kind` names, configured as a robot with the GPS that `noise` models would
/// be, and runs `r` with it.
pub fn with_planner<R: PlannerRun>(kind: PlannerKind, noise: NoiseModel, r: R) -> R::Output {
    with_planner_for(kind, noise, &FirmwareSetup::default(), r)
}

/// [`with_planner`] for a firmware told `setup`.
pub fn with_planner_for<R: PlannerRun>(
    kind: PlannerKind,
    noise: NoiseModel,
    setup: &FirmwareSetup,
    r: R,
) -> R::Output {
    match kind {
        PlannerKind::Clearway => {
            let mut planner = Box::new(ClearwayPlanner::new(clearway_config(noise, setup)));
            r.run(&mut *planner, NavMode::Omni)
        }
        PlannerKind::Thesis => {
            let mut planner = Box::new(ThesisPlanner::new(ThesisConfig::default()));
            r.run(&mut *planner, NavMode::Thesis)
        }
    }
}

/// Clearway's configuration on a robot with the GPS that `noise` models and a firmware told
/// `setup`.
pub fn clearway_config(noise: NoiseModel, setup: &FirmwareSetup) -> ClearwayConfig {
    ClearwayConfig {
        goal_uncertainty_m: goal_uncertainty_m(noise),
        goal_search_radius_m: setup
            .goal_search_radius_m
            .unwrap_or_else(|| goal_search_radius_m(noise)),
        footprint: setup.footprint,
        ..ClearwayConfig::default()
    }
}

/// How far the true goal may lie from the one the firmware is given, metres: twice the GP9's
/// CEP (about 94 % of fixes): 5 m under datasheet noise, 10 m under harsh noise, nothing with a
/// perfect GPS.
pub fn goal_uncertainty_m(noise: NoiseModel) -> f32 {
    (2.0 * noise.gps_cep_m()) as f32
}

/// How far from the given goal the firmware looks for a stand-in before it calls the goal
/// impossible, metres: the GP9's 99.9 % radius (7.9 m under datasheet noise, 15.8 m under
/// harsh noise, nothing with a perfect GPS; see `ClearwayConfig::goal_search_radius_m`).
pub fn goal_search_radius_m(noise: NoiseModel) -> f32 {
    (f64::from(NEAR_CERTAIN_PER_CEP) * noise.gps_cep_m()) as f32
}

/// The controller configuration of a simulated mission whose wheels `noise` models.
pub fn controller_config(nav_mode: NavMode, noise: NoiseModel) -> ControllerConfig {
    controller_config_for(nav_mode, noise, &FirmwareSetup::default())
}

/// [`controller_config`] for a firmware told `setup`.
pub fn controller_config_for(
    nav_mode: NavMode,
    noise: NoiseModel,
    setup: &FirmwareSetup,
) -> ControllerConfig {
    let mut config = ControllerConfig {
        nav_mode,
        ..Default::default()
    };
    config.nav.footprint = setup.footprint;
    config.estimator.odometry_scale = odometry_scale(noise);
    config
}

/// The odometry calibration of a simulated youBot whose wheels `noise` models: their mean grip
/// ([`NoiseModel::mean_wheel_grip`]), as an operator would measure it on the robot's floor by
/// driving a known distance (`rota`'s `odometry_scale`). Without it every metre the wheels
/// report is a centimetre long under datasheet noise.
pub fn odometry_scale(noise: NoiseModel) -> f32 {
    noise.mean_wheel_grip() as f32
}

/// The goal as the firmware gets it: world metres, or latitude/longitude through `home`.
pub fn firmware_goal(goal: (f64, f64), as_latlon: bool, home: GeoPoint) -> Goal {
    if as_latlon {
        Goal::LatLon(latlon_at(home, goal.1, goal.0))
    } else {
        Goal::Metres(Point2::new(goal.0 as f32, goal.1 as f32))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{WorldFormat, WorldOptions};

    #[test]
    fn a_small_world_off_the_origin_gets_a_map_over_itself() {
        let text =
            "start = [2.0, -9.0, 0.0]\ngoal = [3.0, -5.0]\nbounds = [0.0, -12.0, 6.0, -3.0]\n";
        let opts = WorldOptions::default();
        let w = World::parse(text, WorldFormat::Scene, &opts).unwrap();
        let g = grid_geometry_for(&w, NoiseModel::None);
        assert!((g.centre.x - 3.0).abs() < 1e-6 && (g.centre.y + 7.5).abs() < 1e-6);
        let t = "start = [0.0, 0.0, 0.0]\ngoal = [1.0, 1.0]\nbounds = [-5.0, -5.0, 5.0, 5.0]\n";
        let w = World::parse(t, WorldFormat::Scene, &opts).unwrap();
        let g = grid_geometry_for(&w, NoiseModel::None);
        assert_eq!((g.centre.x, g.centre.y, g.resolution_m), (0.0, 0.0, 0.01));
    }

    #[test]
    fn the_firmware_odometry_is_calibrated_for_the_simulated_wheels() {
        assert_eq!(odometry_scale(NoiseModel::None), 1.0);
        assert!((odometry_scale(NoiseModel::Datasheet) - 0.99).abs() < 1e-6);
        // Harsh: 2.5 % mean slip, and the front-left wheel's 3 % over the four wheels.
        assert!((odometry_scale(NoiseModel::Harsh) - 0.9675).abs() < 1e-6);
        let c = controller_config(NavMode::Omni, NoiseModel::Datasheet);
        assert_eq!(
            c.estimator.odometry_scale,
            odometry_scale(NoiseModel::Datasheet)
        );
    }

    #[test]
    fn harsh_grid_margin_and_goal_uncertainty() {
        let w = World::parse(
            "bounds = [-5.0, -5.0, 5.0, 5.0]\n",
            WorldFormat::Scene,
            &WorldOptions::default(),
        )
        .unwrap();
        let g = grid_geometry_for(&w, NoiseModel::Harsh);
        let half = g.resolution_m as f64 * 1000.0 / 2.0;
        let need = 5.0 + 3.0 * crate::noise::HARSH_GPS_SIGMA_M;
        assert!(half >= need - 1e-3, "grid half width {half} m < {need} m");
        assert!((g.centre.x as f64).abs() < 1e-6 && (g.centre.y as f64).abs() < 1e-6);
        assert_eq!(goal_uncertainty_m(NoiseModel::Harsh), 10.0);
        assert_eq!(goal_uncertainty_m(NoiseModel::Datasheet), 5.0);
        assert_eq!(goal_uncertainty_m(NoiseModel::None), 0.0);
        assert!((goal_search_radius_m(NoiseModel::Datasheet) - 7.89).abs() < 0.01);
        assert!((goal_search_radius_m(NoiseModel::Harsh) - 15.79).abs() < 0.01);
        assert_eq!(goal_search_radius_m(NoiseModel::None), 0.0);
    }
}
