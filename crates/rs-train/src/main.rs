//! `rs-train`: train, evaluate, resume and inspect exptd runs. See `rs-train --help`.

use rs_train::CliError;
use rs_train::args::Cli;

// A training step allocates and frees many tensor buffers of the same few sizes; mimalloc
// reuses them where the system allocator kept returning pages to the kernel and faulting
// them back in.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let cli = Cli::parse_args();
    let result = rs_train::commands::dispatch(cli);
    if let Err(err) = &result {
        rs_train::errln!("error: {err:#}");
    }
    if let Some(e) = rs_train::output::stdout_error() {
        rs_train::errln!("error: writing standard output: {e}");
        if result.is_ok() {
            std::process::exit(1);
        }
    }
    if let Err(err) = result {
        let code = err
            .downcast_ref::<CliError>()
            .map_or(1, CliError::exit_code);
        std::process::exit(code);
    }
}
