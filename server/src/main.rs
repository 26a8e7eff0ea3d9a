//! `flyknot`: the command line of Flyknot (and, with `serve`, the editor server).
//!
//! Exit codes ([`Exit`]): 0 success (or feasible), 1 infeasible design (`check`) or diverged
//! learning (`learn --simulate`), 2 invalid input (one line per problem on standard error).

mod cli;
mod files;
mod learn;

use std::process::ExitCode;

use clap::Parser;

/// How `flyknot` ends: its exit status.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Exit {
    /// 0: done; for `check`, the design is feasible.
    Success = 0,
    /// 1: `check` found the design infeasible, or `learn --simulate` diverged.
    Infeasible = 1,
    /// 2: invalid input: the lines printed on standard error say what and where.
    InvalidInput = 2,
}

impl From<Exit> for ExitCode {
    fn from(exit: Exit) -> ExitCode {
        ExitCode::from(exit as u8)
    }
}

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    let exit = cli::run(args).unwrap_or_else(|e| {
        for line in format!("{e:#}").lines() {
            eprintln!("{line}");
        }
        Exit::InvalidInput
    });
    exit.into()
}
