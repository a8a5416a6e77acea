//! The worker pool: populations (and truth tasks) trained in child `rs-train` processes of
//! their own, their progress passed back through a file, one progress display for the whole
//! experiment, and the first error kept.

use super::{PopulationTask, population_config, read_manifest};
use crate::error::CliError;
use crate::experiment::ExperimentOptions;
use crate::experiment::Job;
use crate::run_dir::Output;
use crate::shell::command_line;
use anyhow::Context;

/// The line a worker process writes for its progress: episodes, steps, populations testing.
pub(super) const PROGRESS: &str = "progress";

/// The stage's name on the command line (`tune`, `eval`).
pub(super) fn stage_name(stage: crate::experiment::Stage) -> String {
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
pub(super) fn spawn_worker(
    flag: &str,
    value: &str,
    what: &str,
    shared: &crate::progress::SharedProgress,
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
pub(super) fn worker_process(
    work: impl FnOnce(Output) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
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
    let shared = std::sync::Arc::new(crate::progress::SharedProgress::default());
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
pub(super) fn worker_count(opts: &ExperimentOptions, tasks: usize) -> usize {
    opts.workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |c| c.get()))
        .clamp(1, tasks.max(1))
}

/// The workers' errors as the stage's: a signal stops every worker, and what continues is the
/// experiment, not one population; otherwise the first error.
pub(super) fn first_error(errors: Vec<anyhow::Error>) -> anyhow::Result<()> {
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
