//! `whisker-emu modes`: the mode table of one tip condition as text or JSON.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{anyhow, Context};
use clap::Args;
use serde::Serialize;

use super::Failure;
use whisker_emu::model::modes::{ExactModes, TipCondition, MAX_MODES};
use whisker_emu::model::whisker::Whisker;

/// Arguments of `modes`.
#[derive(Debug, Args)]
#[command(after_help = "\
Without --config the paper's reference whisker is used (ideal cone length L = 30 mm,
k = 30.4 ms, tip ratio 0.05). With the free condition ε defaults to the whisker's tip
s_tip = r_tip/r_base; pinned and clamped need --contact-s.

Examples:
  whisker-emu modes --bc free
  whisker-emu modes --bc pinned --contact-s 0.2 --count 5 --json
  whisker-emu modes --bc free --config config/pole.toml --whisker C1")]
pub struct ModesArgs {
    /// Boundary condition at s = ε: free (in air), pinned (rolling over an edge), clamped
    /// (sliding along a face).
    #[arg(long, value_name = "COND")]
    pub bc: TipCondition,
    /// Contact position ε: normalized arc length from the cone apex (0) to the base (1). For the
    /// free condition, the position of the free end (default: the whisker's s_tip).
    #[arg(long, value_name = "E")]
    pub contact_s: Option<f64>,
    /// Number of modes, 1 to 64.
    #[arg(long, value_name = "N", default_value_t = 8)]
    pub count: usize,
    /// Scenario file holding the whisker (needs --whisker).
    #[arg(long, value_name = "FILE", requires = "whisker")]
    pub config: Option<PathBuf>,
    /// Name of a whisker in the scenario (needs --config).
    #[arg(long, value_name = "NAME", requires = "config")]
    pub whisker: Option<String>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct ModeJson {
    kappa: f64,
    omega_rad_s: f64,
    frequency_hz: f64,
}

#[derive(Serialize)]
struct ModesJson {
    bc: TipCondition,
    contact_s: f64,
    k_s: f64,
    modes: Vec<ModeJson>,
}

fn whisker_of(args: &ModesArgs) -> Result<(Whisker, String), Failure> {
    match (&args.config, &args.whisker) {
        (Some(path), Some(name)) => {
            let l = super::load::load(Some(path), &[])?;
            let origin = l.origin.name;
            let w = l
                .built
                .whiskers
                .iter()
                .find(|w| &w.name == name)
                .ok_or_else(|| {
                    let known: Vec<&str> =
                        l.built.whiskers.iter().map(|w| w.name.as_str()).collect();
                    Failure::bad_input(anyhow!(
                        "{origin}: no whisker named `{name}` (whiskers: {})",
                        known.join(", ")
                    ))
                })?;
            Ok((w.whisker, format!("whisker {name} of {origin}")))
        }
        _ => Ok((
            Whisker::paper_reference(),
            "the paper's reference whisker".to_string(),
        )),
    }
}

/// Runs `modes`.
pub fn run(args: &ModesArgs) -> Result<(), Failure> {
    if args.count == 0 || args.count > MAX_MODES {
        return Err(Failure::bad_input(anyhow!(
            "--count {} is outside 1..={MAX_MODES}",
            args.count
        )));
    }
    let (whisker, label) = whisker_of(args)?;
    let eps = match (args.contact_s, args.bc) {
        (Some(e), _) => e,
        (None, TipCondition::Free) => whisker.s_tip(),
        (None, bc) => {
            return Err(Failure::bad_input(anyhow!(
                "--contact-s is required for the {bc} condition (the contact position ε in (s_tip, 1); s_tip = {:.4} for {label})",
                whisker.s_tip()
            )))
        }
    };
    if !(eps.is_finite() && eps > 0.0 && eps < 1.0) {
        return Err(Failure::bad_input(anyhow!(
            "--contact-s {eps} is outside (0, 1)"
        )));
    }
    if args.bc != TipCondition::Free && eps < whisker.s_tip() {
        return Err(Failure::bad_input(anyhow!(
            "--contact-s {eps} lies beyond the tip of {label} (s_tip = {:.4}): the contact must be on the whisker",
            whisker.s_tip()
        )));
    }
    let modes = ExactModes::solve(args.bc, eps, args.count).map_err(Failure::runtime)?;
    let k_s = whisker.k_s();
    let rows: Vec<ModeJson> = modes
        .modes
        .iter()
        .map(|m| ModeJson {
            kappa: m.kappa,
            omega_rad_s: whisker.omega_rad_s(m.kappa),
            frequency_hz: whisker.frequency_hz(m.kappa),
        })
        .collect();
    let mut out = std::io::stdout().lock();
    let written = if args.json {
        let doc = ModesJson {
            bc: args.bc,
            contact_s: eps,
            k_s,
            modes: rows,
        };
        serde_json::to_writer_pretty(&mut out, &doc)
            .context("writing JSON")
            .and_then(|_| writeln!(out).context("writing JSON"))
    } else {
        (|| -> std::io::Result<()> {
            writeln!(
                out,
                "{} tip at ε = {eps:.6}, {label}: L = {:.3} mm, k = {:.4} ms, s_tip = {:.4}",
                args.bc,
                whisker.cone_length_m() * 1e3,
                k_s * 1e3,
                whisker.s_tip()
            )?;
            writeln!(
                out,
                "{:>4} {:>16} {:>16} {:>14}",
                "i", "kappa", "omega_rad_s", "frequency_hz"
            )?;
            for (i, r) in rows.iter().enumerate() {
                writeln!(
                    out,
                    "{:>4} {:>16.9} {:>16.6} {:>14.6}",
                    i + 1,
                    r.kappa,
                    r.omega_rad_s,
                    r.frequency_hz
                )?;
            }
            Ok(())
        })()
        .context("writing the table")
    };
    // A closed pipe (e.g. `| head`) is not a failure of the computation.
    match written {
        Err(e)
            if e.root_cause()
                .downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe) =>
        {
            Ok(())
        }
        other => other.map_err(Failure::runtime),
    }
}
