//! What `report` is asked to do.

use std::path::PathBuf;

/// What `report` is asked to do.
#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// The experiment directories (one, or every shard).
    pub dirs: Vec<PathBuf>,
    /// Where the report goes.
    pub out: PathBuf,
    /// The published code's runs, if given.
    pub published: Option<PathBuf>,
    /// No progress output.
    pub quiet: bool,
}
