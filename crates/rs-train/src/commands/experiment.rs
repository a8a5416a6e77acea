//! `rs-train experiment`: the flags checked and made a plan, then its stages run
//! ([`crate::experiment::stages`]).

use crate::args::ExperimentArgs;
use crate::error::CliError;
use crate::experiment::ExperimentOptions;
use crate::experiment::stages::{run_stage, run_truth, truth_tasks};
use clap::ValueEnum;

/// The engine's options, from the flags: the one place they are read for it.
fn options(args: &ExperimentArgs) -> ExperimentOptions {
    ExperimentOptions {
        out: args.out.clone(),
        shard: args.shard,
        backend: args.backend,
        episodes: args.episodes,
        eval_episodes: args.eval_episodes,
        perturb_episodes: args.perturb_episodes,
        workers: args.workers,
        quiet: args.quiet,
    }
}

/// Run `experiment`.
pub fn run(args: &ExperimentArgs) -> anyhow::Result<()> {
    use crate::experiment::{Preset, Stage};
    let presets: Vec<Preset> = if args.preset == "all" {
        Preset::ALL.to_vec()
    } else {
        vec![Preset::from_str(&args.preset, true).map_err(|_| {
            CliError::Usage(format!(
                "unknown preset '{}': fig1, fig2, fig3, fig4, ablation, truth or all",
                args.preset
            ))
        })?]
    };
    check_args(args, &presets)?;
    let plan = plan_of(args, presets);
    let opts = options(args);
    if let Some(spec) = &args.worker_population {
        return run_worker(&opts, spec);
    }
    if let Some(t) = args.worker_truth {
        return crate::experiment::stages::run_truth_worker(&opts, &plan, t);
    }
    // The preset's kept tasks: a real directory inside the experiment, or none.
    crate::files::check_run_subdir(&args.out.join(crate::experiment::stages::TRUTH_TASKS_DIR))?;
    let stage = args.stage;
    if stage != Some(Stage::Eval) && !args.tuned.is_empty() {
        return Err(CliError::usage("--tuned is for --stage eval").into());
    }
    if args.shard.is_some() && stage.is_none() {
        return Err(CliError::usage(
            "a sharded experiment runs its stages one after the other: --stage tune on every \
             shard, then --stage eval --tuned <every shard's directory>",
        )
        .into());
    }
    let start = std::time::Instant::now();
    let mut agents = 0;
    if stage != Some(Stage::Eval) {
        // The truth preset trains with the tuning stage (it needs no tuned rate), on the
        // threads the tuning populations leave idle: unsharded, or with the first shard.
        let truth = truth_tasks(&opts, &plan);
        agents += run_stage(
            &opts,
            &plan,
            Stage::Tune,
            plan.training_jobs(),
            Vec::new(),
            truth,
        )?;
    }
    if stage != Some(Stage::Tune) {
        let tuned = if args.tuned.is_empty() {
            vec![args.out.clone()]
        } else {
            args.tuned.clone()
        };
        let chosen = crate::experiment::rates::choose_rates(&tuned, &plan)?;
        let jobs = plan.eval_jobs(&chosen).map_err(CliError::Usage)?;
        agents += run_stage(&opts, &plan, Stage::Eval, jobs, chosen, None)?;
        // A directory whose tuning stage ran without the truth preset gets it now.
        agents += run_truth(&opts, &plan)?;
    }
    if !args.quiet {
        crate::outln!(
            "experiment: {agents} agents, {:.1} s; `rs-train report {}` next",
            start.elapsed().as_secs_f64(),
            args.out.display()
        );
    }
    Ok(())
}

/// `--worker-population STAGE:DIR`: that one population of the stage, in this process.
fn run_worker(opts: &ExperimentOptions, spec: &str) -> anyhow::Result<()> {
    use crate::experiment::Stage;
    let stage = spec
        .split_once(':')
        .and_then(|(stage, dir)| Some((Stage::from_str(stage, false).ok()?, dir)));
    let (stage, dir) = stage
        .ok_or_else(|| CliError::usage(format!("--worker-population {spec}: not STAGE:DIR")))?;
    crate::experiment::stages::run_population_worker(opts, stage, dir)
}

/// Refuse flags that make no experiment, or one too large, before anything is built.
fn check_args(args: &ExperimentArgs, presets: &[crate::experiment::Preset]) -> anyhow::Result<()> {
    use crate::experiment;
    if args.seeds == 0 || args.lrs.is_empty() {
        return Err(CliError::Usage("--seeds and --lrs must not be empty".into()).into());
    }
    if let Some((i, l)) = args
        .lrs
        .iter()
        .enumerate()
        .find(|(i, l)| args.lrs[..*i].contains(l))
    {
        return Err(CliError::Usage(format!(
            "--lrs lists {} twice (at positions {} and {}): identical agents are not \
             independent samples",
            rs_envs::short_number(*l),
            args.lrs.iter().position(|x| x == l).unwrap_or(0) + 1,
            i + 1
        ))
        .into());
    }
    if let Some(bad) = args.lrs.iter().find(|l| !(l.is_finite() && **l > 0.0)) {
        return Err(
            CliError::Usage(format!("--lrs: {bad} is not a positive learning rate")).into(),
        );
    }
    if args.workers == Some(0) {
        return Err(CliError::Usage("--workers must be at least 1".into()).into());
    }
    if args.episodes == Some(0) || args.eval_episodes == 0 {
        return Err(
            CliError::Usage("--episodes and --eval-episodes must be at least 1".into()).into(),
        );
    }
    if args.perturb_episodes == 0 {
        return Err(CliError::Usage("--perturb-episodes must be at least 1".into()).into());
    }
    crate::limits::check_eval("--perturb-episodes", 1, args.perturb_episodes)?;
    if let Some(e) = args.episodes {
        crate::limits::check_episodes("--episodes", e)?;
    }
    // Count the jobs before making them: a mistyped --seeds must not build a huge list.
    let setups: u128 = presets
        .iter()
        .map(|&p| experiment::setups(p).len() as u128)
        .sum();
    let jobs_wanted = u128::from(args.seeds) * args.lrs.len() as u128 * setups;
    if jobs_wanted > crate::limits::MAX_AGENTS as u128 {
        return Err(CliError::usage(format!(
            "--seeds {} × {} rates × {setups} configurations is {jobs_wanted} agents; at most {} \
             in one experiment (split it with --shard, or fewer seeds)",
            args.seeds,
            args.lrs.len(),
            crate::limits::MAX_AGENTS
        ))
        .into());
    }
    crate::limits::check_eval("--eval-episodes", 1, args.eval_episodes)?;
    // Evaluation agents per environment: its seeds × its configurations.
    let eval_agents: u128 = presets
        .iter()
        .flat_map(|&p| experiment::setups(p))
        .map(|s| u128::from(args.eval_seeds.of(s.env)))
        .sum();
    if eval_agents > crate::limits::MAX_AGENTS as u128 {
        return Err(CliError::usage(format!(
            "--eval-seeds {} is {eval_agents} evaluation agents; at most {} in one experiment",
            args.eval_seeds,
            crate::limits::MAX_AGENTS
        ))
        .into());
    }
    Ok(())
}

/// The experiment's plan from its flags.
fn plan_of(
    args: &ExperimentArgs,
    presets: Vec<crate::experiment::Preset>,
) -> crate::experiment::Plan {
    use crate::experiment::{self, Plan};
    let seeds_from = |n: u64| (args.seeds..args.seeds + n).collect::<Vec<u64>>();
    Plan {
        presets,
        seeds: (0..args.seeds).collect(),
        eval_seeds: seeds_from(args.eval_seeds.all),
        eval_seeds_by_env: args
            .eval_seeds
            .per_env
            .iter()
            .filter(|&&(_, n)| n != args.eval_seeds.all)
            .map(|&(env, n)| experiment::EnvSeeds {
                env,
                seeds: seeds_from(n),
            })
            .collect(),
        lrs: args.lrs.clone(),
        episodes: args.episodes,
        eval_episodes: args.eval_episodes,
        backend: args.backend,
        exptd_version: env!("CARGO_PKG_VERSION").to_string(),
    }
}
