//! From a parsed configuration to the model's scene: units converted to SI, every value
//! validated with the configuration key it came from.

use std::path::{Path, PathBuf};

use crate::config::{
    ArrayConfig, ArrayPreset, ConfigError, ObstacleConfig, Scenario, SideConfig, WhiskerConfig,
    WhiskingConfig, DEFAULT_TIP_RATIO,
};
use crate::model::array::{self, Preset, Side};
use crate::model::contact::{Obstacle, Probe, RestPolyline};
use crate::model::drive::{BaseMotion, CommandedDrive, Drive, Trajectory};
use crate::model::modes::MAX_MODES;
use crate::model::simulation::{Scene, SimParams, WhiskerSetup};

/// Longest simulated duration a scenario (or `run --duration`) may ask for [s] (~32 years:
/// beyond it, leave the duration out and the run goes on until stopped).
pub const MAX_DURATION_S: f64 = 1e9;

/// A simulated duration [s] as `simulation.duration_s` and `run --duration` accept it; the
/// error says what is allowed.
pub fn check_duration(d: f64) -> Result<f64, String> {
    if d.is_finite() && d > 0.0 && d <= MAX_DURATION_S {
        Ok(d)
    } else {
        Err(format!(
            "{d} must be a positive number of seconds, at most {MAX_DURATION_S:e} (leave it \
             out to run until stopped)"
        ))
    }
}

/// A scenario ready to run.
#[derive(Debug, Clone)]
pub struct Built {
    /// Obstacles, drive, base.
    pub scene: Scene,
    /// Whiskers in configuration order.
    pub whiskers: Vec<WhiskerSetup>,
    /// Numerical parameters.
    pub params: SimParams,
    /// Physics rate [Hz].
    pub physics_rate_hz: u32,
    /// Publish decimation: physics steps per published frame.
    pub publish_every: u32,
    /// Simulated duration [s], if configured.
    pub duration_s: Option<f64>,
    /// Rate limit of the drive when commands take it over [rad/s].
    pub command_max_rate: f64,
    /// Angle range of the drive when commands take it over [rad].
    pub command_range: (f64, f64),
    /// Threads stepping the whiskers (resolved: ≥ 1).
    pub threads: usize,
    /// Clock.
    pub clock: crate::config::ClockKind,
    /// How the realtime clock waits for deadlines.
    pub realtime_wait: crate::config::RealtimeWait,
}

/// Where a configuration came from: its name in messages and the directory relative paths
/// resolve against.
#[derive(Debug, Clone)]
pub struct Origin {
    /// File name or `<embedded default>`.
    pub name: String,
    /// Directory for relative paths.
    pub dir: PathBuf,
}

impl Origin {
    /// The origin of a file.
    pub fn file(path: &Path) -> Self {
        Self {
            name: path.display().to_string(),
            dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
        }
    }
}

/// Most whiskers a scenario may have (a preset's and its `[[whiskers]]` entries together).
pub const MAX_WHISKERS: usize = 4096;

/// Most equilibria a whisker may remember (`simulation.recall_equilibria`; ~0.7 kB each).
const MAX_RECALL: usize = 16_384;

fn invalid(origin: &Origin, key: impl Into<String>, message: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        origin: origin.name.clone(),
        key: key.into(),
        message: message.into(),
    }
}

fn finite(origin: &Origin, key: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(origin, key, format!("{v} is not a finite number")))
    }
}

fn finite2(origin: &Origin, key: &str, v: [f64; 2]) -> Result<[f64; 2], ConfigError> {
    finite(origin, key, v[0])?;
    finite(origin, key, v[1])?;
    Ok(v)
}

/// Validates `scenario` and converts it to the model's units.
pub fn build(scenario: &Scenario, origin: &Origin) -> Result<Built, ConfigError> {
    let sim = &scenario.simulation;
    if sim.physics_rate_hz == 0 || sim.physics_rate_hz > 1_000_000 {
        return Err(invalid(
            origin,
            "simulation.physics_rate_hz",
            format!("{} Hz is outside 1..=1000000", sim.physics_rate_hz),
        ));
    }
    if sim.publish_rate_hz == 0
        || sim.publish_rate_hz > sim.physics_rate_hz
        || sim.physics_rate_hz % sim.publish_rate_hz != 0
    {
        return Err(invalid(
            origin,
            "simulation.publish_rate_hz",
            format!(
                "{} Hz must divide the physics rate {} Hz (e.g. 1000 for 20000)",
                sim.publish_rate_hz, sim.physics_rate_hz
            ),
        ));
    }
    if sim.modes == 0 || sim.modes > MAX_MODES {
        return Err(invalid(
            origin,
            "simulation.modes",
            format!("{} is outside 1..={MAX_MODES}", sim.modes),
        ));
    }
    if let Some(d) = sim.duration_s {
        check_duration(d).map_err(|m| invalid(origin, "simulation.duration_s", m))?;
    }
    if sim.statics_interval_ticks == 0 || sim.statics_interval_ticks > 10_000 {
        return Err(invalid(
            origin,
            "simulation.statics_interval_ticks",
            format!("{} is outside 1..=10000", sim.statics_interval_ticks),
        ));
    }
    if !(sim.drift_tolerance.is_finite() && sim.drift_tolerance > 0.0 && sim.drift_tolerance < 0.5)
    {
        return Err(invalid(
            origin,
            "simulation.drift_tolerance",
            format!("{} must lie in (0, 0.5)", sim.drift_tolerance),
        ));
    }
    if !(sim.statics_tolerance.is_finite()
        && sim.statics_tolerance > 0.0
        && sim.statics_tolerance <= 0.1)
    {
        return Err(invalid(
            origin,
            "simulation.statics_tolerance",
            format!("{} must lie in (0, 0.1]", sim.statics_tolerance),
        ));
    }
    if sim.recall_equilibria > MAX_RECALL {
        return Err(invalid(
            origin,
            "simulation.recall_equilibria",
            format!(
                "{} is outside 0..=16384 (equilibria remembered per whisker; 0 = none)",
                sim.recall_equilibria
            ),
        ));
    }
    let mut params = SimParams {
        dt: 1.0 / sim.physics_rate_hz as f64,
        modes: sim.modes,
        statics_interval: sim.statics_interval_ticks,
        drift_tolerance: sim.drift_tolerance,
        statics_tolerance: sim.statics_tolerance,
        recall_equilibria: sim.recall_equilibria,
        ..SimParams::default()
    };

    // Whiskers: the preset's (in table order), overridden by [[whiskers]] entries of the same
    // name, then the single whiskers in configuration order.
    if scenario.whiskers.is_empty() && scenario.array.is_none() {
        return Err(invalid(
            origin,
            "whiskers",
            "the scenario has no whisker: add [[whiskers]] entries or an [array] preset",
        ));
    }
    let mut entries: Vec<Entry> = match &scenario.array {
        Some(a) => preset_entries(origin, a)?,
        None => Vec::new(),
    };
    let n_preset = entries.len();
    for (i, w) in scenario.whiskers.iter().enumerate() {
        let key = format!("whiskers[{i}]");
        if w.name.is_empty()
            || w.name.len() > 64
            || !w
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
        {
            return Err(invalid(
                origin,
                format!("{key}.name"),
                format!(
                    "`{}`: names are 1–64 characters of A–Z, a–z, 0–9, `_`, `-`, `.` (they name CSV rows, topics and frames)",
                    w.name
                ),
            ));
        }
        if scenario.whiskers[..i].iter().any(|o| o.name == w.name) {
            return Err(invalid(
                origin,
                format!("{key}.name"),
                format!("`{}` is used by another whisker", w.name),
            ));
        }
        match entries[..n_preset]
            .iter_mut()
            .find(|e| e.config.name == w.name)
        {
            Some(e) => {
                e.config = overridden(&e.config, w);
                e.key = key;
            }
            None => entries.push(Entry {
                key,
                config: w.clone(),
            }),
        }
    }
    if entries.len() > MAX_WHISKERS {
        return Err(invalid(
            origin,
            "whiskers",
            format!(
                "{} whiskers (presets and [[whiskers]] entries together): at most \
                 {MAX_WHISKERS} (each takes 0.3–2 MB of tables and remembered solves; a rat \
                 array has 27 a side)",
                entries.len()
            ),
        ));
    }
    let mut whiskers = Vec::new();
    for e in &entries {
        whiskers.push(setup(origin, &e.key, &e.config)?);
    }

    // Obstacles.
    let mut obstacles = Vec::new();
    for (i, o) in scenario.obstacles.iter().enumerate() {
        obstacles.push(obstacle(origin, i, o)?);
    }
    for (w, e) in whiskers.iter().zip(&entries) {
        let base = if w.mirrored {
            [w.base_offset_m[0], -w.base_offset_m[1]]
        } else {
            w.base_offset_m
        };
        for (oi, o) in obstacles.iter().enumerate() {
            if o.visible_at(w.plane_height_m) && o.signed_distance(base, 0.0) <= 0.0 {
                return Err(invalid(
                    origin,
                    format!("obstacles[{oi}]"),
                    format!(
                        "contains the base of whisker `{}` ({}); move it away from the follicle",
                        w.name, e.key
                    ),
                ));
            }
        }
    }

    let drive = drive(origin, &scenario.whisking)?;
    // No whisker may start inside an obstacle: the model starts every whisker at rest and free.
    let start_angle = drive.state(0.0).angle;
    let mirrored_obstacles: Vec<Obstacle> = obstacles.iter().map(Obstacle::mirrored).collect();
    for (w, e) in whiskers.iter().zip(&entries) {
        let rest = RestPolyline::new(w.curvature_per_m, w.whisker.params().length_m, 96);
        let mut world = Vec::new();
        rest.placed(w.base_offset_m, w.rest_angle_rad + start_angle, &mut world);
        let seen = if w.mirrored {
            &mirrored_obstacles
        } else {
            &obstacles
        };
        for (oi, o) in seen.iter().enumerate() {
            let probe = Probe {
                obstacle: o,
                world: &world,
                rest: &rest,
                t: 0.0,
            };
            if o.visible_at(w.plane_height_m) && probe.penetrates() {
                return Err(invalid(
                    origin,
                    format!("obstacles[{oi}]"),
                    format!(
                        "whisker `{}` ({}) lies inside it at t = 0 (at its rest angle plus the drive's start angle {:.1}°); whiskers start free: move the obstacle, or start the drive retracted (e.g. whisking.phase_deg = -90)",
                        w.name, e.key, start_angle.to_degrees()
                    ),
                ));
            }
        }
    }
    let (command_max_rate, command_range) = match &drive {
        Drive::Command(c) => (c.max_rate, c.range),
        _ => (
            crate::config::DEFAULT_COMMAND_MAX_RATE_DEG_S.to_radians(),
            (
                crate::config::DEFAULT_COMMAND_RANGE_DEG[0].to_radians(),
                crate::config::DEFAULT_COMMAND_RANGE_DEG[1].to_radians(),
            ),
        ),
    };
    if sim.threads > 256 {
        return Err(invalid(
            origin,
            "simulation.threads",
            format!("{} is outside 0..=256 (0 = one per core)", sim.threads),
        ));
    }
    if obstacles.is_empty() {
        // Nothing to touch, nothing to solve: no room kept for equilibria.
        params.recall_equilibria = 0;
    }
    let threads = match sim.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    Ok(Built {
        scene: Scene::new(obstacles, drive, BaseMotion::at_rest([0.0, 0.0], 0.0)),
        whiskers,
        params,
        physics_rate_hz: sim.physics_rate_hz,
        publish_every: sim.physics_rate_hz / sim.publish_rate_hz,
        duration_s: sim.duration_s,
        command_max_rate,
        command_range,
        threads,
        clock: sim.clock,
        realtime_wait: sim.realtime_wait,
    })
}

/// A whisker's configuration and the key its errors are reported under.
struct Entry {
    key: String,
    config: WhiskerConfig,
}

/// The preset's whiskers as full configurations (in the units of the keys), so that overrides
/// and validation treat them like any other whisker.
fn preset_entries(origin: &Origin, a: &ArrayConfig) -> Result<Vec<Entry>, ConfigError> {
    let tip = a.tip_ratio.unwrap_or(DEFAULT_TIP_RATIO);
    if !(tip.is_finite() && tip > 0.0 && tip < 0.5) {
        return Err(invalid(
            origin,
            "array.tip_ratio",
            format!("{tip} must lie in (0, 0.5) (real whiskers: about 0.05)"),
        ));
    }
    let preset = match a.preset {
        ArrayPreset::RatRight => Preset::RatRight,
        ArrayPreset::RatLeft => Preset::RatLeft,
        ArrayPreset::RatBoth => Preset::RatBoth,
    };
    let table = array::rat(preset).map_err(|e| invalid(origin, "array.preset", e.to_string()))?;
    Ok(table
        .into_iter()
        .map(|p| {
            let base_um = p.base_radius_m * 1e6;
            Entry {
                key: format!("array.preset (whisker {})", p.name),
                config: WhiskerConfig {
                    length_mm: Some(p.length_m * 1e3),
                    base_radius_um: Some(base_um),
                    tip_radius_um: Some(tip * base_um),
                    youngs_modulus_gpa: a.youngs_modulus_gpa,
                    density_kg_m3: a.density_kg_m3,
                    damping_ratio: a.damping_ratio,
                    base_position_mm: Some([p.base_m[0] * 1e3, p.base_m[1] * 1e3]),
                    rest_angle_deg: Some(p.rest_angle_rad.to_degrees()),
                    intrinsic_curvature_per_mm: Some(p.curvature_per_m * 1e-3),
                    plane_height_mm: Some(p.plane_height_m * 1e3),
                    side: Some(match p.side {
                        Side::Right => SideConfig::Right,
                        Side::Left => SideConfig::Left,
                    }),
                    name: p.name,
                },
            }
        })
        .collect())
}

/// `base` with every key that `over` sets replaced. A new base radius without a new tip
/// radius keeps the preset's tip ratio.
fn overridden(base: &WhiskerConfig, over: &WhiskerConfig) -> WhiskerConfig {
    let tip = match (over.tip_radius_um, over.base_radius_um) {
        (Some(t), _) => Some(t),
        (None, Some(b)) => match (base.tip_radius_um, base.base_radius_um) {
            (Some(t0), Some(b0)) if b0 > 0.0 => Some(t0 / b0 * b),
            _ => None,
        },
        (None, None) => base.tip_radius_um,
    };
    WhiskerConfig {
        name: base.name.clone(),
        length_mm: over.length_mm.or(base.length_mm),
        base_radius_um: over.base_radius_um.or(base.base_radius_um),
        tip_radius_um: tip,
        youngs_modulus_gpa: over.youngs_modulus_gpa.or(base.youngs_modulus_gpa),
        density_kg_m3: over.density_kg_m3.or(base.density_kg_m3),
        damping_ratio: over.damping_ratio.or(base.damping_ratio),
        base_position_mm: over.base_position_mm.or(base.base_position_mm),
        rest_angle_deg: over.rest_angle_deg.or(base.rest_angle_deg),
        intrinsic_curvature_per_mm: over
            .intrinsic_curvature_per_mm
            .or(base.intrinsic_curvature_per_mm),
        plane_height_mm: over.plane_height_mm.or(base.plane_height_mm),
        side: over.side.or(base.side),
    }
}

/// One validated whisker in the model's units; a left whisker is set up in the mirrored frame.
fn setup(origin: &Origin, key: &str, w: &WhiskerConfig) -> Result<WhiskerSetup, ConfigError> {
    let whisker = w.whisker(&origin.name, key)?;
    let base = finite2(
        origin,
        &format!("{key}.base_position_mm"),
        w.base_position_mm.unwrap_or([0.0, 0.0]),
    )?;
    let rest = finite(
        origin,
        &format!("{key}.rest_angle_deg"),
        w.rest_angle_deg.unwrap_or(0.0),
    )?;
    let a = finite(
        origin,
        &format!("{key}.intrinsic_curvature_per_mm"),
        w.intrinsic_curvature_per_mm.unwrap_or(0.0),
    )?;
    if a.abs() * whisker.params().length_m * 1e3 > 2.0 {
        return Err(invalid(
            origin,
            format!("{key}.intrinsic_curvature_per_mm"),
            format!(
                "{a} /mm curls the whisker by more than ~60° over its length; |A|·length must be ≤ 2"
            ),
        ));
    }
    let h = finite(
        origin,
        &format!("{key}.plane_height_mm"),
        w.plane_height_mm.unwrap_or(0.0),
    )?;
    let mirrored = w.side == Some(SideConfig::Left);
    let (base, rest) = if mirrored {
        ([base[0], -base[1]], -rest)
    } else {
        (base, rest)
    };
    Ok(WhiskerSetup {
        name: w.name.clone(),
        whisker,
        base_offset_m: [base[0] * 1e-3, base[1] * 1e-3],
        rest_angle_rad: rest.to_radians(),
        curvature_per_m: a * 1e3,
        plane_height_m: h * 1e-3,
        mirrored,
    })
}

fn obstacle(origin: &Origin, i: usize, o: &ObstacleConfig) -> Result<Obstacle, ConfigError> {
    let key = format!("obstacles[{i}]");
    let mm = |v: [f64; 2]| [v[0] * 1e-3, v[1] * 1e-3];
    let (friction, velocity, height) = match o {
        ObstacleConfig::Rectangle {
            friction,
            velocity_mm_s,
            height_range_mm,
            ..
        }
        | ObstacleConfig::Polygon {
            friction,
            velocity_mm_s,
            height_range_mm,
            ..
        }
        | ObstacleConfig::Circle {
            friction,
            velocity_mm_s,
            height_range_mm,
            ..
        }
        | ObstacleConfig::Wall {
            friction,
            velocity_mm_s,
            height_range_mm,
            ..
        } => (*friction, *velocity_mm_s, *height_range_mm),
    };
    if !(friction.is_finite() && (0.0..=5.0).contains(&friction)) {
        return Err(invalid(
            origin,
            format!("{key}.friction"),
            format!("{friction} is outside 0..=5 (μ ≈ 0.2–0.8 for real surfaces)"),
        ));
    }
    let velocity = finite2(origin, &format!("{key}.velocity_mm_s"), velocity)?;
    let shape_err = |field: &str, e: crate::model::contact::ShapeError| {
        invalid(origin, format!("{key}.{field}"), e.0)
    };
    let mut ob = match o {
        ObstacleConfig::Rectangle { min_mm, max_mm, .. } => {
            let (a, b) = (
                finite2(origin, &format!("{key}.min_mm"), *min_mm)?,
                finite2(origin, &format!("{key}.max_mm"), *max_mm)?,
            );
            Obstacle::rectangle(mm(a), mm(b), friction).map_err(|e| shape_err("max_mm", e))?
        }
        ObstacleConfig::Polygon { vertices_mm, .. } => {
            for v in vertices_mm {
                finite2(origin, &format!("{key}.vertices_mm"), *v)?;
            }
            Obstacle::polygon(vertices_mm.iter().map(|v| mm(*v)).collect(), friction)
                .map_err(|e| shape_err("vertices_mm", e))?
        }
        ObstacleConfig::Circle {
            center_mm,
            radius_mm,
            ..
        } => {
            let c = finite2(origin, &format!("{key}.center_mm"), *center_mm)?;
            Obstacle::circle(mm(c), radius_mm * 1e-3, friction)
                .map_err(|e| shape_err("radius_mm", e))?
        }
        ObstacleConfig::Wall {
            point_mm, normal, ..
        } => {
            let p = finite2(origin, &format!("{key}.point_mm"), *point_mm)?;
            let n = finite2(origin, &format!("{key}.normal"), *normal)?;
            Obstacle::wall(mm(p), n, friction).map_err(|e| shape_err("normal", e))?
        }
    };
    ob.velocity = [velocity[0] * 1e-3, velocity[1] * 1e-3];
    if let Some([lo, hi]) = height {
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(invalid(
                origin,
                format!("{key}.height_range_mm"),
                format!("[{lo}, {hi}] must be finite with min ≤ max"),
            ));
        }
        ob.height_range = Some([lo * 1e-3, hi * 1e-3]);
    }
    Ok(ob)
}

fn drive(origin: &Origin, w: &WhiskingConfig) -> Result<Drive, ConfigError> {
    Ok(match w {
        WhiskingConfig::Constant { rate_deg_s } => {
            let r = finite(origin, "whisking.rate_deg_s", *rate_deg_s)?;
            if r.abs() > 1e5 {
                return Err(invalid(
                    origin,
                    "whisking.rate_deg_s",
                    format!("{r} °/s is beyond any whisking (rats whisk at up to ~5000 °/s)"),
                ));
            }
            Drive::Constant {
                rate: r.to_radians(),
            }
        }
        WhiskingConfig::Sinusoid {
            frequency_hz,
            amplitude_deg,
            offset_deg,
            phase_deg,
        } => {
            let f = finite(origin, "whisking.frequency_hz", *frequency_hz)?;
            if !(f > 0.0 && f <= 1000.0) {
                return Err(invalid(
                    origin,
                    "whisking.frequency_hz",
                    format!("{f} Hz is outside (0, 1000]"),
                ));
            }
            let a = finite(origin, "whisking.amplitude_deg", *amplitude_deg)?;
            if !(0.0..=180.0).contains(&a) {
                return Err(invalid(
                    origin,
                    "whisking.amplitude_deg",
                    format!("{a}° is outside 0..=180"),
                ));
            }
            Drive::Sinusoid {
                frequency_hz: f,
                amplitude: a.to_radians(),
                offset: finite(origin, "whisking.offset_deg", *offset_deg)?.to_radians(),
                phase: finite(origin, "whisking.phase_deg", *phase_deg)?.to_radians(),
            }
        }
        WhiskingConfig::Trajectory { file } => {
            let path = if file.is_absolute() {
                file.clone()
            } else {
                origin.dir.join(file)
            };
            let text = std::fs::read_to_string(&path).map_err(|e| {
                invalid(
                    origin,
                    "whisking.file",
                    format!("cannot read {}: {e}", path.display()),
                )
            })?;
            Drive::Trajectory(Trajectory::from_csv(&text).map_err(|e| {
                invalid(origin, "whisking.file", format!("{}: {e}", path.display()))
            })?)
        }
        WhiskingConfig::Command {
            max_rate_deg_s,
            range_deg,
        } => {
            let r = finite(origin, "whisking.max_rate_deg_s", *max_rate_deg_s)?;
            if r <= 0.0 || r.is_nan() {
                return Err(invalid(
                    origin,
                    "whisking.max_rate_deg_s",
                    format!("{r} must be > 0"),
                ));
            }
            let [lo, hi] = finite2(origin, "whisking.range_deg", *range_deg)?;
            if lo > hi {
                return Err(invalid(
                    origin,
                    "whisking.range_deg",
                    format!("[{lo}, {hi}]: min must not exceed max"),
                ));
            }
            Drive::Command(CommandedDrive::new(
                r.to_radians(),
                (lo.to_radians(), hi.to_radians()),
            ))
        }
    })
}
