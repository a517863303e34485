//! `whisker-emu simulate`: runs a scenario as fast as possible and writes every published frame
//! to CSV, optionally with a plot.

use std::fs::File;
use std::io::{BufWriter, IsTerminal, Write};
use std::path::PathBuf;

use anyhow::{anyhow, Context};
use clap::Args;

use super::plot::{self, Recording};
use super::Failure;
use whisker_emu::config::Scenario;
use whisker_emu::engine::stepper::Stepper;
use whisker_emu::outlets::csv;
use whisker_emu::scenario::{build, Origin};

/// Arguments of `simulate`.
#[derive(Debug, Args)]
#[command(after_help = "\
Runs the physics on the fast clock (no pacing, no network) and writes one CSV row per whisker
per published tick: t_s, whisker, phase, contact_s, base_angle_rad, kappa_per_m,
dkappa_per_m_s, moment_nm, kappa_qs_per_m, force_x_n, force_y_n, contact_x_m, contact_y_m,
flags, event. Example:
  whisker-emu simulate config/paper-fig3.toml --duration 0.1 --out fig3.csv --plot fig3.svg")]
pub struct SimulateArgs {
    /// Scenario file (TOML).
    pub config: PathBuf,
    /// Simulated duration [s]; defaults to simulation.duration_s of the scenario.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Output file (.csv).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Also draw κ, dκ/dt, the phases and whisker profiles (.svg or .png).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// Runs `simulate`.
pub fn run(args: &SimulateArgs) -> Result<(), Failure> {
    let scenario = Scenario::load(&args.config).map_err(Failure::bad_input)?;
    let origin = Origin::file(&args.config);
    let built = build(&scenario, &origin).map_err(Failure::bad_input)?;
    let duration = match (args.duration, built.duration_s) {
        (Some(d), _) => d,
        (None, Some(d)) => d,
        (None, None) => {
            return Err(Failure::bad_input(anyhow!(
                "no duration: pass --duration S or set simulation.duration_s in {}",
                origin.name
            )))
        }
    };
    if !(duration.is_finite() && duration > 0.0 && duration <= 1e6) {
        return Err(Failure::bad_input(anyhow!(
            "--duration {duration} must be a positive number of seconds"
        )));
    }
    match args.out.extension().and_then(|e| e.to_str()) {
        Some("csv") => {}
        other => {
            return Err(Failure::bad_input(anyhow!(
                "--out {}: unsupported format {:?} (use .csv)",
                args.out.display(),
                other.unwrap_or("")
            )))
        }
    }
    if let Some(p) = &args.plot {
        plot::check_path(p).map_err(Failure::bad_input)?;
    }
    let bank = Stepper::mode_bank(&built).map_err(Failure::runtime)?;
    let mut stepper = Stepper::new(&built, bank);
    let file = File::create(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))
        .map_err(Failure::bad_input)?;
    let mut w = BufWriter::new(file);
    let io = |e: std::io::Error| Failure::runtime(anyhow!("writing {}: {e}", args.out.display()));
    writeln!(w, "{}", csv::HEADER).map_err(io)?;
    let ticks = (duration * built.physics_rate_hz as f64).round() as u64;
    let progress = if std::io::stderr().is_terminal() {
        let pb = indicatif::ProgressBar::new(ticks);
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {percent:>3}% simulated {msg} [{elapsed_precise}, eta {eta}]",
            )
            .expect("template"),
        );
        Some(pb)
    } else {
        None
    };
    let names: Vec<String> = built.whiskers.iter().map(|w| w.name.clone()).collect();
    let mut recording = args.plot.as_ref().map(|_| Recording::new(&names));
    while stepper.tick() < ticks {
        if stepper.step() {
            let t = stepper.time();
            for (name, s) in names.iter().zip(stepper.frame()) {
                csv::write_row(&mut w, t, name, s).map_err(io)?;
            }
            if let Some(r) = recording.as_mut() {
                r.push(t, stepper.frame(), stepper.sims(), stepper.scene());
            }
        }
        if let Some(pb) = &progress {
            if stepper.tick() % 2000 == 0 {
                pb.set_position(stepper.tick());
                pb.set_message(format!("{:.3} s", stepper.time()));
            }
        }
    }
    w.flush().map_err(io)?;
    if let Some(pb) = progress {
        pb.finish_and_clear();
    }
    let mut diagnostics = Vec::new();
    for sim in stepper.sims_mut() {
        sim.take_diagnostics(&mut diagnostics);
    }
    for d in &diagnostics {
        eprintln!("warning: t = {:.6} s: {}", d.t, d.error);
    }
    if let (Some(path), Some(rec)) = (&args.plot, recording) {
        plot::draw(path, &rec, stepper.scene()).map_err(Failure::runtime)?;
    }
    eprintln!(
        "wrote {} ({} whiskers, {:.3} s simulated)",
        args.out.display(),
        names.len(),
        stepper.time()
    );
    Ok(())
}
