//! `rs-train`: train, evaluate, resume and inspect exptd runs. See `rs-train --help`.

use clap::Parser;
use rs_train::CliError;
use rs_train::cli::Cli;

fn main() {
    let cli = Cli::parse();
    if let Err(err) = rs_train::cli::dispatch(cli) {
        let code = err
            .downcast_ref::<CliError>()
            .map_or(1, CliError::exit_code);
        eprintln!("error: {err:#}");
        std::process::exit(code);
    }
}
