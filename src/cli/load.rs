//! Loading a scenario for any subcommand: a file or the embedded default, `--set` overrides,
//! validation. Every failure is bad input (exit 2) and names the file, line or key.

use std::path::Path;

use anyhow::anyhow;

use super::Failure;
use whisker_emu::config::{Scenario, DEFAULT_ORIGIN, DEFAULT_TOML};
use whisker_emu::engine::stepper::Stepper;
use whisker_emu::scenario::{build, Built, Origin};

/// A validated scenario.
pub struct Loaded {
    /// Ready to run.
    pub built: Built,
    /// The parsed configuration.
    pub scenario: Scenario,
    /// Where it came from.
    pub origin: Origin,
    /// The effective TOML (with overrides applied), for recordings.
    pub toml: String,
}

/// Loads `config` (or the embedded default) with `sets` applied.
pub fn load(config: Option<&Path>, sets: &[String]) -> Result<Loaded, Failure> {
    let (text, origin) = match config {
        Some(p) => (
            std::fs::read_to_string(p).map_err(|e| {
                Failure::bad_input(anyhow::anyhow!(
                    "cannot read configuration {}: {e}",
                    p.display()
                ))
            })?,
            Origin::file(p),
        ),
        None => (
            DEFAULT_TOML.to_string(),
            Origin {
                name: DEFAULT_ORIGIN.into(),
                dir: ".".into(),
            },
        ),
    };
    let (scenario, toml) =
        Scenario::with_overrides(&text, &origin.name, sets).map_err(Failure::bad_input)?;
    let built = build(&scenario, &origin).map_err(Failure::bad_input)?;
    Ok(Loaded {
        built,
        scenario,
        origin,
        toml,
    })
}

/// The scenario's mode tables (the costly part of start-up) and its stepper, on
/// `simulation.threads` lanes. Failures are runtime failures (exit 1).
pub fn stepper_of(b: &Built) -> Result<Stepper, Failure> {
    let bank = Stepper::mode_bank(b).map_err(Failure::runtime)?;
    Stepper::with_lanes(b, bank, b.threads).map_err(|e| {
        Failure::runtime(anyhow!(
            "starting the physics threads (simulation.threads = {}): {e}; lower \
             simulation.threads",
            b.threads
        ))
    })
}
