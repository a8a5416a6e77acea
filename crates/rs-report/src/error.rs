//! The command line's typed errors and their exit codes.

use crate::signals::StopSignal;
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
    /// Another process is writing to the same run or experiment directory.
    #[error("{} is in use by another rs-train (pid {pid}); wait for it to finish or stop it", path.display())]
    Busy {
        /// The directory.
        path: PathBuf,
        /// The process that holds it, as it wrote in the lock file.
        pid: String,
    },
    /// Training was stopped by a signal after writing a checkpoint.
    #[error("stopped by {}; checkpoint written. Continue with: {resume}", signal.name())]
    Interrupted {
        /// The signal.
        signal: StopSignal,
        /// The command that continues the run.
        resume: String,
    },
    /// A test (the final test, `eval`, the perturbation tests) was stopped by a signal before
    /// it finished; nothing of it was written.
    #[error("stopped by {} during {during}; nothing of it was written{}", signal.name(), resume.as_ref().map_or_else(String::new, |r| format!(". Continue with: {r}")))]
    Stopped {
        /// The signal.
        signal: StopSignal,
        /// What was running.
        during: String,
        /// The command that continues, where there is one.
        resume: Option<String>,
    },
    /// An agent's loss became non-finite: it diverged, and its population stopped.
    #[error("{message}")]
    Diverged {
        /// The agent's index in its population.
        agent: usize,
        /// What diverged, where, and the likely cause.
        message: String,
    },
}

impl CliError {
    /// A test stopped by the signal received (see [`CliError::Stopped`]).
    pub fn stopped(during: impl Into<String>) -> Self {
        CliError::Stopped {
            signal: crate::signals::received().unwrap_or(StopSignal::Interrupt),
            during: during.into(),
            resume: None,
        }
    }

    /// The process exit code for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Usage(_) | CliError::BadRun { .. } | CliError::Busy { .. } => 2,
            CliError::Interrupted { signal, .. } | CliError::Stopped { signal, .. } => {
                signal.exit_code()
            }
            CliError::Diverged { .. } => 1,
        }
    }

    /// A usage error from anything printable.
    pub fn usage(message: impl Into<String>) -> Self {
        CliError::Usage(message.into())
    }

    /// A bad-run error for `path`.
    pub fn bad_run(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        CliError::BadRun {
            path: path.into(),
            reason: reason.into(),
        }
    }
}
