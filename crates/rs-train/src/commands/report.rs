//! `rs-train report`: merge an experiment's shards and write the report.

use crate::args::ReportArgs;

/// Run `report`.
pub fn run(args: ReportArgs) -> anyhow::Result<()> {
    // The report's files are written only at the end, each atomically.
    crate::report::run(&crate::report::ReportOptions {
        out: args
            .out
            .clone()
            .unwrap_or_else(|| args.dirs[0].join("report")),
        dirs: args.dirs,
        published: args.published,
        quiet: args.quiet,
        resampler_seed: args.resampler_seed,
        blocks: args.blocks,
    })
}
