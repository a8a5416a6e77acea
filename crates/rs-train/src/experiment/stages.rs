//! The experiment's stages on disk: each stage's populations trained by the workers, each in a
//! child process of its own where there are several (skipping those finished earlier), a
//! diverging tuning agent dropped, the evaluation stage's perturbation tests, and the truth
//! preset; resumable and shardable.

use crate::checkpoint;
use crate::config::RunConfig;
use crate::error::CliError;
use crate::experiment::ExperimentOptions;
use crate::experiment::Job;
use crate::experiment::perturb::{is_tested, perturbations, perturbed};
use crate::files::prepare_out_dir;
use crate::run_dir::train_on;
use crate::run_dir::{self, Output};
use crate::run_files::{PerturbFile, PerturbTest};
use crate::shell::command_line;
use anyhow::Context;
use rs_agent::{AgentSpec, PopulationOps, RunOn, WithBackend};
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

/// The truth preset's tasks ([`crate::experiment::truth`]) where this invocation owes
/// `truth.json`: the plan has the preset, this is the unsharded run or the first shard, and no
/// earlier run wrote the file.
pub(crate) fn truth_tasks(
    opts: &ExperimentOptions,
    plan: &crate::experiment::Plan,
) -> Option<crate::experiment::truth::TruthTasks> {
    use crate::experiment::truth::TruthFile;
    let owed = plan.presets.contains(&crate::experiment::Preset::Truth)
        && opts.shard.is_none_or(|s| s.index == 1)
        && !opts.out.join(TruthFile::NAME).exists();
    owed.then(|| all_truth_tasks(opts, plan))
}

/// The directory of an experiment where the truth preset's finished tasks are kept until
/// `truth.json` is written.
pub(crate) const TRUTH_TASKS_DIR: &str = "truth-tasks";

/// Every task of the truth preset, those finished earlier (in [`TRUTH_TASKS_DIR`]) taken as
/// done.
fn all_truth_tasks(
    opts: &ExperimentOptions,
    plan: &crate::experiment::Plan,
) -> crate::experiment::truth::TruthTasks {
    use crate::experiment::truth::{self, TruthTasks};
    let seeds: Vec<u64> = truth::SEEDS.collect();
    TruthTasks::new(truth::mdps(), &seeds, plan.episodes).keep_in(opts.out.join(TRUTH_TASKS_DIR))
}

/// The truth preset on its own, into `truth.json`, where the tuning stage did not write it (a
/// directory whose tuning ran without the preset's tasks); returns the number of agents.
pub(crate) fn run_truth(
    opts: &ExperimentOptions,
    plan: &crate::experiment::Plan,
) -> anyhow::Result<usize> {
    let Some(tasks) = truth_tasks(opts, plan) else {
        return Ok(0);
    };
    let _lock = crate::lock::DirLock::acquire(&opts.out)?;
    crate::signals::install();
    announce_truth(opts, &tasks, "");
    let failed = std::sync::atomic::AtomicBool::new(false);
    let workers = worker_count(opts, tasks.pending());
    let shared = run_dir::SharedProgress::default();
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| truth_worker(opts, &tasks, &failed, workers > 1, &shared));
        }
    });
    let agents = tasks.agents();
    write_truth(opts, tasks)?;
    Ok(agents)
}

fn announce_truth(
    opts: &ExperimentOptions,
    tasks: &crate::experiment::truth::TruthTasks,
    how: &str,
) {
    if !opts.quiet {
        let earlier = match tasks.len() - tasks.pending() {
            0 => String::new(),
            done => format!(" ({done} of its {} tasks finished earlier)", tasks.len()),
        };
        crate::errln!(
            "[truth] {} agents on {} MDPs solved exactly{how}{earlier}",
            tasks.agents(),
            tasks.mdps().len()
        );
    }
}

/// Take the truth preset's tasks until none is left, a signal stops them, or one fails (which
/// `failed` then tells the other workers): each in a child process of its own where
/// `processes` (see [`spawn_worker`]; `shared` takes its progress), else in this thread.
fn truth_worker(
    opts: &ExperimentOptions,
    tasks: &crate::experiment::truth::TruthTasks,
    failed: &std::sync::atomic::AtomicBool,
    processes: bool,
    shared: &run_dir::SharedProgress,
) {
    use std::sync::atomic::Ordering::SeqCst;
    let stop = || crate::signals::received().is_some() || failed.load(SeqCst);
    while !stop() {
        let Some(t) = tasks.take() else {
            return;
        };
        let ok = if processes {
            let what = format!("the truth preset's task {}", tasks.describe(t));
            match spawn_worker("--worker-truth", &t.to_string(), &what, shared) {
                Ok(()) => tasks.record_from_file(t),
                // stopped: the task stays unfinished (`write_truth` says so)
                Err(_) if crate::signals::received().is_some() => true,
                Err(e) => tasks.record(t, Err(e)),
            }
        } else {
            let result = opts.backend.run(TruthTask {
                tasks,
                task: t,
                stop: &stop,
            });
            tasks.record(t, result)
        };
        if !ok {
            failed.store(true, SeqCst);
        }
    }
}

/// `experiment … --worker-truth T`: train the truth preset's task `T` in this process into
/// its file in [`TRUTH_TASKS_DIR`] (unless an earlier run left it there), stopping when the
/// parent asks on standard input (or closes it).
pub(crate) fn run_truth_worker(
    opts: &ExperimentOptions,
    plan: &crate::experiment::Plan,
    t: usize,
) -> anyhow::Result<()> {
    let tasks = all_truth_tasks(opts, plan);
    if t >= tasks.len() {
        return Err(CliError::usage(format!(
            "--worker-truth {t}: the truth preset has {} tasks",
            tasks.len()
        ))
        .into());
    }
    worker_process(|_| {
        if tasks.finished_earlier(t) {
            return Ok(());
        }
        let stop = || crate::signals::received().is_some();
        let run = TruthTask {
            tasks: &tasks,
            task: t,
            stop: &stop,
        };
        match opts.backend.run(run)? {
            Some(cells) => tasks.keep(t, &cells),
            None => Err(CliError::Stopped {
                signal: crate::signals::received().unwrap_or(crate::signals::StopSignal::Terminate),
                during: tasks.describe(t),
                resume: None,
            }
            .into()),
        }
    })
}

/// `truth.json` from the finished tasks (atomically), or the experiment's "interrupted" error
/// (its finished tasks kept in [`TRUTH_TASKS_DIR`]).
fn write_truth(
    opts: &ExperimentOptions,
    tasks: crate::experiment::truth::TruthTasks,
) -> anyhow::Result<()> {
    use crate::experiment::truth::TruthFile;
    let file = tasks.finish()?.ok_or_else(|| CliError::Interrupted {
        signal: crate::signals::received().unwrap_or(crate::signals::StopSignal::Interrupt),
        resume: command_line(),
    })?;
    crate::files::write_atomic(
        &opts.out.join(TruthFile::NAME),
        &serde_json::to_vec_pretty(&file)?,
    )?;
    // The tasks' files are in `truth.json` now.
    let dir = opts.out.join(TRUTH_TASKS_DIR);
    crate::files::check_run_subdir(&dir)?;
    if dir.exists() {
        std::fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
    }
    Ok(())
}

/// [`TruthTasks::train_task`](crate::experiment::truth::TruthTasks::train_task) on the
/// backend a name picks.
struct TruthTask<'a> {
    tasks: &'a crate::experiment::truth::TruthTasks,
    task: usize,
    stop: &'a dyn Fn() -> bool,
}

impl rs_agent::WithBackend for TruthTask<'_> {
    type Output = anyhow::Result<Option<Vec<crate::experiment::truth::TruthCell>>>;

    fn run<B: rs_agent::PopulationOps>(self) -> Self::Output {
        (self.tasks).train_task::<burn::backend::Autodiff<B>>(self.task, self.stop)
    }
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
fn read_manifest(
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
fn open_stage(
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
fn train_populations(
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
    let shared = std::sync::Arc::new(run_dir::SharedProgress::default());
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
                            let run_dir = opts.out.join(&manifest.populations[i].dir);
                            if !opts.quiet {
                                crate::errln!(
                                    "[{stage:?} {}/{n}] {} ({} agents)",
                                    i + 1,
                                    run_dir.display(),
                                    groups[i].len()
                                );
                            }
                            // With several workers, each population trains in a process
                            // of its own (see `spawn_population`).
                            let done = if workers > 1 {
                                let dir = &manifest.populations[i].dir;
                                let spec = format!("{}:{dir}", stage_name(stage));
                                let what = opts.out.join(dir).display().to_string();
                                spawn_worker("--worker-population", &spec, &what, &shared)
                            } else {
                                let out = Output {
                                    quiet: opts.quiet,
                                    json: false,
                                    shared: Some(shared.clone()),
                                };
                                tasks[i].run(opts, stage, &run_dir, &groups[i], &configs[i], out)
                            };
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
            experiment_progress(&shared, &running, total_episodes, total_agents, truth);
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

/// What a population still needs: training (unless `trained`: finished earlier), then, for an
/// evaluation population of Figs 1 and 4, its tests under perturbed physics (unless `tested`).
#[derive(Debug, Clone, Copy)]
struct PopulationTask {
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

/// The line a worker process writes for its progress: episodes, steps, populations testing.
const PROGRESS: &str = "progress";

/// The stage's name on the command line (`tune`, `eval`).
fn stage_name(stage: crate::experiment::Stage) -> String {
    use clap::ValueEnum;
    let value = stage.to_possible_value().expect("no stage is skipped");
    value.get_name().to_string()
}

/// Run one task of the experiment (`flag value`: `--worker-population STAGE:DIR` or
/// `--worker-truth T`) in a child `rs-train`, this command line with the flag, passing its
/// progress on to `shared` and a stop signal on to it; `what` names the task in an error.
///
/// Burn's autodiff keeps every thread's graphs behind one process-wide lock, which each
/// recorded operation takes, so populations trained as threads of one process wait on each
/// other (docs/performance.md, "Two workers in one process"); as processes they do not. The
/// child writes its error, if any, to the shared standard error.
fn spawn_worker(
    flag: &str,
    value: &str,
    what: &str,
    shared: &run_dir::SharedProgress,
) -> anyhow::Result<()> {
    use std::io::{BufRead, Write};
    use std::sync::atomic::Ordering::Relaxed;
    let exe = std::env::current_exe().context("finding rs-train's own executable")?;
    let mut child = std::process::Command::new(exe)
        .args(std::env::args_os().skip(1))
        .arg(flag)
        .arg(value)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .context("starting a worker process")?;
    let mut stdin = child.stdin.take();
    let stdout = child.stdout.take().expect("piped");
    // The child's totals so far, added to the experiment's as they grow.
    let (mut episodes, mut steps, mut testing) = (0u64, 0u64, 0usize);
    for line in std::io::BufReader::new(stdout).lines() {
        let line = line.context("reading a worker process's progress")?;
        let mut fields = line.split(' ');
        if fields.next() == Some(PROGRESS) {
            let mut next = || {
                fields
                    .next()
                    .and_then(|f| f.parse::<u64>().ok())
                    .unwrap_or(0)
            };
            let (e, st, t) = (next(), next(), next() as usize);
            shared
                .episodes
                .fetch_add(e.saturating_sub(episodes), Relaxed);
            shared.steps.fetch_add(st.saturating_sub(steps), Relaxed);
            if t > testing {
                shared.testing.fetch_add(t - testing, Relaxed);
            } else {
                shared.testing.fetch_sub(testing - t, Relaxed);
            }
            (episodes, steps, testing) = (e.max(episodes), st.max(steps), t);
        }
        // A stop signal to this process is passed on once (the child checkpoints and exits).
        if let Some(signal) = crate::signals::received()
            && let Some(mut pipe) = stdin.take()
        {
            let _ = writeln!(pipe, "stop {}", signal.number());
        }
    }
    shared.testing.fetch_sub(testing, Relaxed);
    drop(stdin);
    let status = child.wait().context("waiting for a worker process")?;
    if status.success() {
        return Ok(());
    }
    if let Some(signal) = crate::signals::received() {
        return Err(CliError::Interrupted {
            signal,
            resume: command_line(),
        }
        .into());
    }
    // A fault-injection crash of the child is the experiment's (see `crate::fault`).
    if status.code() == Some(137) {
        std::process::exit(137);
    }
    Err(anyhow::anyhow!(
        "{what}: its worker process failed ({status})"
    ))
}

/// `experiment … --worker-population STAGE:DIR`: train and test that one population of the
/// stage, as the stage's manifest (which the parent wrote) lists it, in this process, writing its
/// progress to standard output every quarter second and stopping when the parent asks on
/// standard input (or closes it).
pub(crate) fn run_population_worker(
    opts: &ExperimentOptions,
    stage: crate::experiment::Stage,
    dir: &str,
) -> anyhow::Result<()> {
    let manifest = read_manifest(&opts.out.join(stage.manifest()), stage)?;
    let missing = || CliError::usage(format!("no population {dir} in this stage"));
    let entry = manifest
        .populations
        .iter()
        .find(|p| p.dir == dir)
        .ok_or_else(missing)?;
    let by_index: std::collections::HashMap<usize, &Job> =
        manifest.jobs.iter().map(|j| (j.index, j)).collect();
    let group: Vec<Job> = entry
        .jobs
        .iter()
        .map(|i| by_index.get(i).map(|&j| j.clone()))
        .collect::<Option<_>>()
        .ok_or_else(missing)?;
    let group = &group[..];
    let config = population_config(group, opts)?;
    let run_dir = opts.out.join(dir);
    let task = PopulationTask::of(opts, stage, &run_dir, group);
    worker_process(|out| task.run(opts, stage, &run_dir, group, &config, out))
}

/// The body of a worker process ([`spawn_worker`]'s child): `work`, given the output that
/// counts its progress, while a thread writes that progress to standard output every quarter
/// second and another stops the work when the parent asks on standard input (or closes it).
/// Stopped, the child exits with the signal's status and no message of its own: the parent
/// tells the user how to resume the experiment.
fn worker_process(work: impl FnOnce(Output) -> anyhow::Result<()>) -> anyhow::Result<()> {
    use std::io::{BufRead, Write};
    use std::sync::atomic::Ordering::Relaxed;
    crate::signals::install();
    std::thread::spawn(|| {
        let mut line = String::new();
        let _ = std::io::stdin().lock().read_line(&mut line);
        let signal = line
            .strip_prefix("stop ")
            .and_then(|n| n.trim().parse().ok())
            .and_then(crate::signals::from_number)
            .unwrap_or(crate::signals::StopSignal::Terminate);
        crate::signals::request(signal);
    });
    let shared = std::sync::Arc::new(run_dir::SharedProgress::default());
    let report = || {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(
            out,
            "{PROGRESS} {} {} {}",
            shared.episodes.load(Relaxed),
            shared.steps.load(Relaxed),
            shared.testing.load(Relaxed)
        );
        let _ = out.flush();
    };
    let finished = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| {
            while !finished.load(Relaxed) {
                std::thread::sleep(std::time::Duration::from_millis(250));
                report();
            }
        });
        let out = Output {
            quiet: true,
            json: false,
            shared: Some(shared.clone()),
        };
        let done = work(out);
        finished.store(true, Relaxed);
        report();
        // Stopped (a population's checkpoint written)
        if done.is_err()
            && let Some(signal) = crate::signals::received()
        {
            std::process::exit(signal.exit_code());
        }
        done
    })
}

/// Threads for `tasks` independent tasks: `--workers` (default: the machine's CPUs), at most
/// one a task.
fn worker_count(opts: &ExperimentOptions, tasks: usize) -> usize {
    opts.workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |c| c.get()))
        .clamp(1, tasks.max(1))
}

/// The workers' errors as the stage's: a signal stops every worker, and what continues is the
/// experiment, not one population; otherwise the first error.
fn first_error(errors: Vec<anyhow::Error>) -> anyhow::Result<()> {
    if let Some(signal) = errors
        .iter()
        .find_map(|e| match e.downcast_ref::<CliError>() {
            Some(CliError::Interrupted { signal, .. }) => Some(*signal),
            _ => None,
        })
    {
        return Err(CliError::Interrupted {
            signal,
            resume: command_line(),
        }
        .into());
    }
    if let Some(e) = errors.into_iter().next() {
        return Err(e);
    }
    Ok(())
}

/// One progress display for the whole experiment (every population's episodes, the agents,
/// the populations in their final test, an ETA from the recent rate), until the workers end.
fn experiment_progress(
    shared: &run_dir::SharedProgress,
    running: &std::sync::atomic::AtomicUsize,
    total_episodes: u64,
    total_agents: usize,
    truth: Option<&crate::experiment::truth::TruthTasks>,
) {
    use std::io::IsTerminal;
    use std::sync::atomic::Ordering::Relaxed;
    let tty = std::io::stderr().is_terminal();
    let bar = run_dir::progress_bar(total_episodes, tty);
    let mut eta = run_dir::Eta::default();
    let started = std::time::Instant::now();
    let mut last_line = std::time::Instant::now();
    while running.load(Relaxed) > 0 {
        std::thread::sleep(std::time::Duration::from_millis(250));
        let done = shared.episodes.load(Relaxed);
        let left = eta
            .update(done, total_episodes)
            .map_or_else(|| "?".into(), run_dir::format_duration);
        let testing = shared.testing.load(Relaxed);
        let steps = shared.steps.load(Relaxed);
        let rate = steps as f64 / started.elapsed().as_secs_f64().max(1e-9);
        let mut msg = format!("{total_agents} agents  {rate:9.0} steps/s  ETA {left}");
        if testing > 0 {
            msg += &format!("  ({testing} populations testing)");
        }
        if let Some(tasks) = truth {
            msg += &format!("  truth preset {}/{} tasks", tasks.finished(), tasks.len());
        }
        bar.set_position(done);
        bar.set_message(msg.clone());
        if !tty && last_line.elapsed().as_secs() >= 30 {
            crate::errln!("episodes {done}/{total_episodes}  {msg}");
            last_line = std::time::Instant::now();
        }
    }
    bar.finish_and_clear();
}

/// Train one population of an experiment: from its checkpoint if it has one, else afresh.
/// With several workers the populations' own progress output would interleave, so only the
/// experiment's display is shown.
fn train_population(run_dir: &Path, config: &RunConfig, out: Output) -> anyhow::Result<()> {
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
fn train_tuning_population(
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
fn clear_run_dir(dir: &Path) -> anyhow::Result<()> {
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
fn population_work(config: &RunConfig) -> u64 {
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

/// Whether the population in `dir` still needs its `perturb.json` at `episodes` per test.
fn needs_tests(dir: &Path, jobs: &[Job], episodes: usize) -> bool {
    jobs.iter().any(|j| is_tested(j.setup.preset))
        && PerturbFile::read(dir).is_none_or(|f| f.episodes != episodes)
}

/// The perturbation tests of one finished evaluation population (its jobs `jobs`, in its
/// agents' order) on the backend a name picks, written to its `perturb.json`.
struct TestPopulation<'a> {
    /// The population's run directory.
    dir: &'a Path,
    /// Its jobs, in the order of its agents.
    jobs: &'a [Job],
    /// Test episodes per agent and perturbation.
    episodes: usize,
}

impl WithBackend for TestPopulation<'_> {
    type Output = anyhow::Result<()>;

    fn run<B: PopulationOps>(self) -> Self::Output {
        let file = test_population::<B>(self.dir, self.jobs, self.episodes)?;
        file.write(self.dir)?;
        Ok(())
    }
}

/// Test every agent of `jobs` that [`is_tested`] under every perturbation, one batch.
fn test_population<B: PopulationOps>(
    dir: &Path,
    jobs: &[Job],
    episodes: usize,
) -> anyhow::Result<PerturbFile> {
    let device = B::Device::default();
    let (_, ckpt) = checkpoint::resolve(dir)?;
    let state = checkpoint::read_state(&ckpt)?;
    let config = &state.payload.config;
    if config.agents.len() != jobs.len() {
        return Err(
            CliError::bad_run(dir, "config.json does not hold this population's agents").into(),
        );
    }
    let actor = checkpoint::load_actor::<B>(&ckpt, &state, &device)?;
    let (mut sel, mut envs, mut seeds, mut tests) = (vec![], vec![], vec![], vec![]);
    for (k, job) in jobs
        .iter()
        .enumerate()
        .filter(|(_, j)| is_tested(j.setup.preset))
    {
        for (kind, values) in perturbations(config.env.kind()) {
            for &value in &values {
                sel.push(k);
                envs.push(perturbed(&config.env, kind, value));
                seeds.push(job.seed);
                tests.push((k, kind, value));
            }
        }
    }
    let stop = || crate::signals::token().is_cancelled();
    let returns = rs_agent::runner::evaluation::evaluate_each_until(
        &actor.select(&sel),
        &envs,
        &seeds,
        episodes,
        config.eval_seed,
        &stop,
    )
    .with_context(|| format!("testing {} under perturbations", dir.display()))?
    .ok_or_else(|| CliError::stopped("the perturbation tests"))?;
    let tests = tests
        .into_iter()
        .zip(returns)
        .map(|((agent, kind, value), r)| {
            let s = rs_agent::stats::summarize(&r);
            PerturbTest {
                agent,
                kind: kind.to_string(),
                value,
                mean: s.mean,
                cvar10: s.cvar10,
            }
        })
        .collect();
    Ok(PerturbFile { episodes, tests })
}
