//! The command line's typed errors and their exit codes.

use std::path::PathBuf;

/// Errors with a meaning for the exit code: usage errors and unusable inputs exit with 2.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// An invalid flag value or combination.
    #[error("{0}")]
    Usage(String),
    /// A run directory or checkpoint that is missing, truncated, corrupt or mismatched.
    #[error("{}: {reason}", path.display())]
    BadRun {
        /// The file or directory.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// Training was interrupted (Ctrl-C) after writing a checkpoint.
    #[error("interrupted; checkpoint written. Resume with: {resume}")]
    Interrupted {
        /// The command that resumes the run.
        resume: String,
    },
}

impl CliError {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Usage(_) | CliError::BadRun { .. } => 2,
            CliError::Interrupted { .. } => 130,
        }
    }
}
