//! What `report` is asked to do.

use std::path::PathBuf;

/// What `report` is asked to do.
#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// The experiment directories (one, or every shard).
    pub dirs: Vec<PathBuf>,
    /// Where the report goes.
    pub out: PathBuf,
    /// The published code's runs (JSON lines, one file per machine or sweep; none: no
    /// comparison).
    pub published: Vec<PathBuf>,
    /// No progress output.
    pub quiet: bool,
    /// Mixed into every claim's resampling seed (0: the report's own). Another value draws
    /// other sign vectors and bootstrap resamples: the verdicts must not change.
    pub resampler_seed: u64,
    /// Files whose generated blocks (between `<!-- BEGIN GENERATED name … -->` and
    /// `<!-- END GENERATED name -->`) are rewritten from the report once it is in place.
    pub blocks: Vec<PathBuf>,
}
