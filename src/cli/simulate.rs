//! `whisker-emu simulate`: runs a scenario as fast as possible and writes every published frame
//! to CSV, optionally with a plot.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::anyhow;
use clap::Args;

use super::load::{load, stepper_of};
use super::plot::{self, Recording};
use super::Failure;
use whisker_emu::engine::frame::Frame;
use whisker_emu::outlets::csv::CsvOutlet;
use whisker_emu::outlets::{Outlet, RunInfo};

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
    /// Override one key, e.g. --set simulation.modes=16 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

/// Longest duration `simulate` accepts [s].
const MAX_SIMULATE_S: f64 = 1e6;

/// Runs `simulate`.
pub fn run(args: &SimulateArgs) -> Result<(), Failure> {
    let stop = super::stop_on_signals()?;
    let l = load(Some(&args.config), &args.sets)?;
    let built = &l.built;
    let (duration, source) = match (args.duration, built.duration_s) {
        (Some(d), _) => (d, "--duration".to_string()),
        (None, Some(d)) => (d, format!("simulation.duration_s in {}", l.origin.name)),
        (None, None) => {
            return Err(Failure::bad_input(anyhow!(
                "no duration: pass --duration S or set simulation.duration_s in {}",
                l.origin.name
            )))
        }
    };
    if !(duration.is_finite() && duration > 0.0 && duration <= MAX_SIMULATE_S) {
        return Err(Failure::bad_input(anyhow!(
            "{source} = {duration}: `simulate` takes a positive number of seconds, at most \
             {MAX_SIMULATE_S:e} (its CSV has a row per whisker per frame)"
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
    let mut stepper = stepper_of(built)?;
    let names: Vec<String> = built.whiskers.iter().map(|w| w.name.clone()).collect();
    let info = RunInfo {
        whiskers: names.clone(),
        physics_rate_hz: built.physics_rate_hz,
        publish_rate_hz: built.physics_rate_hz / built.publish_every,
        config_toml: l.toml.clone(),
    };
    // Offline: the CSV is written on this thread, frame by frame (nothing is dropped).
    let mut csv = CsvOutlet::create(&args.out, &info).map_err(Failure::bad_input)?;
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
    let mut recording = args.plot.as_ref().map(|_| Recording::new(&names));
    let mut frame = Frame::with_capacity(names.len());
    let dt_ns = 1e9 / built.physics_rate_hz as f64;
    while stepper.tick() < ticks {
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            // Ctrl-C/SIGTERM: the CSV so far is finished and kept, exit 0.
            eprintln!("stopped at t = {:.6} s", stepper.time());
            break;
        }
        let n = (ticks - stepper.tick()).min(stepper.ticks_to_publish());
        if stepper.advance(n) {
            frame.tick = stepper.tick();
            frame.sim_time_ns = (stepper.tick() as f64 * dt_ns) as u64;
            frame.samples.clear();
            frame.samples.extend_from_slice(stepper.frame());
            csv.frame(&frame).map_err(Failure::runtime)?;
            if let Some(r) = recording.as_mut() {
                r.push(stepper.time(), &stepper);
            }
        }
        if let Some(pb) = &progress {
            if stepper.tick() % 2000 == 0 {
                pb.set_position(stepper.tick());
                pb.set_message(format!("{:.3} s", stepper.time()));
            }
        }
    }
    csv.finish().map_err(Failure::runtime)?;
    if let Some(pb) = progress {
        pb.finish_and_clear();
    }
    let mut diagnostics = Vec::new();
    for sim in stepper.sims_mut() {
        sim.take_diagnostics(&mut diagnostics);
        for d in diagnostics.drain(..) {
            super::warn_diagnostic(&sim.setup().name, &d);
        }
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
