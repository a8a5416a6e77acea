//! The truth preset inside an experiment: its tasks kept in `truth-tasks/`, trained on the
//! workers (threads, or child processes with several workers) beside the tuning stage or
//! after the evaluation stage, and `truth.json` written once all are done.

use super::workers::{spawn_worker, worker_count, worker_process};
use crate::error::CliError;
use crate::experiment::ExperimentOptions;
use crate::shell::command_line;
use anyhow::Context;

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
pub(super) fn all_truth_tasks(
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
    let shared = crate::progress::SharedProgress::default();
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| truth_worker(opts, &tasks, &failed, workers > 1, &shared));
        }
    });
    let agents = tasks.agents();
    write_truth(opts, tasks)?;
    Ok(agents)
}

pub(super) fn announce_truth(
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
pub(super) fn truth_worker(
    opts: &ExperimentOptions,
    tasks: &crate::experiment::truth::TruthTasks,
    failed: &std::sync::atomic::AtomicBool,
    processes: bool,
    shared: &crate::progress::SharedProgress,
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
            tasks.record(t, tasks.train_task(opts.backend, t, &stop))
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
        match tasks.train_task(opts.backend, t, &stop)? {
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
pub(super) fn write_truth(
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
