//! The `pearl` command line. One module per command; see `pearl_host::cli` to add one.

use std::process::ExitCode;

use clap::Parser;

use pearl_host::cli::{Cli, Command};
use pearl_host::error::HostError;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result: Result<(), HostError> = match &cli.command {
        Command::Train(args) => pearl_host::train::run(args).map(drop),
        Command::Plot(args) => pearl_host::plot::run(args).map(drop),
        Command::Summary(args) => pearl_host::summary::run(args).map(drop),
        Command::Replay(args) => pearl_host::replay::run(args),
        Command::Bench(args) => pearl_host::bench::run(args).map(drop),
        Command::Export(args) => pearl_host::export::run(args),
        Command::Rollout(args) => pearl_host::rollout::run(args),
        Command::Resume(args) => pearl_host::resume::run(args),
        Command::Report(args) => pearl_host::report::run(args).map(drop),
        Command::Compact(args) => pearl_host::compact::run(args).map(drop),
        Command::Map(args) => pearl_host::map::run(args).map(drop),
        Command::Tree(args) => pearl_host::tree_dot::run(args).map(drop),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
