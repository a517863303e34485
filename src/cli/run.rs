//! `whisker-emu run`: the emulator in real time with its outlets, until the configured
//! duration or SIGINT/SIGTERM (then every outlet drains and closes, exit 0).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::anyhow;
use clap::Args;

use super::load::{load, stepper_of};
use super::{status, Failure};
use whisker_emu::config::{ClockKind, RealtimeWait};
use whisker_emu::engine::run::{Engine, RunReport, DEFAULT_QUEUE_DEPTH};
use whisker_emu::outlets::csv::CsvOutlet;
use whisker_emu::outlets::RunInfo;
use whisker_emu::scenario::check_duration;

/// Arguments of `run`.
#[derive(Debug, Args)]
#[command(after_help = "\
Without CONFIG the embedded default runs: the right rat array (27 whiskers, Belli et al. 2018)
whisking at 8 Hz against a vertical pole and a wall, until stopped. It prints what it publishes
and where it records, then a status line (on a terminal). Ctrl-C or SIGTERM stops it cleanly:
outlets drain and close, exit status 0 (a second one ends it at once, exit status 1). Examples:
  whisker-emu run
  whisker-emu run config/pole.toml --set simulation.clock=\"fast\" --duration 2
  whisker-emu run --set outlets.csv.enabled=true --set outlets.csv.path=\"out/run.csv\"")]
pub struct RunArgs {
    /// Scenario file (TOML); default: the embedded default scenario.
    pub config: Option<PathBuf>,
    /// Override one key, e.g. --set simulation.modes=16 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Stop after this much simulated time [s] (overrides simulation.duration_s).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
}

/// `{start_time}` → UTC start time as `YYYYmmddTHHMMSSZ`.
pub fn expand_start_time(template: &str) -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    let stamp = format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    );
    template.replace("{start_time}", &stamp)
}

/// Runs `run`.
pub fn run(args: &RunArgs) -> Result<(), Failure> {
    let t_start = Instant::now();
    let stop = super::stop_on_signals()?;
    let l = load(args.config.as_deref(), &args.sets)?;
    let b = &l.built;
    if b.clock == ClockKind::Lockstep {
        // Nothing could ever send a step: the run would wait forever.
        return Err(Failure::bad_input(anyhow!(
            "{}: simulation.clock = \"lockstep\" advances only on step commands, and this build \
             has no command transport yet (iceoryx2/ROS 2 commands come with those outlets); \
             use \"realtime\" or \"fast\" (e.g. --set simulation.clock=\"fast\")",
            l.origin.name
        )));
    }
    let duration = match args.duration {
        Some(d) => {
            Some(check_duration(d).map_err(|m| Failure::bad_input(anyhow!("--duration {m}")))?)
        }
        None => b.duration_s,
    };
    let stepper = stepper_of(b)?;
    let lanes = stepper.lanes();
    let mut engine = Engine::new(stepper, b.clock, duration)
        .with_stop_flag(stop)
        .with_realtime_wait(b.realtime_wait);
    let info = RunInfo {
        whiskers: b.whiskers.iter().map(|w| w.name.clone()).collect(),
        physics_rate_hz: b.physics_rate_hz,
        publish_rate_hz: b.physics_rate_hz / b.publish_every,
        config_toml: l.toml.clone(),
    };
    let outlets = &l.scenario.outlets;
    if outlets.csv.enabled {
        let template = outlets
            .csv
            .path
            .as_ref()
            .map_or("whisker-emu-{start_time}.csv".to_string(), |p| {
                p.display().to_string()
            });
        let path = PathBuf::from(expand_start_time(&template));
        let csv = CsvOutlet::create(&path, &info).map_err(Failure::bad_input)?;
        engine
            .add_outlet(Box::new(csv), DEFAULT_QUEUE_DEPTH)
            .map_err(|e| Failure::runtime(anyhow!("starting the CSV outlet's thread: {e}")))?;
    }
    let mut unavailable = Vec::new();
    if outlets.iceoryx2.enabled {
        unavailable.push("outlets.iceoryx2");
    }
    if outlets.ros2.enabled {
        unavailable.push("outlets.ros2");
    }
    if l.scenario.record.enabled {
        unavailable.push("record (MCAP)");
    }
    eprintln!(
        "whisker-emu {}: {} — {} whiskers, {} obstacles, physics {} Hz on {} thread(s), publish {} Hz, clock {:?}, {}",
        env!("CARGO_PKG_VERSION"),
        l.origin.name,
        b.whiskers.len(),
        b.scene.obstacles.len(),
        b.physics_rate_hz,
        lanes,
        info.publish_rate_hz,
        b.clock,
        duration.map_or("until stopped (Ctrl-C)".to_string(), |d| format!("for {d} s")),
    );
    if b.clock == ClockKind::Realtime && b.realtime_wait == RealtimeWait::Spin {
        eprintln!(
            "  pacing: spinning up to each deadline (simulation.realtime_wait = \"spin\"): one CPU stays busy"
        );
    }
    for d in engine.outlet_descriptions() {
        eprintln!("  publishing: {d}");
    }
    if engine.outlet_descriptions().is_empty() {
        eprintln!("  publishing: nothing (enable an outlet, e.g. --set outlets.csv.enabled=true)");
    }
    for u in &unavailable {
        eprintln!("  {u}: enabled in the configuration but not available in this build; skipped");
    }
    tracing::info!(
        "start-up took {:.1} ms (mode tables, threads, outlets)",
        t_start.elapsed().as_secs_f64() * 1e3
    );
    let done = Arc::new(AtomicBool::new(false));
    let status = std::io::stderr()
        .is_terminal()
        .then(|| status::spawn(engine.live(), b.physics_rate_hz, done.clone()))
        .flatten();
    let report = engine.run();
    done.store(true, Ordering::Relaxed);
    if let Some(h) = status {
        let _ = h.join();
    }
    summarize(&report)
}

/// Diagnostics the summary lists one by one.
const MAX_DIAGNOSTICS_SHOWN: usize = 20;

/// Prints the run's summary; an outlet failure is a runtime failure.
fn summarize(r: &RunReport) -> Result<(), Failure> {
    eprintln!(
        "{}: {} ticks, {} frames, {:.3} s simulated in {:.3} s{}",
        if r.stopped { "stopped" } else { "done" },
        r.ticks,
        r.frames,
        r.sim_time_s,
        r.wall_s,
        match &r.lateness {
            Some(h) if h.count() > 0 => format!(
                "; lateness p50 {} µs, p99 {} µs, max {} µs, overruns {}{}",
                h.quantile_ns(0.5) / 1000,
                h.quantile_ns(0.99) / 1000,
                h.max_ns() / 1000,
                r.overruns,
                match r.spin_margin {
                    Some(m) => format!("; spin margin {} µs", m.as_micros()),
                    None => String::new(),
                }
            ),
            _ => String::new(),
        }
    );
    let [acc, inv, flood, applied, refused] = r.commands;
    if acc + inv + flood > 0 {
        eprintln!(
            "commands: {applied} applied, {refused} refused at their tick, {inv} invalid, {flood} dropped (queue full)"
        );
    }
    for (name, d) in r.diagnostics.iter().take(MAX_DIAGNOSTICS_SHOWN) {
        super::warn_diagnostic(name, d);
    }
    if r.diagnostics.len() > MAX_DIAGNOSTICS_SHOWN {
        eprintln!(
            "warning: … and {} more (the first 16 per whisker are kept; the flags mark every one)",
            r.diagnostics.len() - MAX_DIAGNOSTICS_SHOWN
        );
    }
    let mut failed = None;
    for (i, (o, dropped)) in r.outlets.iter().enumerate() {
        let lost = r.commands_lost.get(i).copied().unwrap_or(0);
        eprintln!(
            "  {}: {} frames written, {} dropped{}{}",
            o.name,
            o.frames,
            dropped,
            if lost > 0 {
                format!(", {lost} commands not recorded (its queue stayed full)")
            } else {
                String::new()
            },
            o.error
                .as_ref()
                .map_or(String::new(), |e| format!(", failed: {e}"))
        );
        if let Some(e) = &o.error {
            failed.get_or_insert_with(|| e.to_string());
        }
    }
    match failed {
        Some(e) => Err(Failure::runtime(anyhow!("an outlet failed: {e}"))),
        None => Ok(()),
    }
}
