//! The command-line interface: argument definitions and one module per subcommand.

pub mod config;
pub mod load;
pub mod modes;
pub mod plot;
pub mod run;
pub mod simulate;
pub mod status;

use clap::{ArgAction, Parser, Subcommand};

/// Exit status of the program (documented in README.md and `--help`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// Success (also after SIGINT/SIGTERM: the run stops cleanly).
    Ok = 0,
    /// A runtime failure (I/O during a run, a transport that failed, a physics solve that failed).
    Runtime = 1,
    /// Bad input: configuration, arguments or an input file.
    BadInput = 2,
}

/// A failure with the exit status it maps to.
#[derive(Debug)]
pub struct Failure {
    /// Exit status.
    pub exit: Exit,
    /// What happened.
    pub error: anyhow::Error,
}

impl Failure {
    /// Bad input (exit 2).
    pub fn bad_input(error: impl Into<anyhow::Error>) -> Self {
        Self {
            exit: Exit::BadInput,
            error: error.into(),
        }
    }
    /// Runtime failure (exit 1).
    pub fn runtime(error: impl Into<anyhow::Error>) -> Self {
        Self {
            exit: Exit::Runtime,
            error: error.into(),
        }
    }
}

const AFTER_HELP: &str = "\
Exit status: 0 success (also when stopped by SIGINT/SIGTERM); 1 runtime failure (also a
second SIGINT/SIGTERM, which ends a stop that hangs at once); 2 bad input (configuration,
arguments, files); 101 a bug in the physics (a panic; the outlets drain and close first).
Units are SI at every interface (κ in 1/m, time in s); see README.md.
Logs: -v (info), -vv (debug), -vvv (trace), or RUST_LOG; -q for errors only.";

/// Real-time emulator of a rat whisker tactile sensor (Boubenec, Shulz & Debrégeas 2012).
#[derive(Debug, Parser)]
#[command(name = "whisker-emu", version, about, long_about = None, after_help = AFTER_HELP)]
pub struct Cli {
    /// More log output (repeat for more).
    #[arg(short, long, action = ArgAction::Count, global = true)]
    pub verbose: u8,
    /// Errors only.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scenario in real time with its outlets (without CONFIG: the embedded default).
    Run(run::RunArgs),
    /// Run a scenario offline, as fast as possible, into a CSV file (and a plot).
    Simulate(simulate::SimulateArgs),
    /// Eigenmodes of a whisker for one tip condition: eigenvalues κ_i, ω_i = κ_i/k, f_i.
    Modes(modes::ModesArgs),
    /// Check a configuration, or explain its keys.
    #[command(subcommand)]
    Config(config::ConfigCommand),
}

/// A flag that SIGINT and SIGTERM set, installed before any slow start-up work so that a stop
/// requested early is not lost (the default action would kill the process mid-write). A
/// second signal while the first is being handled (outlets draining, a slow start-up) ends
/// the process at once with exit status 1.
pub fn stop_on_signals() -> Result<std::sync::Arc<std::sync::atomic::AtomicBool>, Failure> {
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // Registered first, so that it sees the flag as the previous signal left it.
        signal_hook::flag::register_conditional_shutdown(sig, 1, stop.clone())
            .and_then(|_| signal_hook::flag::register(sig, stop.clone()))
            .map_err(|e| {
                Failure::runtime(anyhow::anyhow!(
                    "installing the handler of signal {sig}: {e}"
                ))
            })?;
    }
    Ok(stop)
}

/// Reports a failure of the quasi-static model that whisker `name` met (its samples carry the
/// `solve_failed` flag).
pub fn warn_diagnostic(name: &str, d: &whisker_emu::model::simulation::Diagnostic) {
    eprintln!(
        "warning: {name}, t = {:.6} s: {} (flagged solve_failed)",
        d.t, d.error
    );
}

/// Sets up `tracing` on stderr: `RUST_LOG` if set, else warn (-q: error, -v: info, -vv: debug).
pub fn init_logs(verbose: u8, quiet: bool) {
    let default = match (quiet, verbose) {
        (true, _) => "error",
        (_, 0) => "warn",
        (_, 1) => "info",
        (_, 2) => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> Result<(), Failure> {
    init_logs(cli.verbose, cli.quiet);
    match cli.command {
        Command::Run(args) => run::run(&args),
        Command::Simulate(args) => simulate::run(&args),
        Command::Modes(args) => modes::run(&args),
        Command::Config(c) => config::run(&c),
    }
}
