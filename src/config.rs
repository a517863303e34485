//! Scenario configuration: serde structs for the TOML keys of the design (§6), loading with
//! errors that name the file, line and key path. Units are in the key names; unknown keys are
//! errors.

pub mod keys;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::model::whisker::{Whisker, WhiskerError, WhiskerParams};

/// A configuration that could not be loaded or is invalid.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read configuration {path}: {cause}")]
    Read {
        /// File.
        path: PathBuf,
        /// Cause (in the message, not a separate source: printed once).
        cause: std::io::Error,
    },
    /// TOML syntax, a wrong type or an unknown key.
    #[error("{origin}:{line}:{column}: {key}{message}")]
    Parse {
        /// File name (or `<embedded default>`).
        origin: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// Key path with a trailing ": ", or empty when unknown.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A `--set KEY=VALUE` override that cannot be applied.
    #[error("--set {arg}: {message}")]
    Set {
        /// The argument as given.
        arg: String,
        /// What is wrong.
        message: String,
    },
    /// A value outside its allowed range, or an inconsistent scenario.
    #[error("{origin}: `{key}`: {message}")]
    Invalid {
        /// File name.
        origin: String,
        /// Key path, e.g. `whiskers[2].base_radius_um`.
        key: String,
        /// What is wrong and what is allowed.
        message: String,
    },
}

/// Default Young's modulus [GPa] (Hartmann et al. 2003 fit resonances with 3–4 GPa).
pub const DEFAULT_YOUNGS_MODULUS_GPA: f64 = 3.0;
/// Default density [kg/m³].
pub const DEFAULT_DENSITY_KG_M3: f64 = 1140.0;
/// Default damping ratio (the paper's value).
pub const DEFAULT_DAMPING_RATIO: f64 = 0.1;
/// Default tip radius as a fraction of the base radius (Hartmann et al. 2003: 5.5/105 µm).
pub const DEFAULT_TIP_RATIO: f64 = 0.05;

/// A whole scenario.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Rates, modes, clock.
    #[serde(default)]
    pub simulation: SimulationConfig,
    /// Single whiskers, and overrides of preset whiskers by name.
    #[serde(default)]
    pub whiskers: Vec<WhiskerConfig>,
    /// A whisker-array preset.
    #[serde(default)]
    pub array: Option<ArrayConfig>,
    /// The whisking drive.
    #[serde(default)]
    pub whisking: WhiskingConfig,
    /// Obstacles in the scene.
    #[serde(default)]
    pub obstacles: Vec<ObstacleConfig>,
    /// Where frames are published.
    #[serde(default)]
    pub outlets: OutletsConfig,
    /// MCAP recording.
    #[serde(default)]
    pub record: RecordConfig,
}

/// `[simulation]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationConfig {
    /// Physics rate [Hz]; the step is dt = 1/physics_rate_hz.
    pub physics_rate_hz: u32,
    /// Publish rate [Hz]; must divide the physics rate.
    pub publish_rate_hz: u32,
    /// Modes per whisker (1..=64).
    pub modes: usize,
    /// Clock: realtime, fast or lockstep.
    pub clock: ClockKind,
    /// How the realtime clock waits for a frame's deadline.
    pub realtime_wait: RealtimeWait,
    /// Simulated duration [s]; absent = until stopped.
    pub duration_s: Option<f64>,
    /// Largest number of physics steps between two quasi-static solves in contact (the interval
    /// adapts below it to keep the interpolation accurate).
    pub statics_interval_ticks: u32,
    /// Drift of the contact position ε (in units of the cone length) after which the modes are
    /// re-projected on the basis at the new ε.
    pub drift_tolerance: f64,
    /// Error bound of the quasi-static interpolation's step control (the estimated largest
    /// interpolation error between two solves, relative to the base moment).
    pub statics_tolerance: f64,
    /// Threads stepping the whiskers (0 = one per available core). Results do not depend on it.
    pub threads: usize,
    /// Equilibria remembered per whisker, recalled when the same problem comes back (a
    /// periodic scene) instead of solved again; 0 = solve every time.
    pub recall_equilibria: usize,
}

impl Default for SimulationConfig {
    fn default() -> Self {
        Self {
            physics_rate_hz: 20_000,
            publish_rate_hz: 1_000,
            modes: 8,
            clock: ClockKind::Realtime,
            realtime_wait: RealtimeWait::Sleep,
            duration_s: None,
            statics_interval_ticks: 200,
            drift_tolerance: 0.002,
            statics_tolerance: 1e-6,
            threads: 0,
            recall_equilibria: 2048,
        }
    }
}

/// How simulated time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockKind {
    /// Paced to the monotonic clock.
    Realtime,
    /// As fast as possible.
    Fast,
    /// Only on step commands.
    Lockstep,
}

/// How the `realtime` clock waits for a frame's deadline once its batch is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RealtimeWait {
    /// Sleep until shortly before the deadline, then spin: light on the CPU.
    #[default]
    Sleep,
    /// Spin all the way (one CPU held busy): no wake-up from sleep, whose delay on a virtual
    /// machine or a loaded host can reach hundreds of µs.
    Spin,
}

/// `[[whiskers]]`: one whisker, or an override of a preset whisker with the same name (then
/// only the given keys change).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WhiskerConfig {
    /// Unique name (e.g. "C1").
    pub name: String,
    /// Real length [mm].
    pub length_mm: Option<f64>,
    /// Base radius [µm].
    pub base_radius_um: Option<f64>,
    /// Tip radius [µm] (default 0.05 × base radius).
    pub tip_radius_um: Option<f64>,
    /// Young's modulus [GPa] (default 3.0).
    pub youngs_modulus_gpa: Option<f64>,
    /// Density [kg/m³] (default 1140).
    pub density_kg_m3: Option<f64>,
    /// Damping ratio (default 0.1).
    pub damping_ratio: Option<f64>,
    /// Base position in the whisking plane [mm], relative to the array's base pose.
    pub base_position_mm: Option<[f64; 2]>,
    /// Base tangent angle at zero drive [deg], counter-clockwise from +x.
    pub rest_angle_deg: Option<f64>,
    /// Intrinsic curvature A in y = A·x² [1/mm]; > 0 curls toward protraction.
    pub intrinsic_curvature_per_mm: Option<f64>,
    /// Height of the whisker's plane [mm] for 2.5-D obstacles.
    pub plane_height_mm: Option<f64>,
    /// Side of the face: `right` (protraction counter-clockwise, the default) or `left`
    /// (protraction clockwise: the whisker is the mirror image of a right one).
    pub side: Option<SideConfig>,
}

/// `whiskers[].side`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SideConfig {
    /// Protraction counter-clockwise.
    Right,
    /// Protraction clockwise.
    Left,
}

impl WhiskerConfig {
    /// The physical parameters in SI units, with defaults for the optional material keys.
    /// Missing required keys and invalid values are reported with `key` (e.g. `whiskers[1]`).
    pub fn params(&self, origin: &str, key: &str) -> Result<WhiskerParams, ConfigError> {
        let missing = |field: &str| ConfigError::Invalid {
            origin: origin.to_string(),
            key: format!("{key}.{field}"),
            message: format!(
                "required for whisker `{}` (not a preset whisker)",
                self.name
            ),
        };
        let length_mm = self.length_mm.ok_or_else(|| missing("length_mm"))?;
        let base_um = self
            .base_radius_um
            .ok_or_else(|| missing("base_radius_um"))?;
        let tip_um = self.tip_radius_um.unwrap_or(DEFAULT_TIP_RATIO * base_um);
        Ok(WhiskerParams {
            length_m: length_mm * 1e-3,
            base_radius_m: base_um * 1e-6,
            tip_radius_m: tip_um * 1e-6,
            youngs_modulus_pa: self
                .youngs_modulus_gpa
                .unwrap_or(DEFAULT_YOUNGS_MODULUS_GPA)
                * 1e9,
            density_kg_m3: self.density_kg_m3.unwrap_or(DEFAULT_DENSITY_KG_M3),
            damping_ratio: self.damping_ratio.unwrap_or(DEFAULT_DAMPING_RATIO),
        })
    }

    /// The validated whisker; a parameter error names the configuration key.
    pub fn whisker(&self, origin: &str, key: &str) -> Result<Whisker, ConfigError> {
        let params = self.params(origin, key)?;
        Whisker::new(params).map_err(|e| whisker_error(origin, key, e))
    }
}

/// Maps a model parameter error to the configuration key it came from.
fn whisker_error(origin: &str, key: &str, e: WhiskerError) -> ConfigError {
    let field = match e.name {
        "length_m" => "length_mm",
        "base_radius_m" => "base_radius_um",
        "tip_radius_m" => "tip_radius_um",
        "youngs_modulus_pa" => "youngs_modulus_gpa",
        other => other,
    };
    ConfigError::Invalid {
        origin: origin.to_string(),
        key: format!("{key}.{field}"),
        message: e.requirement.to_string(),
    }
}

/// `[array]`: a rat whisker-array preset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArrayConfig {
    /// rat-right, rat-left or rat-both.
    pub preset: ArrayPreset,
    /// Tip radius / base radius for every preset whisker (default 0.05).
    #[serde(default)]
    pub tip_ratio: Option<f64>,
    /// Young's modulus of every preset whisker [GPa] (default 3.0).
    #[serde(default)]
    pub youngs_modulus_gpa: Option<f64>,
    /// Density of every preset whisker [kg/m³] (default 1140).
    #[serde(default)]
    pub density_kg_m3: Option<f64>,
    /// Damping ratio of every preset whisker (default 0.1).
    #[serde(default)]
    pub damping_ratio: Option<f64>,
}

/// Array presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ArrayPreset {
    /// The right mystacial array.
    RatRight,
    /// The left array (mirror image).
    RatLeft,
    /// Both sides.
    RatBoth,
}

/// `[whisking]`: θ_b(t) = rest_angle + drive(t); protraction is +.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum WhiskingConfig {
    /// Constant rate.
    Constant {
        /// Rate [deg/s].
        rate_deg_s: f64,
    },
    /// offset + amplitude·sin(2πf t + phase).
    Sinusoid {
        /// Frequency [Hz].
        frequency_hz: f64,
        /// Amplitude [deg].
        amplitude_deg: f64,
        /// Offset [deg].
        #[serde(default)]
        offset_deg: f64,
        /// Phase [deg].
        #[serde(default)]
        phase_deg: f64,
    },
    /// Piecewise-linear angle from a CSV file of `t_s,angle_deg`.
    Trajectory {
        /// CSV file, relative to the configuration file.
        file: PathBuf,
    },
    /// Setpoints from commands (closed loop).
    Command {
        /// Largest angular rate [deg/s].
        #[serde(default = "default_max_rate")]
        max_rate_deg_s: f64,
        /// Allowed drive range [deg] (min, max).
        #[serde(default = "default_range")]
        range_deg: [f64; 2],
    },
}

/// Default rate limit of the commanded drive [deg/s].
pub const DEFAULT_COMMAND_MAX_RATE_DEG_S: f64 = 2000.0;
/// Default angle range of the commanded drive [deg].
pub const DEFAULT_COMMAND_RANGE_DEG: [f64; 2] = [-60.0, 60.0];

fn default_max_rate() -> f64 {
    DEFAULT_COMMAND_MAX_RATE_DEG_S
}
fn default_range() -> [f64; 2] {
    DEFAULT_COMMAND_RANGE_DEG
}

impl Default for WhiskingConfig {
    fn default() -> Self {
        Self::Constant { rate_deg_s: 0.0 }
    }
}

/// `[[obstacles]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum ObstacleConfig {
    /// Axis-aligned rectangle.
    Rectangle {
        /// Lower-left corner [mm].
        min_mm: [f64; 2],
        /// Upper-right corner [mm].
        max_mm: [f64; 2],
        /// Friction coefficient μ.
        #[serde(default)]
        friction: f64,
        /// Constant velocity [mm/s].
        #[serde(default)]
        velocity_mm_s: [f64; 2],
        /// Height range [mm] (2.5-D).
        #[serde(default)]
        height_range_mm: Option<[f64; 2]>,
    },
    /// Convex polygon.
    Polygon {
        /// Vertices [mm], counter-clockwise.
        vertices_mm: Vec<[f64; 2]>,
        /// Friction coefficient μ.
        #[serde(default)]
        friction: f64,
        /// Constant velocity [mm/s].
        #[serde(default)]
        velocity_mm_s: [f64; 2],
        /// Height range [mm].
        #[serde(default)]
        height_range_mm: Option<[f64; 2]>,
    },
    /// Vertical pole.
    Circle {
        /// Center [mm].
        center_mm: [f64; 2],
        /// Radius [mm].
        radius_mm: f64,
        /// Friction coefficient μ.
        #[serde(default)]
        friction: f64,
        /// Constant velocity [mm/s].
        #[serde(default)]
        velocity_mm_s: [f64; 2],
        /// Height range [mm].
        #[serde(default)]
        height_range_mm: Option<[f64; 2]>,
    },
    /// Half-plane wall: the solid side is opposite the normal.
    Wall {
        /// A point on the wall [mm].
        point_mm: [f64; 2],
        /// Outward normal (need not be unit).
        normal: [f64; 2],
        /// Friction coefficient μ.
        #[serde(default)]
        friction: f64,
        /// Constant velocity [mm/s].
        #[serde(default)]
        velocity_mm_s: [f64; 2],
        /// Height range [mm].
        #[serde(default)]
        height_range_mm: Option<[f64; 2]>,
    },
}

/// `[outlets]`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutletsConfig {
    /// `[outlets.iceoryx2]`.
    pub iceoryx2: Iceoryx2Config,
    /// `[outlets.ros2]`.
    pub ros2: Ros2Config,
    /// `[outlets.csv]`.
    pub csv: CsvConfig,
}

/// `[outlets.iceoryx2]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Iceoryx2Config {
    /// Publish on iceoryx2.
    pub enabled: bool,
    /// Services `whisker_emu/<name>/state` and `…/command`.
    pub name: String,
}

impl Default for Iceoryx2Config {
    fn default() -> Self {
        Self {
            enabled: false,
            name: "default".into(),
        }
    }
}

/// `[outlets.ros2]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2Config {
    /// Publish on ROS 2.
    pub enabled: bool,
    /// Topic namespace.
    pub namespace: String,
    /// DDS domain (ROS_DOMAIN_ID overrides).
    pub domain_id: u16,
    /// localhost or subnet.
    pub discovery: Discovery,
}

impl Default for Ros2Config {
    fn default() -> Self {
        Self {
            enabled: false,
            namespace: "/whisker_emu".into(),
            domain_id: 0,
            discovery: Discovery::Localhost,
        }
    }
}

/// DDS discovery scope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Discovery {
    /// Loopback only.
    Localhost,
    /// The local subnet.
    Subnet,
}

/// `[outlets.csv]`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CsvConfig {
    /// Write published frames to a CSV file.
    pub enabled: bool,
    /// File path.
    pub path: Option<PathBuf>,
}

/// `[record]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordConfig {
    /// Record to MCAP.
    pub enabled: bool,
    /// Path; `{start_time}` is replaced.
    pub path: String,
    /// zstd, lz4 or none.
    pub compression: Compression,
    /// Flush interval [ms].
    pub flush_interval_ms: u64,
}

impl Default for RecordConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            path: "recordings/{start_time}.mcap".into(),
            compression: Compression::Zstd,
            flush_interval_ms: 100,
        }
    }
}

/// MCAP chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Compression {
    /// Zstandard.
    Zstd,
    /// LZ4.
    Lz4,
    /// Uncompressed.
    None,
}

/// 1-based (line, column) of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// The embedded default scenario (`config/default.toml`), what `whisker-emu run` uses without a
/// configuration file.
pub const DEFAULT_TOML: &str = include_str!("../config/default.toml");

/// How the embedded default is named in messages.
pub const DEFAULT_ORIGIN: &str = "<embedded default>";

/// One segment of a key path: a table key or an array index.
enum Seg<'a> {
    Key(&'a str),
    Index(usize),
}

/// `whiskers[0].rest_angle_deg` or `whiskers.0.rest_angle_deg` → segments.
fn key_path(key: &str) -> Option<Vec<Seg<'_>>> {
    let mut out = Vec::new();
    for part in key.split('.') {
        let (name, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if name.is_empty() && rest.is_empty() {
            return None;
        }
        if !name.is_empty() {
            match name.parse::<usize>() {
                Ok(i) => out.push(Seg::Index(i)),
                Err(_) => out.push(Seg::Key(name)),
            }
        }
        while let Some(r) = rest.strip_prefix('[') {
            let end = r.find(']')?;
            out.push(Seg::Index(r[..end].parse().ok()?));
            rest = &r[end + 1..];
        }
        if !rest.is_empty() {
            return None;
        }
    }
    (!out.is_empty()).then_some(out)
}

/// Sets `key` (a path) to `value` in `root` (a table), creating intermediate tables.
fn set_path(root: &mut toml::Value, key: &str, value: toml::Value) -> Result<(), String> {
    let path = key_path(key).ok_or_else(|| {
        "malformed key: use dotted names and [index], e.g. whiskers[0].rest_angle_deg".to_string()
    })?;
    let mut cur = root;
    let last = path.len() - 1;
    for (k, seg) in path.iter().enumerate() {
        cur = match seg {
            Seg::Key(name) => {
                let t = cur
                    .as_table_mut()
                    .ok_or_else(|| format!("`{name}` is inside a value that is not a table"))?;
                if k == last {
                    t.insert((*name).to_string(), value);
                    return Ok(());
                }
                if matches!(path[k + 1], Seg::Index(_)) && !t.contains_key(*name) {
                    return Err(format!(
                        "there is no `{name}` array to index (the file defines none)"
                    ));
                }
                t.entry(name.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            Seg::Index(i) => {
                let a = cur
                    .as_array_mut()
                    .ok_or_else(|| format!("[{i}] indexes a value that is not an array"))?;
                let n = a.len();
                let slot = a.get_mut(*i).ok_or_else(|| {
                    format!("index {i} is out of range (the array has {n} entries)")
                })?;
                if k == last {
                    *slot = value;
                    return Ok(());
                }
                slot
            }
        };
    }
    Ok(())
}

/// A `--set` value: TOML (`8`, `true`, `[1.0, 2.0]`, `"x"`), or else a bare string.
/// The value of `--set KEY=VALUE`: TOML, or a bare word taken as a string (`clock=fast`).
/// Text that starts like TOML structure (`[`, `{`, a quote) must parse as TOML.
fn set_value(text: &str) -> Result<toml::Value, String> {
    match format!("v = {text}").parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .ok_or_else(|| format!("`{text}` is not one value")),
        Err(e) if text.starts_with(['[', '{', '"', '\'']) => Err(format!(
            "`{text}` is not a TOML value: {}",
            e.message().trim()
        )),
        Err(_) => Ok(toml::Value::String(text.to_string())),
    }
}

impl Scenario {
    /// Parses TOML text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let de =
            toml::de::Deserializer::parse(text).map_err(|e| parse_error(text, origin, "", &e))?;
        serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let key = if path == "." || path.is_empty() {
                String::new()
            } else {
                format!("`{path}`: ")
            };
            parse_error(text, origin, &key, e.inner())
        })
    }

    /// Parses TOML text, then applies `--set KEY=VALUE` overrides; returns the scenario and its
    /// effective TOML (the text itself when there is no override). Errors in the file name its
    /// line; errors an override causes name the override.
    pub fn with_overrides(
        text: &str,
        origin: &str,
        sets: &[String],
    ) -> Result<(Self, String), ConfigError> {
        let parsed = Self::from_toml(text, origin)?;
        if sets.is_empty() {
            return Ok((parsed, text.to_string()));
        }
        let mut root = toml::Value::Table(
            text.parse::<toml::Table>()
                .map_err(|e| parse_error(text, origin, "", &e))?,
        );
        for arg in sets {
            let Some((key, value)) = arg.split_once('=') else {
                return Err(ConfigError::Set {
                    arg: arg.clone(),
                    message: "expected KEY=VALUE, e.g. --set simulation.modes=16".into(),
                });
            };
            set_value(value.trim())
                .and_then(|v| set_path(&mut root, key.trim(), v))
                .map_err(|message| ConfigError::Set {
                    arg: arg.clone(),
                    message,
                })?;
        }
        let scenario: Self =
            serde_path_to_error::deserialize(root.clone()).map_err(|e| ConfigError::Set {
                arg: sets.join(" "),
                message: format!("`{}`: {}", e.path(), e.inner().message().trim()),
            })?;
        let effective = toml::to_string(&root).map_err(|e| ConfigError::Set {
            arg: sets.join(" "),
            message: format!("the overridden configuration cannot be written back as TOML: {e}"),
        })?;
        Ok((scenario, effective))
    }

    /// Reads and parses a file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|cause| ConfigError::Read {
            path: path.to_path_buf(),
            cause,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The configured single whisker named `name` (presets are resolved by the engine's
    /// scenario builder).
    pub fn find_whisker(&self, name: &str) -> Option<(usize, &WhiskerConfig)> {
        self.whiskers
            .iter()
            .enumerate()
            .find(|(_, w)| w.name == name)
    }
}

fn parse_error(text: &str, origin: &str, key: &str, e: &toml::de::Error) -> ConfigError {
    let (line, column) = e.span().map_or((0, 0), |s| line_col(text, s.start));
    ConfigError::Parse {
        origin: origin.to_string(),
        line,
        column,
        key: key.to_string(),
        message: e.message().trim().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_design_example() {
        let text = r#"
[simulation]
physics_rate_hz = 20000
publish_rate_hz = 1000
modes = 8
clock = "realtime"
duration_s = 10.0

[[whiskers]]
name = "C1"
length_mm = 28.5
base_radius_um = 36.5
tip_radius_um = 1.8
youngs_modulus_gpa = 3.0
density_kg_m3 = 1140
damping_ratio = 0.1
base_position_mm = [0.0, 0.0]
rest_angle_deg = 70.0

[whisking]
kind = "constant"
rate_deg_s = 400.0

[[obstacles]]
kind = "rectangle"
min_mm = [-6.2, 24.9]
max_mm = [5.5, 60.0]
friction = 0.4
"#;
        let s = Scenario::from_toml(text, "example.toml").unwrap();
        assert_eq!(s.whiskers[0].name, "C1");
        let w = s.whiskers[0]
            .whisker("example.toml", "whiskers[0]")
            .unwrap();
        assert!((w.s_tip() - 1.8 / 36.5).abs() < 1e-15);
        assert!(
            matches!(s.whisking, WhiskingConfig::Constant { rate_deg_s } if rate_deg_s == 400.0)
        );
    }

    #[test]
    fn unknown_keys_name_the_line_and_path() {
        let text = "[simulation]\nphysics_rate_hz = 20000\nmodez = 8\n";
        let e = Scenario::from_toml(text, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("bad.toml:3:"), "{e}");
        assert!(e.contains("modez") && e.contains("simulation"), "{e}");
    }

    #[test]
    fn invalid_whisker_values_name_the_key() {
        let text = "[[whiskers]]\nname = \"A\"\nlength_mm = 20\nbase_radius_um = -3\n";
        let s = Scenario::from_toml(text, "w.toml").unwrap();
        let e = s.whiskers[0]
            .whisker("w.toml", "whiskers[0]")
            .unwrap_err()
            .to_string();
        assert!(e.contains("whiskers[0].base_radius_um"), "{e}");
    }
}
