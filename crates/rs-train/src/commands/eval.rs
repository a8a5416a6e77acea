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
    if let Some(out) = &args.render {
        let agents =
            crate::render::agents(&checked.state.payload.config, args.render_agents.as_deref())?;
        return backend.run(Render {
            out,
            checked: &checked,
            agents: &agents,
            episodes: args.render_episodes,
            seed: args.seed.unwrap_or(checked.run.eval_seed),
        });
    }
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

/// `eval --render`: the GIF of a few episodes, on the backend a name picks.
struct Render<'a> {
    out: &'a Path,
    checked: &'a Checked,
    agents: &'a [usize],
    episodes: usize,
    seed: u64,
}

impl WithBackend for Render<'_> {
    type Output = anyhow::Result<()>;

    fn run<B: PopulationOps>(self) -> Self::Output {
        let device = B::Device::default();
        let Checked { ckpt, state, .. } = self.checked;
        let actor = crate::checkpoint::load_actor::<B>(ckpt, state, &device)?;
        let config = &state.payload.config;
        let frames = crate::render::write_gif(
            self.out,
            config,
            &actor,
            self.agents,
            self.episodes,
            self.seed,
        )?;
        let betas: Vec<String> = self
            .agents
            .iter()
            .map(|&k| format!("agent {k} (beta {})", config.agents[k].beta))
            .collect();
        crate::outln!(
            "wrote {} ({frames} frames: {}, left to right)",
            self.out.display(),
            betas.join(", ")
        );
        Ok(())
    }
}
