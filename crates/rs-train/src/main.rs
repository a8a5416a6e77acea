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
    if let Err(err) = rs_train::commands::dispatch(cli) {
        let code = err
            .downcast_ref::<CliError>()
            .map_or(1, CliError::exit_code);
        rs_train::errln!("error: {err:#}");
        std::process::exit(code);
    }
}
