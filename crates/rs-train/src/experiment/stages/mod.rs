//! The experiment's stages on disk: each stage's populations trained by the workers, each in a
//! child process of its own where there are several (skipping those finished earlier), a
//! diverging tuning agent dropped, the evaluation stage's perturbation tests, and the truth
//! preset; resumable and shardable. This module runs a stage's populations; [`workers`] is the
//! pool of worker processes, [`truth_stage`] the truth preset's orchestration, and
//! [`perturb_stage`] the perturbation tests.

mod perturb_stage;
mod truth_stage;
mod workers;

pub(crate) use truth_stage::{TRUTH_TASKS_DIR, run_truth, run_truth_worker, truth_tasks};
pub(crate) use workers::run_population_worker;

use perturb_stage::{TestPopulation, needs_tests};
use truth_stage::{announce_truth, truth_worker, write_truth};
use workers::{first_error, spawn_worker, stage_name, worker_count};

use crate::checkpoint;
use crate::config::RunConfig;
use crate::error::CliError;
use crate::experiment::ExperimentOptions;
use crate::experiment::Job;
use crate::files::prepare_out_dir;
use crate::run_dir::Output;
use crate::run_dir::train_on;
use anyhow::Context;
use rs_agent::{AgentSpec, RunOn};
use std::path::Path;

/// The run configuration of one population of experiment jobs. Both stages test their agents
/// (the evaluation stage's tests are the report's numbers; the tuning stage's are compared
/// with the published code's runs).
pub(crate) fn population_config(
    jobs: &[crate::experiment::Job],
    opts: &ExperimentOptions,
) -> Result<RunConfig, CliError> {
    let s = &jobs[0].setup;
    // The first job's settings are the run's; an agent whose job differs carries its own.
    let agents = jobs
        .iter()
        .map(|j| {
            let t = &j.setup;
            AgentSpec {
                variant: (t.variant != s.variant).then_some(t.variant),
                reward_scale: (t.reward_scale != s.reward_scale).then_some(t.reward_scale),
                terminal_value: (t.terminal_value != s.terminal_value).then_some(t.terminal_value),
                episodes: (opts.episodes.is_none() && t.episodes != s.episodes)
                    .then_some(t.episodes),
                ..AgentSpec::new(j.seed, t.beta, j.lr)
            }
        })
        .collect();
    let config = RunConfig {
        algo: s.algo,
        episodes: opts.episodes.unwrap_or(s.episodes),
        reward_scale: s.reward_scale,
        variant: s.variant,
        backend: opts.backend,
        eval_episodes: opts.eval_episodes,
        terminal_value: s.terminal_value,
        ..RunConfig::paper(s.env, agents)
    };
    config.validate()?;
    Ok(config)
}

/// Train one stage's jobs of this shard (skipping populations finished earlier); returns the
/// number of agents.
pub(crate) fn run_stage(
    opts: &ExperimentOptions,
    plan: &crate::experiment::Plan,
    stage: crate::experiment::Stage,
    all: Vec<crate::experiment::Job>,
    chosen: Vec<crate::experiment::ChosenRate>,
    truth: Option<crate::experiment::truth::TruthTasks>,
) -> anyhow::Result<usize> {
    use crate::experiment::{self, Manifest, PopulationEntry, Stage};
    let jobs = match opts.shard {
        Some(sh) => sh.select(&all),
        None => all.clone(),
    };
    let groups = experiment::populations(&jobs);
    let prefix = match stage {
        Stage::Tune => "",
        Stage::Eval => "eval-",
    };
    let manifest = Manifest {
        plan: plan.clone(),
        stage,
        chosen,
        shard: opts.shard,
        total_jobs: all.len(),
        populations: groups
            .iter()
            .map(|g| PopulationEntry {
                dir: format!("{prefix}{}", experiment::population_name(g)),
                jobs: g.iter().map(|j| j.index).collect(),
            })
            .collect(),
        jobs,
    };
    // Every population's config is checked before anything is written.
    let configs: Vec<RunConfig> = groups
        .iter()
        .map(|g| population_config(g, opts))
        .collect::<Result<_, _>>()?;
    let _lock = open_stage(opts, stage, &manifest)?;
    crate::signals::install();
    if let Some(tasks) = &truth {
        announce_truth(opts, tasks, ", beside the stage's populations");
    }
    train_populations(opts, stage, &manifest, &groups, &configs, truth.as_ref())?;
    let mut agents = manifest.jobs.len();
    if let Some(tasks) = truth {
        agents += tasks.agents();
        write_truth(opts, tasks)?;
    }
    Ok(agents)
}

/// A stage's manifest (`jobs.json`, `jobs-eval.json`), checked ([`Manifest::check`]).
///
/// [`Manifest::check`]: crate::experiment::Manifest::check
pub(super) fn read_manifest(
    path: &Path,
    stage: crate::experiment::Stage,
) -> anyhow::Result<crate::experiment::Manifest> {
    let bytes = crate::files::read_input(path, crate::files::Input::Manifest)?;
    let m: crate::experiment::Manifest = serde_json::from_slice(&bytes).map_err(|e| {
        CliError::bad_run(
            path,
            format!("not the jobs.json of an rs-train experiment ({e}); use another --out"),
        )
    })?;
    m.check(stage).map_err(|e| CliError::bad_run(path, e))?;
    Ok(m)
}

/// Make or reopen the experiment directory for `stage`: a re-run must be the same experiment,
/// and a directory that is not an experiment's is refused. Writes the manifest and returns the
/// directory's lock, held while the stage trains.
pub(super) fn open_stage(
    opts: &ExperimentOptions,
    stage: crate::experiment::Stage,
    manifest: &crate::experiment::Manifest,
) -> anyhow::Result<crate::lock::DirLock> {
    use crate::experiment::Stage;
    let manifest_path = opts.out.join(stage.manifest());
    if manifest_path.exists() {
        // A re-run (a killed shard resuming) must be the same experiment.
        if read_manifest(&manifest_path, stage)? != *manifest {
            return Err(CliError::Usage(format!(
                "{} holds a different experiment (other preset, seeds, rates, shard or \
                 version); use another --out",
                opts.out.display()
            ))
            .into());
        }
    } else if opts.out.is_dir()
        && !opts.out.join(Stage::Tune.manifest()).exists()
        && !crate::lock::holds_only_lock(&opts.out)
    {
        return Err(CliError::usage(format!(
            "--out {} exists and is not an experiment directory (no jobs.json); refusing to \
             write into it",
            opts.out.display()
        ))
        .into());
    }
    prepare_out_dir(&opts.out, "--out")?;
    let lock = crate::lock::DirLock::acquire(&opts.out)?;
    crate::files::write_atomic(&manifest_path, &serde_json::to_vec_pretty(manifest)?)?;
    Ok(lock)
}

/// Train the stage's populations not finished earlier on `--workers` threads, the largest
/// first, then `truth`'s tasks on the threads the populations leave idle; a signal stops them
/// all (each population leaving a checkpoint).
pub(super) fn train_populations(
    opts: &ExperimentOptions,
    stage: crate::experiment::Stage,
    manifest: &crate::experiment::Manifest,
    groups: &[Vec<crate::experiment::Job>],
    configs: &[RunConfig],
    truth: Option<&crate::experiment::truth::TruthTasks>,
) -> anyhow::Result<()> {
    let n = groups.len();
    let dir = |i: usize| opts.out.join(&manifest.populations[i].dir);
    // what each still needs (a re-run of a killed shard skips what is done)
    let tasks: Vec<PopulationTask> = (0..n)
        .map(|i| PopulationTask::of(opts, stage, &dir(i), &groups[i]))
        .collect();
    let mut todo: Vec<usize> = (0..n)
        .filter(|&i| !tasks[i].trained || !tasks[i].tested)
        .collect();
    // The largest populations first (episodes × parameters an agent, a proxy for their
    // time), so that the workers finish together; the order changes no result.
    todo.sort_by_key(|&i| std::cmp::Reverse(population_work(&configs[i])));
    let workers = worker_count(opts, todo.len() + truth.map_or(0, |t| t.len()));
    let shared = std::sync::Arc::new(crate::progress::SharedProgress::default());
    let untrained = || todo.iter().filter(|&&i| !tasks[i].trained);
    let total_episodes: u64 = untrained()
        .map(|&i| configs[i].budgets().iter().sum::<u64>())
        .sum();
    let total_agents: usize = untrained().map(|&i| configs[i].agents.len()).sum();
    // Each worker takes the next population; the first error stops the others from taking
    // more (a signal stops them all, each leaving a checkpoint).
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failed = std::sync::atomic::AtomicBool::new(false);
    let running = std::sync::atomic::AtomicUsize::new(workers);
    let work = StageWork {
        opts,
        stage,
        manifest,
        groups,
        configs,
        tasks: &tasks,
        workers,
        shared: &shared,
    };
    let work = &work;
    let errors: Vec<anyhow::Error> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                scope.spawn(|| -> anyhow::Result<()> {
                    use std::sync::atomic::Ordering::SeqCst;
                    let result = (|| {
                        while !failed.load(SeqCst) {
                            let Some(&i) = todo.get(next.fetch_add(1, SeqCst)) else {
                                break;
                            };
                            let done = work.run(i);
                            if let Err(e) = done {
                                failed.store(true, SeqCst);
                                return Err(e);
                            }
                        }
                        // The truth preset's tasks fill the threads the populations leave idle
                        // (its errors are `write_truth`'s).
                        if let Some(tasks) = truth {
                            truth_worker(opts, tasks, &failed, workers > 1, &shared);
                        }
                        Ok(())
                    })();
                    running.fetch_sub(1, SeqCst);
                    result
                })
            })
            .collect();
        if !opts.quiet {
            let tasks = truth.map(|t| move || (t.finished(), t.len()));
            crate::progress::experiment_progress(
                &shared,
                &running,
                total_episodes,
                total_agents,
                tasks.as_ref().map(|f| f as &dyn Fn() -> (usize, usize)),
            );
        }
        handles
            .into_iter()
            .filter_map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a worker thread panicked")))
                    .err()
            })
            .collect()
    });
    first_error(errors)
}

/// What every worker of a stage reads: the stage's populations and what each still needs.
struct StageWork<'a> {
    opts: &'a ExperimentOptions,
    stage: crate::experiment::Stage,
    manifest: &'a crate::experiment::Manifest,
    groups: &'a [Vec<crate::experiment::Job>],
    configs: &'a [RunConfig],
    tasks: &'a [PopulationTask],
    workers: usize,
    shared: &'a std::sync::Arc<crate::progress::SharedProgress>,
}

impl StageWork<'_> {
    /// Train and test population `i`: in a worker process of its own with several workers
    /// (see `spawn_population`), in this one otherwise.
    fn run(&self, i: usize) -> anyhow::Result<()> {
        let (opts, stage, n) = (self.opts, self.stage, self.groups.len());
        let run_dir = opts.out.join(&self.manifest.populations[i].dir);
        if !opts.quiet {
            crate::errln!(
                "[{stage:?} {}/{n}] {} ({} agents)",
                i + 1,
                run_dir.display(),
                self.groups[i].len()
            );
        }
        if self.workers > 1 {
            let dir = &self.manifest.populations[i].dir;
            let spec = format!("{}:{dir}", stage_name(stage));
            let what = opts.out.join(dir).display().to_string();
            spawn_worker("--worker-population", &spec, &what, self.shared)
        } else {
            let out = Output {
                quiet: opts.quiet,
                json: false,
                shared: Some(self.shared.clone()),
            };
            self.tasks[i].run(
                opts,
                stage,
                &run_dir,
                &self.groups[i],
                &self.configs[i],
                out,
            )
        }
    }
}

/// What a population still needs: training (unless `trained`: finished earlier), then, for an
/// evaluation population of Figs 1 and 4, its tests under perturbed physics (unless `tested`).
#[derive(Debug, Clone, Copy)]
pub(super) struct PopulationTask {
    trained: bool,
    tested: bool,
}

impl PopulationTask {
    /// Of the population of `group` (`config`) in `run_dir`, in `stage`.
    fn of(
        opts: &ExperimentOptions,
        stage: crate::experiment::Stage,
        run_dir: &Path,
        group: &[Job],
    ) -> Self {
        use crate::experiment::Stage;
        Self {
            trained: run_dir.join("summary.json").exists(),
            tested: stage == Stage::Tune || !needs_tests(run_dir, group, opts.perturb_episodes),
        }
    }

    /// Train and test it in this thread.
    fn run(
        &self,
        opts: &ExperimentOptions,
        stage: crate::experiment::Stage,
        run_dir: &Path,
        group: &[Job],
        config: &RunConfig,
        out: Output,
    ) -> anyhow::Result<()> {
        use crate::experiment::Stage;
        match stage {
            _ if self.trained => Ok(()),
            Stage::Tune => train_tuning_population(run_dir, group, opts, out),
            Stage::Eval => train_population(run_dir, config, out),
        }?;
        if self.tested {
            return Ok(());
        }
        opts.backend.run(TestPopulation {
            dir: run_dir,
            jobs: group,
            episodes: opts.perturb_episodes,
        })
    }
}

/// Train one population of an experiment: from its checkpoint if it has one, else afresh.
/// With several workers the populations' own progress output would interleave, so only the
/// experiment's display is shown.
pub(super) fn train_population(
    run_dir: &Path,
    config: &RunConfig,
    out: Output,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    let _lock = crate::lock::DirLock::acquire(run_dir)?;
    match checkpoint::resolve_run(run_dir) {
        Ok(checkpoint::Resolved::Checkpoint(_, ckpt)) => {
            let state = checkpoint::read_state(&ckpt)?;
            checkpoint::check_belongs(&ckpt, &state, config)?;
            train_on(run_dir, config, Some(&ckpt), out)
        }
        _ => {
            crate::files::write_atomic(
                &run_dir.join("config.json"),
                &serde_json::to_vec_pretty(config)?,
            )?;
            train_on(run_dir, config, None, out)
        }
    }
}

/// Train a tuning population, dropping each agent whose loss diverges (recorded in
/// [`DivergedFile`](crate::run_files::DivergedFile)) and training the others again from the
/// start: a rate at which a tuning seed diverges is an outcome of tuning, not a failed
/// experiment.
pub(super) fn train_tuning_population(
    run_dir: &Path,
    jobs: &[crate::experiment::Job],
    opts: &ExperimentOptions,
    out: Output,
) -> anyhow::Result<()> {
    use crate::run_files::{DivergedAgent, DivergedFile};
    std::fs::create_dir_all(run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    let mut diverged = DivergedFile::read(run_dir)?;
    loop {
        let live: Vec<crate::experiment::Job> = jobs
            .iter()
            .filter(|j| !diverged.holds(j.index))
            .cloned()
            .collect();
        if live.is_empty() {
            return Ok(());
        }
        let config = population_config(&live, opts)?;
        let err = match train_population(run_dir, &config, out.clone()) {
            Ok(()) => return Ok(()),
            Err(e) => e,
        };
        let Some(CliError::Diverged { agent, message }) = err.downcast_ref::<CliError>() else {
            return Err(err);
        };
        let job = &live[*agent];
        if !opts.quiet {
            crate::errln!(
                "[Tune] {}: {} diverged ({message}); training the other {} agents again",
                run_dir.display(),
                job.describe(),
                live.len() - 1
            );
        }
        diverged.agents.push(DivergedAgent {
            job: job.index,
            message: format!("seed {}: {message}", job.seed),
        });
        crate::files::write_atomic(
            &run_dir.join(DivergedFile::NAME),
            &serde_json::to_vec_pretty(&diverged)?,
        )?;
        clear_run_dir(run_dir)?;
    }
}

/// Remove what a training run wrote in `dir` (its config, metrics, checkpoints, test and
/// summary), keeping the list of diverged agents and the lock file.
pub(super) fn clear_run_dir(dir: &Path) -> anyhow::Result<()> {
    let keep = [crate::run_files::DivergedFile::NAME, crate::lock::LOCK_FILE];
    for entry in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let entry = entry?;
        if keep.iter().any(|k| entry.file_name() == *k) {
            continue;
        }
        let path = entry.path();
        if entry.file_type()?.is_dir() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        }
        .with_context(|| format!("removing {}", path.display()))?;
    }
    Ok(())
}

/// A population's training work, for ordering: its agents' episodes times the parameters of
/// one agent's actor and critic.
pub(super) fn population_work(config: &RunConfig) -> u64 {
    let (d, a) = (config.env.observation_size(), config.env.num_actions());
    let layers = |out: usize| {
        let mut widths = vec![d];
        widths.extend_from_slice(&config.hidden);
        widths.push(out);
        widths.windows(2).map(|w| w[0] * w[1] + w[1]).sum::<usize>()
    };
    let per_agent = (layers(a) + layers(1)) as u64;
    config
        .budgets()
        .iter()
        .sum::<u64>()
        .saturating_mul(per_agent)
}
