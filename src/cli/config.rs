//! `whisker-emu config check|explain`.

use std::path::PathBuf;

use anyhow::anyhow;
use clap::{Args, Subcommand};

use super::load::load;
use super::Failure;
use whisker_emu::config::keys::{matching, KEYS};

/// `config` subcommands.
#[derive(Debug, Subcommand)]
pub enum ConfigCommand {
    /// Validate a scenario (without FILE: the embedded default) and summarize it; exit 2 and
    /// a message naming the file, line and key when it is wrong.
    Check(CheckArgs),
    /// Print every configuration key (or those under KEY) with its unit, default and meaning.
    Explain(ExplainArgs),
}

/// Arguments of `config check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// Scenario file (TOML).
    pub file: Option<PathBuf>,
    /// Override one key, e.g. --set simulation.modes=16 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

/// Arguments of `config explain`.
#[derive(Debug, Args)]
pub struct ExplainArgs {
    /// A key or a section (`simulation`, `whiskers[].length_mm`, `obstacles`).
    pub key: Option<String>,
}

/// Runs a `config` subcommand.
pub fn run(c: &ConfigCommand) -> Result<(), Failure> {
    match c {
        ConfigCommand::Check(a) => check(a),
        ConfigCommand::Explain(a) => explain(a),
    }
}

fn check(a: &CheckArgs) -> Result<(), Failure> {
    let l = load(a.file.as_deref(), &a.sets)?;
    let b = &l.built;
    let mirrored = b.whiskers.iter().filter(|w| w.mirrored).count();
    println!(
        "ok: {}: {} whiskers ({} right, {} left), {} obstacles, physics {} Hz, publish every {} ticks, {} modes, clock {:?}, duration {}",
        l.origin.name,
        b.whiskers.len(),
        b.whiskers.len() - mirrored,
        mirrored,
        b.scene.obstacles.len(),
        b.physics_rate_hz,
        b.publish_every,
        b.params.modes,
        b.clock,
        b.duration_s
            .map_or("until stopped".to_string(), |d| format!("{d} s"))
    );
    Ok(())
}

fn explain(a: &ExplainArgs) -> Result<(), Failure> {
    let rows: Vec<_> = match &a.key {
        None => KEYS.iter().collect(),
        Some(k) => matching(k),
    };
    if rows.is_empty() {
        let sections: Vec<&str> = {
            let mut s: Vec<&str> = KEYS
                .iter()
                .map(|d| d.key.split(['.', '[']).next().unwrap_or(d.key))
                .collect();
            s.dedup();
            s
        };
        return Err(Failure::bad_input(anyhow!(
            "no configuration key `{}` (sections: {})",
            a.key.as_deref().unwrap_or(""),
            sections.join(", ")
        )));
    }
    let w = rows.iter().map(|d| d.key.len()).max().unwrap_or(0);
    for d in rows {
        println!("{:<w$}  [{}]  default {}", d.key, d.unit, d.default);
        println!("{:<w$}  {}", "", d.meaning);
    }
    Ok(())
}
