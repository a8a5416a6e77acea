//! What the commands share: a checkpoint checked against its run.

use crate::checkpoint;
use crate::config::RunConfig;
use std::path::Path;

/// A checkpoint's state, checked against its run's `config.json` when the run has one.
pub fn checked_state(path: &Path) -> anyhow::Result<checkpoint::Checked> {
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
