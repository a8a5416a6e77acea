//! `rs-train report`: merge an experiment's shards and write the report.

use crate::args::ReportArgs;

/// Run `report`.
pub fn run(args: ReportArgs) -> anyhow::Result<()> {
    // A signal stops the perturbation tests between steps (exit 128 + its number); the
    // report's files are written only at the end, each atomically.
    crate::signals::install();
    crate::report::run(&crate::report::ReportOptions {
        out: args
            .out
            .clone()
            .unwrap_or_else(|| args.dirs[0].join("report")),
        dirs: args.dirs,
        perturb_episodes: args.perturb_episodes,
        published: args.published,
        quiet: args.quiet,
    })
}
