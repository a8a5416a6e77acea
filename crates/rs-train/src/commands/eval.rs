//! `rs-train eval`: test a checkpoint's agents, under changed physics or a sweep.

use super::shared::checked_state;
use crate::args::EvalArgs;
use crate::checkpoint::Checked;
use crate::checkpoint_eval;
use crate::error::CliError;
use rs_agent::{PopulationOps, RunOn, WithBackend};
use std::path::Path;

/// Run `eval`.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    if args.episodes == 0 {
        return Err(CliError::Usage("--episodes must be at least 1".into()).into());
    }
    let checked = checked_state(&args.path)?;
    // A signal stops the test between steps (exit 128 + its number, nothing written).
    crate::signals::install();
    crate::limits::check_eval(
        "--episodes",
        checked.state.payload.config.agents.len(),
        args.episodes,
    )?;
    let backend = args.backend.unwrap_or(checked.run.backend);
    let sweep = args.perturb.as_ref();
    let opts = checkpoint_eval::EvalOptions {
        episodes: args.episodes,
        seed: args.seed,
        sets: &args.sets,
        sweep,
        json: args.json,
        backend,
    };
    backend.run(Eval {
        path: &args.path,
        checked: &checked,
        opts: &opts,
    })
}

/// [`checkpoint_eval::run`] on the backend a name picks.
struct Eval<'a> {
    path: &'a Path,
    checked: &'a Checked,
    opts: &'a checkpoint_eval::EvalOptions<'a>,
}

impl WithBackend for Eval<'_> {
    type Output = anyhow::Result<()>;

    fn run<B: PopulationOps>(self) -> Self::Output {
        checkpoint_eval::run::<B>(self.path, self.checked, self.opts)
    }
}
