//! The command-line interface: argument definitions and one module per subcommand.

pub mod modes;
pub mod plot;
pub mod simulate;

use clap::{Parser, Subcommand};

/// Exit status of the program (documented in README.md and `--help`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// Success.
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
Exit status: 0 success; 1 runtime failure; 2 bad input (configuration, arguments, files).
Units are SI at every interface (κ in 1/m, time in s); see README.md.";

/// Real-time emulator of a rat whisker tactile sensor (Boubenec, Shulz & Debrégeas 2012).
#[derive(Debug, Parser)]
#[command(name = "whisker-emu", version, about, long_about = None, after_help = AFTER_HELP)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Eigenmodes of a whisker for one tip condition: eigenvalues κ_i, ω_i = κ_i/k, f_i.
    Modes(modes::ModesArgs),
    /// Run a scenario offline, as fast as possible, into a CSV file (and a plot).
    Simulate(simulate::SimulateArgs),
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> Result<(), Failure> {
    match cli.command {
        Command::Modes(args) => modes::run(&args),
        Command::Simulate(args) => simulate::run(&args),
    }
}
