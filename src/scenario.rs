//! From a parsed configuration to the model's scene: units converted to SI, every value
//! validated with the configuration key it came from.

use std::path::{Path, PathBuf};

use crate::config::{ConfigError, ObstacleConfig, Scenario, WhiskingConfig};
use crate::model::contact::Obstacle;
use crate::model::drive::{BaseMotion, CommandedDrive, Drive, Trajectory};
use crate::model::modes::MAX_MODES;
use crate::model::simulation::{Scene, SimParams, WhiskerSetup};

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
        if !(d.is_finite() && d > 0.0) {
            return Err(invalid(
                origin,
                "simulation.duration_s",
                format!("{d} must be a positive number of seconds"),
            ));
        }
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
    let params = SimParams {
        dt: 1.0 / sim.physics_rate_hz as f64,
        modes: sim.modes,
        statics_interval: sim.statics_interval_ticks,
        drift_tolerance: sim.drift_tolerance,
        statics_tolerance: sim.statics_tolerance,
    };

    // Whiskers.
    if scenario.whiskers.is_empty() && scenario.array.is_none() {
        return Err(invalid(
            origin,
            "whiskers",
            "the scenario has no whisker: add [[whiskers]] entries or an [array] preset",
        ));
    }
    let mut whiskers = Vec::new();
    for (i, w) in scenario.whiskers.iter().enumerate() {
        let key = format!("whiskers[{i}]");
        if w.name.trim().is_empty() {
            return Err(invalid(origin, format!("{key}.name"), "must not be empty"));
        }
        if scenario.whiskers[..i].iter().any(|o| o.name == w.name) {
            return Err(invalid(
                origin,
                format!("{key}.name"),
                format!("`{}` is used by another whisker", w.name),
            ));
        }
        let whisker = w.whisker(&origin.name, &key)?;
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
            return Err(invalid(origin, format!("{key}.intrinsic_curvature_per_mm"), format!("{a} /mm curls the whisker by more than ~60° over its length; |A|·length must be ≤ 2")));
        }
        let h = finite(
            origin,
            &format!("{key}.plane_height_mm"),
            w.plane_height_mm.unwrap_or(0.0),
        )?;
        whiskers.push(WhiskerSetup {
            name: w.name.clone(),
            whisker,
            base_offset_m: [base[0] * 1e-3, base[1] * 1e-3],
            rest_angle_rad: rest.to_radians(),
            curvature_per_m: a * 1e3,
            plane_height_m: h * 1e-3,
        });
    }
    if scenario.array.is_some() {
        return Err(invalid(
            origin,
            "array.preset",
            "array presets are not available in this build",
        ));
    }

    // Obstacles.
    let mut obstacles = Vec::new();
    for (i, o) in scenario.obstacles.iter().enumerate() {
        obstacles.push(obstacle(origin, i, o)?);
    }
    for (wi, w) in whiskers.iter().enumerate() {
        for (oi, o) in obstacles.iter().enumerate() {
            if o.visible_at(w.plane_height_m) && o.signed_distance(w.base_offset_m, 0.0) <= 0.0 {
                return Err(invalid(origin, format!("obstacles[{oi}]"), format!("contains the base of whisker `{}` (whiskers[{wi}]); move it away from the follicle", w.name)));
            }
        }
    }

    let drive = drive(origin, &scenario.whisking)?;
    Ok(Built {
        scene: Scene {
            obstacles,
            drive,
            base: BaseMotion::at_rest([0.0, 0.0], 0.0),
        },
        whiskers,
        params,
        physics_rate_hz: sim.physics_rate_hz,
        publish_every: sim.physics_rate_hz / sim.publish_rate_hz,
        duration_s: sim.duration_s,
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
