//! `flyknot`: the command line of Flyknot (and, with `serve`, the editor server).
//!
//! Exit codes: 0 success (or feasible), 1 infeasible design (`check`), 2 invalid input.

mod cli;
mod learn;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(code) => code,
        Err(e) => {
            for line in e.lines() {
                eprintln!("{line}");
            }
            ExitCode::from(2)
        }
    }
}
