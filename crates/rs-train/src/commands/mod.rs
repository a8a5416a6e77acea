//! One module per command; [`dispatch`] runs a parsed command line. What they share is in
//! [`shared`].

mod eval;
mod experiment;
mod info;
mod report;
mod resume;
pub mod shared;
pub mod train;

use crate::args::{Cli, Command};

/// Run a parsed command line.
pub fn dispatch(cli: Cli) -> anyhow::Result<()> {
    crate::logger::init(cli.verbose);
    match cli.command {
        None => train::run(&cli.train),
        Some(Command::Train(args)) => train::run(&args),
        Some(Command::Eval(args)) => eval::run(&args),
        Some(Command::Resume(args)) => resume::run(&args),
        Some(Command::Info(args)) => info::run(&args),
        Some(Command::Experiment(args)) => experiment::run(&args),
        Some(Command::Report(args)) => report::run(args),
    }
}
