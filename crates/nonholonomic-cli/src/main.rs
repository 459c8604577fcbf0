//! `nonholonomic`: command-line front end of the nonholonomic toolkit.
//!
//! Exit codes: 0 success (a plan converged), 1 ran but did not converge (the
//! best result is still printed), 2 bad input or internal error.

mod args;
mod commands;
mod control;
mod input;
mod output;
mod plot;

use std::process::ExitCode;

use clap::Parser;

/// Outcome of a command that ran.
pub enum Outcome {
    /// Success.
    Success,
    /// Ran but did not reach its goal.
    NotConverged,
}

fn main() -> ExitCode {
    let cli = args::Cli::parse();
    match commands::run(cli) {
        Ok(Outcome::Success) => ExitCode::SUCCESS,
        Ok(Outcome::NotConverged) => ExitCode::from(1),
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
