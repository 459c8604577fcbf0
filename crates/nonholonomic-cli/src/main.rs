//! `nonholonomic`: command-line front end of the nonholonomic toolkit.
//!
//! Exit codes: 0 success (a plan converged), 1 ran but did not converge (the
//! best result is still printed), 2 bad input or internal error.

mod args;
mod commands;
mod control;
mod input;
mod interrupt;
mod output;
mod progress;
mod stdout;

use std::process::ExitCode;

/// mimalloc instead of the system allocator: the planners allocate many
/// short-lived vectors and matrices per iterate (flows at sample times,
/// constraint rows), and glibc's malloc/free were 17 % of a constrained T02
/// plan's instructions. Measured by `bench/constraints-instructions.sh`
/// (millions of instructions per minimum-energy plan, glibc → mimalloc):
/// T02 free 3.24 → 3.10, with 3 bounds 19.74 → 17.18; the unicycle around a
/// disc 4.57 → 4.42 and 37.61 → 33.97; the doorway 4.97 → 4.81 and
/// 50.92 → 45.77.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use clap::{CommandFactory, FromArgMatches};

/// Outcome of a command that ran.
pub enum Outcome {
    /// Success.
    Success,
    /// Ran but did not reach its goal.
    NotConverged,
}

/// Piping into a program that stops reading (`| head`) closes stdout; Rust
/// ignores SIGPIPE, so `println!` would panic. Exit quietly instead, as
/// command-line tools do (without `unsafe`, which the workspace forbids, the
/// signal disposition cannot be reset; the panic hook is the safe route).
fn quiet_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.contains("Broken pipe") {
            std::process::exit(0);
        }
        default(info);
    }));
}

/// Whether an error is the outcome of a run rather than bad input: the
/// integration of a valid request failed (a motion that blows up, a step
/// budget spent). One rule for every command: 0 = done, 1 = ran but did not
/// get there, 2 = the input is wrong.
fn ran_but_failed(e: &anyhow::Error) -> bool {
    use nonholonomic_models::api::ApiError;
    e.chain().any(|c| {
        matches!(
            c.downcast_ref::<ApiError>(),
            Some(ApiError::Core(nonholonomic::Error::Integration { .. }))
        ) || matches!(
            c.downcast_ref::<nonholonomic::Error>(),
            Some(nonholonomic::Error::Integration { .. })
        )
    })
}

/// The command line, with a negative number read as a value (and then
/// rejected by that option's own check, e.g. "--harmonics -1: must be at
/// least 1") rather than as an unknown flag.
fn parse_args() -> args::Cli {
    let cmd = args::Cli::command().mut_subcommands(|c| c.allow_negative_numbers(true));
    let parsed = cmd
        .try_get_matches()
        .and_then(|mut m| args::Cli::from_arg_matches_mut(&mut m));
    parsed.unwrap_or_else(|e| e.exit())
}

fn main() -> ExitCode {
    quiet_broken_pipe();
    interrupt::install();
    let cli = parse_args();
    match commands::run(cli) {
        Ok(Outcome::Success) => ExitCode::SUCCESS,
        Ok(Outcome::NotConverged) => ExitCode::from(1),
        Err(e) if ran_but_failed(&e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
