//! `rota --config FILE`: the program's settings as a TOML file.
//!
//! Every field is optional; what a file leaves out keeps its default, and `rota --print-config`
//! prints the effective values in this same format (so its output is a valid configuration).
//! Unknown keys are errors (a misspelt key silently doing nothing is how robots crash), and every
//! number is range-checked before it becomes a [`Duration`] or reaches the firmware: a timeout of
//! 1e300 s is a typo, not a setting.
//!
//! ```toml
//! grid_centre = [0.0, 0.0]  # metres, world frame: centre of the map
//! grid_cell_m = 0.01        # metres per cell
//! cycle_ms = 5.0            # control-loop period
//! fault_exit_s = 10.0       # how long a fault may last before rota gives up (exit 4)
//! start_timeout_s = 15.0    # how long the devices may take to come up (exit 1)
//! max_speed_m_s = 0.8       # cap on the planar speed, metres per second
//! urg_baud = 115200
//! gp9_baud = 115200
//! status_interval_s = 1.0   # one status line this often (0 = never)
//! goal_uncertainty_m = 5.0  # how far the true goal may lie from the given one (0 = exact)
//! goal_search_radius_m = 7.9 # how far off a stand-in may lie before "impossible"
//! odometry_scale = 1.0      # the wheel odometry's calibration on this floor (0.8-1.03)
//!
//! [ethercat]
//! cycle_ms = 2.0            # process-data period on the bus
//! mailbox_timeout_ms = 20.0 # longest wait for one TMCL reply
//! max_missed_cycles = 5     # bus cycles without a good exchange before statuses are stale
//! ```

use rota_firmware::geometry::Point2;
use rota_firmware::map::GridGeometry;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;
use std::time::Duration;

/// Largest configuration file read, bytes.
pub const MAX_CONFIG_BYTES: u64 = 64 * 1024;
/// Longest duration a setting may give, seconds (a day).
pub const MAX_SETTING_S: f64 = 86_400.0;
/// Largest map cell, metres.
pub const MAX_CELL_M: f64 = 1.0;
/// Largest map centre coordinate, metres from the world origin (the GPS frame is local: a map
/// centred further away is a unit mistake).
pub const MAX_CENTRE_M: f64 = 100_000.0;
/// The youBot's top speed, metres per second (thesis: 0.8 m/s).
pub const MAX_SPEED_M_S: f64 = 0.8;
/// Default [`Config::goal_uncertainty_m`], metres: twice the GP9's 2.5 m CEP (docs/gp9.md).
pub const DEFAULT_GOAL_UNCERTAINTY_M: f64 = 2.0 * rota_firmware::drivers::gp9::CEP_M as f64;
/// Default [`Config::goal_search_radius_m`], metres: the GP9's 99.9 % radius
/// (`NEAR_CERTAIN_PER_CEP` × 2.5 m CEP = 7.89 m), rounded up to a decimal that prints as one.
pub const DEFAULT_GOAL_SEARCH_RADIUS_M: f64 = 7.9;
/// The odometry calibrations [`Config::odometry_scale`] may give: the firmware's own range
/// (`rota_firmware::estimate::ODOMETRY_SCALE_RANGE`), written as decimals.
pub const ODOMETRY_SCALE_RANGE: (f64, f64) = (0.8, 1.03);
/// Largest goal uncertainty, metres (a larger one is a unit mistake: the map spans 10 m).
pub const MAX_GOAL_UNCERTAINTY_M: f64 = 100.0;

/// Why a configuration was refused. Each message names the key or the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConfigError {
    /// The file could not be read, or is not a small regular file.
    File(String),
    /// The file is not TOML of this shape (unknown key, wrong type).
    Syntax(String),
    /// A value is out of its range.
    Range(String),
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::File(m) | Self::Syntax(m) | Self::Range(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for ConfigError {}

/// EtherCAT settings, the `[ethercat]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EthercatSettings {
    /// Process-data period, milliseconds (1–4: youbot_driver runs 1 ms; docs/ethercat.md).
    pub cycle_ms: f64,
    /// Longest wait for one TMCL mailbox reply, milliseconds.
    pub mailbox_timeout_ms: f64,
    /// Bus cycles without a good exchange before the firmware's `exchange` fails (its statuses
    /// would be stale); the firmware's base driver counts the failures into a lost link.
    pub max_missed_cycles: u32,
}

impl Default for EthercatSettings {
    fn default() -> Self {
        Self {
            cycle_ms: 2.0,
            mailbox_timeout_ms: 20.0,
            max_missed_cycles: 5,
        }
    }
}

impl EthercatSettings {
    /// Process-data period.
    pub fn cycle(&self) -> Duration {
        Duration::from_secs_f64(self.cycle_ms / 1000.0)
    }

    /// Longest wait for one TMCL reply.
    pub fn mailbox_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.mailbox_timeout_ms / 1000.0)
    }
}

/// The whole file (see the module docs for each key's meaning and unit).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Centre of the map, metres (world frame: x east, y north).
    pub grid_centre: [f64; 2],
    /// Edge of one map cell, metres.
    pub grid_cell_m: f64,
    /// Control-loop period, milliseconds.
    pub cycle_ms: f64,
    /// How long a fault may last before `rota` exits 4, seconds.
    pub fault_exit_s: f64,
    /// How long the devices may take to come up before `rota` exits 1, seconds.
    pub start_timeout_s: f64,
    /// Cap on the planar speed, metres per second; absent = the firmware's default.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_speed_m_s: Option<f64>,
    /// URG serial speed, baud.
    pub urg_baud: u32,
    /// GP9 serial speed, baud.
    pub gp9_baud: u32,
    /// Period of the one-line status on stderr, seconds; 0 = no status lines.
    pub status_interval_s: f64,
    /// How far the true goal may lie from the one given, metres: the map's frame is set by the
    /// GP9's fixes, so the goal is only as exact as they are. When no route reaches the goal the
    /// robot goes to the reachable point nearest it within this distance, and says "impossible"
    /// only when there is none. Default 5 m: twice the GP9's 2.5 m CEP (docs/gp9.md), as the
    /// simulator runs it under datasheet noise; 0 takes the goal as exact (the thesis's perfect
    /// GPS).
    pub goal_uncertainty_m: f64,
    /// How far from the given goal the point standing in for it may lie, metres, where that is
    /// farther than `goal_uncertainty_m`: the goal is called impossible only when nothing within
    /// this distance is reachable. A GPS error has no bound, and one start-up fix in sixteen lies
    /// beyond twice the CEP; such a fix can carry the goal past an outer wall, farther than
    /// `goal_uncertainty_m` from anywhere the robot can go. Default 7.9 m: the GP9's 99.9 %
    /// radius. A robot wedged on the way still counts as near the goal only within
    /// `goal_uncertainty_m` of it. Unused when `goal_uncertainty_m` is 0.
    pub goal_search_radius_m: f64,
    /// The wheel odometry's calibration: the factor its distance and turn are multiplied by
    /// (dimensionless, 0.8–1.03; 1 = the wheels' own figures). Wheels slip, so on most floors
    /// they report more travel than the robot makes; drive a known distance, divide it by what
    /// the odometry says, and set that here.
    pub odometry_scale: f64,
    /// EtherCAT settings.
    pub ethercat: EthercatSettings,
}

impl Default for Config {
    fn default() -> Self {
        let grid = GridGeometry::default();
        debug_assert_eq!(grid.resolution_m, 0.01);
        Self {
            grid_centre: [f64::from(grid.centre.x), f64::from(grid.centre.y)],
            // The thesis's 1 cm, written as a decimal (the f32 default would print 0.00999…).
            grid_cell_m: 0.01,
            cycle_ms: 5.0,
            fault_exit_s: 10.0,
            start_timeout_s: 15.0,
            max_speed_m_s: None,
            urg_baud: 115_200,
            gp9_baud: 115_200,
            status_interval_s: 1.0,
            goal_uncertainty_m: DEFAULT_GOAL_UNCERTAINTY_M,
            goal_search_radius_m: DEFAULT_GOAL_SEARCH_RADIUS_M,
            odometry_scale: 1.0,
            ethercat: EthercatSettings::default(),
        }
    }
}

impl Config {
    /// Reads and checks `path`: a regular file of at most [`MAX_CONFIG_BYTES`] (not a device or a
    /// FIFO, which could be endless or never answer).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let name = path.display();
        let meta =
            std::fs::metadata(path).map_err(|e| ConfigError::File(format!("{name}: {e}")))?;
        if !meta.is_file() {
            return Err(ConfigError::File(format!("{name}: not a regular file")));
        }
        if meta.len() > MAX_CONFIG_BYTES {
            return Err(ConfigError::File(format!(
                "{name}: {} bytes, more than the {MAX_CONFIG_BYTES} a configuration may have",
                meta.len()
            )));
        }
        let text =
            std::fs::read_to_string(path).map_err(|e| ConfigError::File(format!("{name}: {e}")))?;
        Self::parse(&text).map_err(|e| match e {
            ConfigError::File(m) => ConfigError::File(m),
            ConfigError::Syntax(m) => ConfigError::Syntax(format!("{name}: {m}")),
            ConfigError::Range(m) => ConfigError::Range(format!("{name}: {m}")),
        })
    }

    /// Parses and checks a configuration's text.
    pub fn parse(text: &str) -> Result<Self, ConfigError> {
        let config: Self = toml::from_str(text).map_err(|e| {
            ConfigError::Syntax(e.message().trim().to_string() + &line_of(text, e.span()))
        })?;
        config.check()?;
        Ok(config)
    }

    /// The effective values as TOML (what `rota --print-config` prints).
    pub fn to_toml(&self) -> String {
        // Serialising plain numbers and a table cannot fail.
        toml::to_string(self).unwrap_or_default()
    }

    /// Range-checks every value.
    pub fn check(&self) -> Result<(), ConfigError> {
        for (i, c) in self.grid_centre.iter().enumerate() {
            if c.is_nan() || c.abs() > MAX_CENTRE_M {
                return Err(range(format!(
                    "grid_centre[{i}] must be within ±{MAX_CENTRE_M} m, got {c}"
                )));
            }
        }
        within("grid_cell_m", self.grid_cell_m, 0.001, MAX_CELL_M, "m")?;
        within("cycle_ms", self.cycle_ms, 1.0, 100.0, "ms")?;
        within("fault_exit_s", self.fault_exit_s, 0.1, MAX_SETTING_S, "s")?;
        within(
            "start_timeout_s",
            self.start_timeout_s,
            0.1,
            MAX_SETTING_S,
            "s",
        )?;
        if let Some(v) = self.max_speed_m_s {
            within("max_speed_m_s", v, 0.01, MAX_SPEED_M_S, "m/s")?;
        }
        for (key, baud) in [("urg_baud", self.urg_baud), ("gp9_baud", self.gp9_baud)] {
            if !(1_200..=4_000_000).contains(&baud) {
                return Err(range(format!(
                    "{key} must be a baud rate from 1200 to 4000000, got {baud}"
                )));
            }
        }
        if self.status_interval_s != 0.0 {
            within(
                "status_interval_s",
                self.status_interval_s,
                0.1,
                MAX_SETTING_S,
                "s",
            )?;
        }
        // 0 turns each off; anything else is a distance on the map's scale.
        for (key, v) in [
            ("goal_uncertainty_m", self.goal_uncertainty_m),
            ("goal_search_radius_m", self.goal_search_radius_m),
        ] {
            if v != 0.0 {
                within(key, v, 0.01, MAX_GOAL_UNCERTAINTY_M, "m")?;
            }
        }
        let (lo, hi) = ODOMETRY_SCALE_RANGE;
        within("odometry_scale", self.odometry_scale, lo, hi, "(a factor)")?;
        let e = &self.ethercat;
        within("ethercat.cycle_ms", e.cycle_ms, 0.5, 10.0, "ms")?;
        within(
            "ethercat.mailbox_timeout_ms",
            e.mailbox_timeout_ms,
            1.0,
            1000.0,
            "ms",
        )?;
        if !(1..=10_000).contains(&e.max_missed_cycles) {
            return Err(range(format!(
                "ethercat.max_missed_cycles must be from 1 to 10000, got {}",
                e.max_missed_cycles
            )));
        }
        Ok(())
    }

    /// The firmware's map geometry.
    pub fn grid(&self) -> GridGeometry {
        GridGeometry {
            centre: Point2::new(self.grid_centre[0] as f32, self.grid_centre[1] as f32),
            resolution_m: self.grid_cell_m as f32,
        }
    }

    /// Control-loop period.
    pub fn cycle(&self) -> Duration {
        Duration::from_secs_f64(self.cycle_ms / 1000.0)
    }

    /// How long a fault may last.
    pub fn fault_exit(&self) -> Duration {
        Duration::from_secs_f64(self.fault_exit_s)
    }

    /// How long the devices may take to come up.
    pub fn start_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.start_timeout_s)
    }

    /// Period of the status line; `None` = no status lines.
    pub fn status_interval(&self) -> Option<Duration> {
        (self.status_interval_s > 0.0).then(|| Duration::from_secs_f64(self.status_interval_s))
    }
}

fn range(msg: String) -> ConfigError {
    ConfigError::Range(msg)
}

fn within(key: &str, v: f64, min: f64, max: f64, unit: &str) -> Result<(), ConfigError> {
    if v.is_nan() || v < min || v > max {
        return Err(range(format!(
            "{key} must be from {min} to {max} {unit}, got {v}"
        )));
    }
    Ok(())
}

/// " (line N)" for an error span, so the message points into the file.
fn line_of(text: &str, span: Option<core::ops::Range<usize>>) -> String {
    span.and_then(|s| text.get(..s.start))
        .map(|before| format!(" (line {})", before.matches('\n').count() + 1))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_through_print_config() {
        let printed = Config::default().to_toml();
        assert_eq!(Config::parse(&printed), Ok(Config::default()));
        assert!(printed.contains("cycle_ms = 5.0"), "{printed}");
        assert!(printed.contains("[ethercat]"), "{printed}");
    }

    #[test]
    fn the_odometry_calibration_range_is_the_firmwares() {
        let (lo, hi) = ODOMETRY_SCALE_RANGE;
        assert_eq!(
            (lo as f32, hi as f32),
            rota_firmware::estimate::ODOMETRY_SCALE_RANGE
        );
    }

    #[test]
    fn the_shipped_example_is_the_defaults() {
        let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/rota.toml");
        assert_eq!(Config::load(&example), Ok(Config::default()));
    }

    #[test]
    fn a_file_sets_only_what_it_names() {
        let c = Config::parse("fault_exit_s = 3\ncycle_ms = 10\n[ethercat]\ncycle_ms = 1\n")
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(c.fault_exit(), Duration::from_secs(3));
        assert_eq!(c.cycle(), Duration::from_millis(10));
        assert_eq!(c.ethercat.cycle_ms, 1.0);
        assert_eq!(c.start_timeout_s, Config::default().start_timeout_s);
        let g = Config::parse("grid_centre = [2.5, -1]\ngrid_cell_m = 0.02")
            .unwrap_or_else(|e| panic!("{e}"))
            .grid();
        assert_eq!((g.centre.x, g.centre.y, g.resolution_m), (2.5, -1.0, 0.02));
    }

    #[test]
    fn absurd_settings_are_refused_not_panicked_on() {
        for bad in [
            "fault_exit_s = 1e300",
            "cycle_ms = 1e300",
            "start_timeout_s = 1e20",
            "grid_cell_m = 1e9",
            "grid_cell_m = 0",
            "grid_centre = [1e300, 0]",
            "grid_centre = [nan, 0]",
            "max_speed_m_s = 5",
            "fault_exit_s = inf",
            "cycle_ms = -1",
            "urg_baud = 0",
            "status_interval_s = -1",
            "goal_uncertainty_m = -1",
            "goal_uncertainty_m = nan",
            "goal_uncertainty_m = 1e9",
            "goal_search_radius_m = -1",
            "goal_search_radius_m = inf",
            "goal_search_radius_m = 1e9",
            "odometry_scale = 0",
            "odometry_scale = 2",
            "odometry_scale = nan",
            "[ethercat]\ncycle_ms = 100",
            "[ethercat]\nmax_missed_cycles = 0",
        ] {
            assert!(
                matches!(Config::parse(bad), Err(ConfigError::Range(_))),
                "{bad} was taken"
            );
        }
    }

    #[test]
    fn the_default_search_radius_is_the_gp9s_near_certain_radius_rounded_up() {
        use rota_firmware::drivers::gp9::{CEP_M, NEAR_CERTAIN_PER_CEP};
        let exact = f64::from(NEAR_CERTAIN_PER_CEP) * f64::from(CEP_M);
        assert!(DEFAULT_GOAL_SEARCH_RADIUS_M >= exact, "{exact}");
        assert!(DEFAULT_GOAL_SEARCH_RADIUS_M - exact < 0.05, "{exact}");
        const { assert!(DEFAULT_GOAL_SEARCH_RADIUS_M > DEFAULT_GOAL_UNCERTAINTY_M) };
    }

    #[test]
    fn unknown_keys_and_wrong_types_are_syntax_errors_with_a_line() {
        let e = Config::parse("cycle_ms = 5\ncycel_ms = 5\n");
        match e {
            Err(ConfigError::Syntax(m)) => assert!(m.contains("line 2"), "{m}"),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            Config::parse("cycle_ms = \"fast\""),
            Err(ConfigError::Syntax(_))
        ));
        assert!(matches!(
            Config::parse("grid_centre = 1,2"),
            Err(ConfigError::Syntax(_))
        ));
    }

    #[test]
    fn only_a_small_regular_file_is_read() {
        assert!(matches!(
            Config::load(Path::new("/dev/zero")),
            Err(ConfigError::File(_))
        ));
        assert!(matches!(
            Config::load(Path::new("/")),
            Err(ConfigError::File(_))
        ));
        let dir = std::env::temp_dir().join(format!("rota-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let big = dir.join("big.toml");
        std::fs::write(&big, vec![b'#'; 100_000]).unwrap();
        assert!(matches!(Config::load(&big), Err(ConfigError::File(_))));
        let ok = dir.join("ok.toml");
        std::fs::write(&ok, "cycle_ms = 5\n").unwrap();
        assert_eq!(Config::load(&ok), Ok(Config::default()));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
