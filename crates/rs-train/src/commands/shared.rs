//! What the commands share: training a run on its backend (through
//! [`BackendKind::run`](rs_agent::BackendKind::run)), a checkpoint checked against its run, the command line as
//! typed.

use crate::checkpoint;
use crate::config::RunConfig;
use crate::run_dir::Output;
use burn::backend::Autodiff;
use rs_agent::{PopulationOps, WithBackend};
use std::path::Path;

/// A word quoted for a POSIX shell where it needs it (`my runs/run 1` → `'my runs/run 1'`).
pub(crate) fn shell_quote(a: &str) -> String {
    if !a.is_empty()
        && a.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_./=:,+@%".contains(&b))
    {
        a.to_string()
    } else {
        format!("'{}'", a.replace('\'', r"'\''"))
    }
}

/// The command line as typed, quoted for a POSIX shell: what re-runs an interrupted experiment.
pub(crate) fn command_line() -> String {
    std::env::args()
        .map(|a| shell_quote(&a))
        .collect::<Vec<_>>()
        .join(" ")
}

/// `words` followed by `path`, each quoted for a POSIX shell: a command to paste.
pub fn quoted_command(words: &[&str], path: &Path) -> String {
    words
        .iter()
        .map(|w| shell_quote(w))
        .chain([shell_quote(&path.to_string_lossy())])
        .collect::<Vec<_>>()
        .join(" ")
}

/// Train `config` in `run_dir` on its backend, afresh or from the checkpoint `resume`.
pub(crate) fn train_on(
    run_dir: &Path,
    config: &RunConfig,
    resume: Option<&Path>,
    out: Output,
) -> anyhow::Result<()> {
    config.backend.run(Train {
        run_dir,
        config,
        resume,
        out,
    })?;
    Ok(())
}

/// [`crate::run_dir::train`] on the backend a name picks, with autodiff.
struct Train<'a> {
    run_dir: &'a Path,
    config: &'a RunConfig,
    resume: Option<&'a Path>,
    out: Output,
}

impl WithBackend for Train<'_> {
    type Output = anyhow::Result<()>;

    fn run<B: PopulationOps>(self) -> Self::Output {
        crate::run_dir::train::<Autodiff<B>>(self.run_dir, self.config, self.resume, self.out)?;
        Ok(())
    }
}

/// A checkpoint's state, checked against its run's `config.json` when the run has one.
pub(crate) fn checked_state(path: &Path) -> anyhow::Result<checkpoint::Checked> {
    let (run_dir, ckpt) = checkpoint::resolve(path)?;
    let state = checkpoint::read_state(&ckpt)?;
    let run = if checkpoint::is_library(&run_dir, &ckpt) {
        state.payload.config.clone()
    } else {
        RunConfig::load(&run_dir)?
    };
    checkpoint::check_belongs(&ckpt, &state, &run)?;
    Ok(checkpoint::Checked {
        run_dir,
        ckpt,
        state,
        run,
    })
}
