//! Flags shared by `run` and `serve`, and the parsers of their values. Numeric flags take values
//! that start with `-` (`--start -2,3,0`; `--seed -1` is then named as a bad seed, not taken for
//! an unknown flag).

use super::CliError;
use clap::Args;
use rota_host_sim::noise::NoiseModel;
use rota_host_sim::world::mission::{check_mission, check_options};
use rota_host_sim::world::{Pose, World, WorldFormat, WorldOptions};
use std::path::PathBuf;

/// The world and where in it the robot starts and goes.
#[derive(Debug, Args)]
pub struct WorldArgs {
    /// The world: a .toml scene, a Moving AI .map grid or a BARN .csv of cylinders.
    #[arg(
        long,
        value_name = "PATH",
        required_unless_present = "scen",
        conflicts_with = "scen"
    )]
    pub world: Option<PathBuf>,
    /// Instead of --world: a Moving AI scenario file; its map (relative to the file), start cell
    /// (facing the goal) and goal cell, at --cell-size metres per cell.
    #[arg(long, value_name = "FILE.scen")]
    pub scen: Option<PathBuf>,
    /// The scenario of --scen to run, 0-based after the `version 1` line.
    #[arg(long, value_name = "N", requires = "scen", default_value_t = 0)]
    pub index: usize,
    /// Metres per cell of a .map world (default 0.05); refused for other formats.
    #[arg(long, value_name = "M", value_parser = parse_positive, allow_hyphen_values = true)]
    pub cell_size: Option<f64>,
    /// Close the world with walls at these bounds, metres (a .csv world's default: the
    /// cylinders' bounding box plus 1 m; replaces a .toml world's; narrows a .map world).
    #[arg(long, value_name = "X0,Y0,X1,Y1", value_parser = parse_numbers::<4>,
          allow_hyphen_values = true)]
    pub bounds: Option<[f64; 4]>,
    /// Start pose: metres east and north, heading in radians counter-clockwise from east
    /// (required unless the world file has one).
    #[arg(long, value_name = "X,Y,THETA", value_parser = parse_pose, allow_hyphen_values = true)]
    pub start: Option<Pose>,
    /// Goal, metres east and north (required for `run` unless the world file has one).
    #[arg(long, value_name = "X,Y", value_parser = parse_numbers::<2>, allow_hyphen_values = true)]
    pub goal: Option<[f64; 2]>,
}

/// The noise model and its seed.
#[derive(Debug, Args)]
pub struct NoiseArgs {
    /// Sensor and wheel noise: none (the thesis's conditions), datasheet or harsh.
    #[arg(long, value_name = "none|datasheet|harsh", value_parser = parse_noise,
          default_value = "none")]
    pub noise: NoiseModel,
    /// Seed of every noise source (and of --faults).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 0,
        allow_hyphen_values = true
    )]
    pub seed: u64,
}

/// A loaded world with a checked start and goal.
pub struct Loaded {
    /// The world file.
    pub path: PathBuf,
    /// The options it was loaded with.
    pub options: WorldOptions,
    /// The world.
    pub world: World,
    /// The start pose.
    pub start: Pose,
    /// The goal (flag or world file), metres.
    pub goal: Option<(f64, f64)>,
}

impl WorldArgs {
    /// Loads the world and takes the start (flag, else the world file's; required) and the goal
    /// (flag, else the world file's), refusing a mission that makes no sense in the world.
    pub fn load(&self) -> Result<Loaded, CliError> {
        let scenario = match &self.scen {
            Some(f) => Some(
                rota_host_sim::world::scen::load_index(f, self.index)
                    .map(|s| (s.map_path(f), s))
                    .map_err(|e| CliError::file(f, e))?,
            ),
            None => None,
        };
        let path = match (&scenario, &self.world) {
            (Some((p, _)), _) => p.clone(),
            (None, Some(w)) => w.clone(),
            // clap requires one of them.
            (None, None) => return Err(CliError("--world PATH is required".into())),
        };
        let cell_m = self
            .cell_size
            .unwrap_or(rota_host_sim::world::DEFAULT_CELL_SIZE_M);
        let options = WorldOptions {
            cell_size_m: self.cell_size,
            bounds: self.bounds,
        };
        // An unknown extension is left to World::load, which names it.
        if let Some(format) = path
            .extension()
            .and_then(|e| e.to_str())
            .and_then(WorldFormat::from_extension)
        {
            check_options(format, &options).map_err(|e| CliError::file(&path, e))?;
        }
        let world = World::load(&path, &options).map_err(|e| CliError::file(&path, e))?;
        let start = match (self.start, &scenario) {
            (Some(s), _) => s,
            (None, Some((_, s))) => {
                let (x, y) = s.start_m(cell_m);
                Pose {
                    x,
                    y,
                    theta: s.start_heading_rad(),
                }
            }
            (None, None) => world.start().ok_or_else(|| {
                CliError::file(&path, "the world has no start: give --start X,Y,THETA")
            })?,
        };
        let goal = match (self.goal, &scenario) {
            (Some([x, y]), _) => Some((x, y)),
            (None, Some((_, s))) => Some(s.goal_m(cell_m)),
            (None, None) => world.goal(),
        };
        check_mission(&world, start, goal).map_err(|e| CliError::file(&path, e))?;
        Ok(Loaded {
            path,
            options,
            world,
            start,
            goal,
        })
    }
}

/// `N` comma-separated finite numbers.
pub fn parse_numbers<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let bad = || format!("takes {N} comma-separated numbers, got `{s}`");
    if parts.len() != N {
        return Err(bad());
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p.trim().parse::<f64>().map_err(|_| bad())?;
        if !o.is_finite() {
            return Err(bad());
        }
    }
    Ok(out)
}

fn parse_pose(s: &str) -> Result<Pose, String> {
    let [x, y, theta] = parse_numbers::<3>(s)?;
    Ok(Pose { x, y, theta })
}

/// A finite number above zero.
pub fn parse_positive(s: &str) -> Result<f64, String> {
    s.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite() && *v > 0.0)
        .ok_or_else(|| format!("takes a positive number, got `{s}`"))
}

fn parse_noise(s: &str) -> Result<NoiseModel, String> {
    NoiseModel::from_name(s).ok_or_else(|| format!("unknown noise `{s}` (none, datasheet, harsh)"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_take_exactly_n_finite_values() {
        assert_eq!(parse_numbers::<2>("-2, 3.5"), Ok([-2.0, 3.5]));
        assert!(parse_numbers::<2>("1,2,3").is_err());
        assert!(parse_numbers::<2>("1,inf").is_err());
        assert!(parse_numbers::<2>("1,NaN").is_err());
        assert!(parse_numbers::<2>("1,x").is_err());
    }

    #[test]
    fn positive_refuses_zero_negative_and_infinite() {
        for s in ["0", "-1", "inf", "NaN", "x"] {
            assert!(parse_positive(s).is_err(), "{s}");
        }
        assert_eq!(parse_positive("0.1"), Ok(0.1));
    }
}
