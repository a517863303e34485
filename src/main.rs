//! The `whisker-emu` binary: parses the command line and maps failures to exit codes.

mod cli;

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = match cli::Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // clap prints help/version to stdout (exit 0) and usage errors to stderr (exit 2).
            let _ = e.print();
            return std::process::ExitCode::from(if e.use_stderr() {
                cli::Exit::BadInput
            } else {
                cli::Exit::Ok
            } as u8);
        }
    };
    match cli::run(cli) {
        Ok(()) => std::process::ExitCode::from(cli::Exit::Ok as u8),
        Err(f) => {
            eprintln!("error: {:#}", f.error);
            std::process::ExitCode::from(f.exit as u8)
        }
    }
}
