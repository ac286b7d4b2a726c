//! The parameters record: [`CaptureParams`] and its `key=value` text codec.

use super::format::{FORMAT_VERSION, WORLD_HASH};
use crate::noise::NoiseModel;
use crate::rig::{grid_geometry_for, MissionSpec, CYCLE_US, DEFAULT_HOME};
use crate::world::World;
use rota_firmware::plan::PlannerKind;
use std::fmt;
use std::path::Path;

/// The run's parameters: everything replay needs to build the same controller, and what
/// identifies the run. Stored as the first record's `key=value` lines.
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureParams {
    /// Version of `rota-sim` that wrote the capture (`rota_sim_version`).
    pub rota_sim_version: String,
    /// The world file as given on the command line (`world`).
    pub world_path: String,
    /// CRC-64/XZ of the world file's bytes, if it was read (`world_crc64`, hex).
    pub world_hash: Option<u64>,
    /// `--cell-size`, metres, if given (`cell_size_m`).
    pub cell_size_m: Option<f64>,
    /// `--bounds` `[x0, y0, x1, y1]`, metres, if given (`bounds`).
    pub bounds: Option<[f64; 4]>,
    /// Start pose: x, y metres, θ radians (`start`).
    pub start: [f64; 3],
    /// Goal, world frame, metres (`goal`).
    pub goal: [f64; 2],
    /// Planner (`planner`).
    pub planner: PlannerKind,
    /// Noise model (`noise`).
    pub noise: NoiseModel,
    /// Noise seed (`seed`).
    pub seed: u64,
    /// The firmware got the goal as latitude/longitude (`goal_as_latlon`).
    pub goal_as_latlon: bool,
    /// Simulated-time limit, seconds (`max_sim_time_s`).
    pub max_sim_time_s: f64,
    /// GP9 home latitude, longitude, degrees (`gp9_home`).
    pub gp9_home: [f64; 2],
    /// The firmware's grid: centre x, y metres, cell size metres (`grid`).
    pub grid: [f32; 3],
    /// Simulated time per cycle, µs (`cycle_us`).
    pub cycle_us: u64,
}

impl CaptureParams {
    /// The parameters of `spec` run in `world`, loaded from `world_path` (whose bytes are
    /// `world_bytes`, if they could be read) with `--cell-size`/`--bounds` as given.
    pub fn for_mission(
        world_path: &Path,
        world_bytes: Option<&[u8]>,
        cell_size_m: Option<f64>,
        bounds: Option<[f64; 4]>,
        world: &World,
        spec: &MissionSpec,
    ) -> Self {
        let home = world
            .gp9_home()
            .map(|(lat, lon)| [lat, lon])
            .unwrap_or([DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg]);
        let g = grid_geometry_for(world, spec.noise);
        Self {
            rota_sim_version: env!("CARGO_PKG_VERSION").to_string(),
            world_path: world_path.display().to_string(),
            world_hash: world_bytes.map(|b| WORLD_HASH.checksum(b)),
            cell_size_m,
            bounds,
            start: [spec.start.x, spec.start.y, spec.start.theta],
            goal: [spec.goal.0, spec.goal.1],
            planner: spec.planner,
            noise: spec.noise,
            seed: spec.seed,
            goal_as_latlon: spec.goal_as_latlon,
            max_sim_time_s: spec.max_sim_time_s,
            gp9_home: home,
            grid: [g.centre.x, g.centre.y, g.resolution_m],
            cycle_us: CYCLE_US,
        }
    }

    /// The `key=value` text of the parameters record. Numbers use Rust's shortest round-trip
    /// formatting, so parsing gives back the same bits.
    pub fn to_text(&self) -> String {
        fn list<T: fmt::Display>(v: &[T]) -> String {
            v.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(",")
        }
        let mut s = String::new();
        let mut line = |k: &str, v: String| {
            s.push_str(k);
            s.push('=');
            s.push_str(&v);
            s.push('\n');
        };
        line("format", FORMAT_VERSION.to_string());
        line("rota_sim_version", escape(&self.rota_sim_version));
        line("world", escape(&self.world_path));
        if let Some(h) = self.world_hash {
            line("world_crc64", format!("{h:016x}"));
        }
        if let Some(c) = self.cell_size_m {
            line("cell_size_m", c.to_string());
        }
        if let Some(b) = self.bounds {
            line("bounds", list(&b));
        }
        line("start", list(&self.start));
        line("goal", list(&self.goal));
        line("planner", self.planner.name().to_string());
        line("noise", self.noise.name().to_string());
        line("seed", self.seed.to_string());
        line("goal_as_latlon", self.goal_as_latlon.to_string());
        line("max_sim_time_s", self.max_sim_time_s.to_string());
        line("gp9_home", list(&self.gp9_home));
        line("grid", list(&self.grid));
        line("cycle_us", self.cycle_us.to_string());
        s
    }

    /// Parses [`CaptureParams::to_text`]'s output; unknown keys are ignored (later versions may
    /// add some). Errors carry the 1-based line or the missing key.
    pub fn parse(text: &str) -> Result<Self, ParamsError> {
        let mut rota_sim_version = None;
        let mut world_path = None;
        let mut world_hash = None;
        let mut cell_size_m = None;
        let mut bounds = None;
        let mut start = None;
        let mut goal = None;
        let mut planner = None;
        let mut noise = None;
        let mut seed = None;
        let mut goal_as_latlon = None;
        let mut max_sim_time_s = None;
        let mut gp9_home = None;
        let mut grid = None;
        let mut cycle_us = None;
        for (i, raw) in text.lines().enumerate() {
            let line = u32::try_from(i + 1).unwrap_or(u32::MAX);
            let bad = ParamsError::BadLine { line };
            if raw.is_empty() {
                continue;
            }
            let (k, v) = raw.split_once('=').ok_or(bad)?;
            match k {
                "format" => {
                    let f: u16 = v.parse().map_err(|_| bad)?;
                    if f != FORMAT_VERSION {
                        return Err(ParamsError::BadLine { line });
                    }
                }
                "rota_sim_version" => rota_sim_version = Some(unescape(v).ok_or(bad)?),
                "world" => world_path = Some(unescape(v).ok_or(bad)?),
                "world_crc64" => {
                    world_hash = Some(u64::from_str_radix(v, 16).map_err(|_| bad)?);
                }
                "cell_size_m" => cell_size_m = Some(finite(v).ok_or(bad)?),
                "bounds" => bounds = Some(floats::<4>(v).ok_or(bad)?),
                "start" => start = Some(floats::<3>(v).ok_or(bad)?),
                "goal" => goal = Some(floats::<2>(v).ok_or(bad)?),
                "planner" => planner = Some(PlannerKind::from_name(v).ok_or(bad)?),
                "noise" => noise = Some(NoiseModel::from_name(v).ok_or(bad)?),
                "seed" => seed = Some(v.parse::<u64>().map_err(|_| bad)?),
                "goal_as_latlon" => goal_as_latlon = Some(v.parse::<bool>().map_err(|_| bad)?),
                "max_sim_time_s" => max_sim_time_s = Some(finite(v).ok_or(bad)?),
                "gp9_home" => gp9_home = Some(floats::<2>(v).ok_or(bad)?),
                "grid" => {
                    // Written from f32s with f32 formatting, so parsed as f32s.
                    let mut g = [0f32; 3];
                    let mut parts = v.split(',');
                    for o in g.iter_mut() {
                        *o = parts
                            .next()
                            .and_then(|p| p.parse::<f32>().ok())
                            .filter(|x| x.is_finite())
                            .ok_or(bad)?;
                    }
                    if parts.next().is_some() || g[2] <= 0.0 {
                        return Err(bad);
                    }
                    grid = Some(g);
                }
                "cycle_us" => cycle_us = Some(v.parse::<u64>().map_err(|_| bad)?),
                _ => {}
            }
        }
        let need = |key: &'static str| ParamsError::Missing { key };
        Ok(Self {
            rota_sim_version: rota_sim_version.ok_or(need("rota_sim_version"))?,
            world_path: world_path.ok_or(need("world"))?,
            world_hash,
            cell_size_m,
            bounds,
            start: start.ok_or(need("start"))?,
            goal: goal.ok_or(need("goal"))?,
            planner: planner.ok_or(need("planner"))?,
            noise: noise.ok_or(need("noise"))?,
            seed: seed.ok_or(need("seed"))?,
            goal_as_latlon: goal_as_latlon.ok_or(need("goal_as_latlon"))?,
            max_sim_time_s: max_sim_time_s.ok_or(need("max_sim_time_s"))?,
            gp9_home: gp9_home.ok_or(need("gp9_home"))?,
            grid: grid.ok_or(need("grid"))?,
            cycle_us: cycle_us.ok_or(need("cycle_us"))?,
        })
    }
}

fn finite(s: &str) -> Option<f64> {
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

fn floats<const N: usize>(s: &str) -> Option<[f64; N]> {
    let mut out = [0.0; N];
    let mut parts = s.split(',');
    for o in out.iter_mut() {
        *o = finite(parts.next()?)?;
    }
    parts.next().is_none().then_some(out)
}

/// Escapes `\` and line breaks so a value stays on its line.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            c => out.push(c),
        }
    }
    out
}

fn unescape(s: &str) -> Option<String> {
    let mut out = String::with_capacity(s.len());
    let mut it = s.chars();
    while let Some(c) = it.next() {
        if c == '\\' {
            match it.next()? {
                '\\' => out.push('\\'),
                'n' => out.push('\n'),
                'r' => out.push('\r'),
                _ => return None,
            }
        } else {
            out.push(c);
        }
    }
    Some(out)
}

/// Why a parameters record could not be parsed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamsError {
    /// Line `line` (1-based) is malformed or has a bad value.
    BadLine {
        /// 1-based line number.
        line: u32,
    },
    /// A required key is missing.
    Missing {
        /// The key.
        key: &'static str,
    },
}

impl fmt::Display for ParamsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadLine { line } => write!(f, "bad parameter on line {line}"),
            Self::Missing { key } => write!(f, "missing parameter `{key}`"),
        }
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    pub(in crate::capture) fn params() -> CaptureParams {
        CaptureParams {
            rota_sim_version: "0.1.0".into(),
            world_path: "worlds/a b\\c\nd.toml".into(),
            world_hash: Some(0x0123_4567_89ab_cdef),
            cell_size_m: Some(0.05),
            bounds: None,
            start: [0.1, -2.5, std::f64::consts::FRAC_PI_3],
            goal: [1.0 / 3.0, 7.25],
            planner: PlannerKind::Thesis,
            noise: NoiseModel::Datasheet,
            seed: u64::MAX,
            goal_as_latlon: true,
            max_sim_time_s: 15.0,
            gp9_home: [38.75, -9.125],
            grid: [0.1, -0.3, 0.01],
            cycle_us: 10_000,
        }
    }

    #[test]
    fn params_round_trip_exactly() {
        let p = params();
        assert_eq!(CaptureParams::parse(&p.to_text()).unwrap(), p);
    }

    #[test]
    fn params_missing_key_and_bad_line() {
        let text = params().to_text().replace("seed=", "sed=");
        assert_eq!(
            CaptureParams::parse(&text),
            Err(ParamsError::Missing { key: "seed" })
        );
        let text = params().to_text().replace("goal=", "goal=1,");
        assert!(matches!(
            CaptureParams::parse(&text),
            Err(ParamsError::BadLine { .. })
        ));
    }
}
