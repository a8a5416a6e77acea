//! `rs-train resume`: continue a run from its latest checkpoint (or start one that was stopped
//! before its first).

use crate::args::ResumeArgs;
use crate::checkpoint;
use crate::config::RunConfig;
use crate::error::CliError;
use crate::run_dir::Output;
use crate::run_dir::train_on;

/// Run `resume`.
pub fn run(args: &ResumeArgs) -> anyhow::Result<()> {
    let resolved = checkpoint::resolve_run(&args.run_dir)?;
    if let checkpoint::Resolved::Checkpoint(run, ckpt) = &resolved
        && checkpoint::is_library(run, ckpt)
    {
        return Err(CliError::usage(format!(
            "{} is a library checkpoint (rs_agent::Trainer::save), not a run of rs-train: \
             `rs-train info` and `rs-train eval` read it; continue its training with \
             rs_agent::Trainer::load",
            ckpt.display()
        ))
        .into());
    }
    let run_dir = match &resolved {
        checkpoint::Resolved::Checkpoint(run, _)
        | checkpoint::Resolved::NotStarted(run)
        | checkpoint::Resolved::Damaged(run, _) => run.clone(),
    };
    let _lock = crate::lock::DirLock::acquire(&run_dir)?;
    crate::files::check_run_files(&run_dir)?;
    // Every value of config.json passes the command line's checks and limits (exit 2).
    let mut config = RunConfig::load(&run_dir)?;
    let state = match &resolved {
        checkpoint::Resolved::Checkpoint(_, ckpt) => {
            let state = checkpoint::read_state(ckpt)?;
            checkpoint::check_belongs(ckpt, &state, &config)?;
            Some((ckpt.clone(), state))
        }
        checkpoint::Resolved::NotStarted(_) => None,
        checkpoint::Resolved::Damaged(run, why) => {
            if !args.restart {
                return Err(CliError::bad_run(run.clone(), why.clone()).into());
            }
            None
        }
    };
    let changed = apply_flags(args, &mut config, state.as_ref().map(|(_, s)| s))?;
    if let Some((ckpt, s)) = &state
        && s.payload.config.backend != config.backend
    {
        let name = crate::checkpoint_eval::backend_name;
        let (was, now) = (name(s.payload.config.backend), name(config.backend));
        crate::errln!(
            "warning: {} was trained on {was}; continuing on {now} continues the run, but not \
             bit for bit with the run left on {was} (the backends' kernels round differently)",
            ckpt.display()
        );
    }
    if changed {
        crate::files::write_atomic(
            &run_dir.join("config.json"),
            &serde_json::to_vec_pretty(&config)?,
        )?;
    }
    crate::signals::install();
    let out = Output {
        quiet: args.quiet,
        json: args.json,
        shared: None,
    };
    match &state {
        Some((ckpt, _)) => train_on(&run_dir, &config, Some(ckpt), out),
        None => {
            if !args.quiet {
                crate::errln!(
                    "{}: {}; starting the run from its config.json",
                    run_dir.display(),
                    if args.restart && matches!(resolved, checkpoint::Resolved::Damaged(..)) {
                        "every checkpoint is damaged (--restart)"
                    } else {
                        "no checkpoint yet"
                    }
                );
            }
            train_on(&run_dir, &config, None, out)
        }
    }
}

/// `--episodes`, `--keep-checkpoints` and `--keep-every` applied to the run's config (checked
/// against what `state` has trained); whether any of them changed it.
fn apply_flags(
    args: &ResumeArgs,
    config: &mut RunConfig,
    state: Option<&checkpoint::CheckpointState>,
) -> anyhow::Result<bool> {
    let mut changed = false;
    if let Some(e) = args.episodes {
        if e == 0 {
            return Err(CliError::Usage("--episodes must be at least 1".into()).into());
        }
        crate::limits::check_episodes("--episodes", e)?;
        if let Some(state) = state {
            // Agents with their own budget keep it; the others must not lose episodes.
            let trained = config
                .agents
                .iter()
                .zip(&state.learner.driver.progress)
                .filter(|(a, _)| a.episodes.is_none())
                .map(|(_, p)| p.episodes_done)
                .max()
                .unwrap_or(0);
            if e < trained {
                return Err(CliError::usage(format!(
                    "--episodes {e} is below what the run has trained ({trained} episodes); a \
                     run can only be extended"
                ))
                .into());
            }
        }
        changed |= config.episodes != e;
        config.episodes = e;
    }
    if let Some(k) = args.keep_checkpoints {
        changed |= config.keep_checkpoints != k;
        config.keep_checkpoints = k;
    }
    if let Some(b) = args.backend {
        changed |= config.backend != b;
        config.backend = b;
    }
    if let Some(k) = args.keep_every {
        if k == 0 {
            return Err(CliError::usage("--keep-every must be at least 1").into());
        }
        changed |= config.keep_every != Some(k);
        config.keep_every = Some(k);
    }
    Ok(changed)
}
