//! Training from Python: `rs-train`'s own `train` command on the native environments (the same
//! run directory and bits as the command line), and the learners on Python environments.
//!
//! Both run on a thread of their own while the interpreter's thread waits, releasing the GIL
//! and looking for Ctrl-C every 50 ms: a `KeyboardInterrupt` asks the run to stop as SIGINT
//! asks `rs-train` (a checkpoint is written where the run has a directory), then is raised once
//! the run has stopped. No signal handler is installed; SIGTERM keeps its Python meaning.

use crate::errors::{cli_error, value_error};
use crate::policy::Policy;
use crate::pyenv::{Failure, PyEnv};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use rs_train::signals::{self, StopSignal};
use std::path::PathBuf;
use std::time::Duration;

/// Run `job` on a thread of its own, the GIL released while it runs; Ctrl-C on the interpreter's
/// thread asks it to stop ([`signals::request`]) and is raised when it has.
pub fn interruptible<R: Send>(py: Python<'_>, job: impl FnOnce() -> R + Send) -> PyResult<R> {
    signals::clear();
    let (result, interrupt) = std::thread::scope(|s| {
        let handle = s.spawn(job);
        let mut interrupt = None;
        while !handle.is_finished() {
            py.detach(|| std::thread::sleep(Duration::from_millis(50)));
            if interrupt.is_none()
                && let Err(e) = py.check_signals()
            {
                signals::request(StopSignal::Interrupt);
                interrupt = Some(e);
            }
        }
        (handle.join(), interrupt)
    });
    signals::clear();
    let result = result.map_err(|p| {
        let why = p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| (*s).to_string()))
            .unwrap_or_default();
        PyRuntimeError::new_err(format!(
            "exptd failed inside Rust (a bug; please report it): {why}"
        ))
    })?;
    match interrupt {
        Some(e) => Err(e),
        None => Ok(result),
    }
}

/// `rs-train train ARGS…`'s flags, parsed by the command line's own parser (clap's message as a
/// `ValueError`).
fn train_args(args: Vec<String>) -> PyResult<rs_train::args::TrainArgs> {
    let argv = ["rs-train".to_string(), "train".to_string()]
        .into_iter()
        .chain(args);
    let cli = rs_train::args::Cli::parse_from(argv)
        .map_err(|e| value_error(e.render().to_string().trim_end().to_string()))?;
    match cli.command {
        Some(rs_train::args::Command::Train(train)) => Ok(train),
        _ => Err(value_error("not a train command")),
    }
}

/// `rs-train train ARGS…` (the flags as the command line takes them, `train` implied): the run
/// directory it trained.
#[pyfunction]
pub fn train_cli(py: Python<'_>, args: Vec<String>) -> PyResult<PathBuf> {
    let train = train_args(args)?;
    interruptible(py, move || rs_train::commands::train::start(&train))?.map_err(cli_error)
}

/// Train `rs-train train ARGS…`'s learners (the environment flags aside) on `envs`, one Python
/// environment per agent with `observation_size` values and `num_actions` actions. Returns the
/// training returns `[agents, episodes]` (NaN where an agent stopped early by its variant's
/// rules) and the trained policy.
#[pyfunction]
#[pyo3(signature = (args, envs, observation_size, num_actions, progress))]
pub fn train_python<'py>(
    py: Python<'py>,
    args: Vec<String>,
    envs: Vec<Py<PyAny>>,
    observation_size: usize,
    num_actions: usize,
    progress: bool,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Policy)> {
    let train = train_args(args)?;
    let config = rs_train::commands::train::config(&train).map_err(|e| cli_error(e.into()))?;
    if envs.len() != config.agents.len() {
        return Err(value_error(format!(
            "{} environments for {} agents",
            envs.len(),
            config.agents.len()
        )));
    }
    let failure = Failure::default();
    let envs: Vec<Box<dyn rs_envs::Env + Send>> = envs
        .into_iter()
        .enumerate()
        .map(|(k, e)| {
            Box::new(PyEnv::new(
                e,
                k,
                observation_size,
                num_actions,
                failure.clone(),
            )) as _
        })
        .collect();
    let spaces = (observation_size, num_actions);
    let total = config.episodes * config.agents.len() as u64;
    let run = &config;
    let result = interruptible(py, move || {
        let bar = if progress {
            indicatif::ProgressBar::new(total)
        } else {
            indicatif::ProgressBar::hidden()
        };
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} episodes  {elapsed_precise} (eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        let mut returns = Vec::new();
        // A run stopped by Ctrl-C ends early; `interruptible` raises the interrupt.
        let actor = rs_train::policy::train(run, envs, spaces, &mut |e| {
            bar.inc(1);
            returns.push((e.agent, e.episode as usize, e.episode_return));
        });
        bar.finish_and_clear();
        actor.map(|actor| (returns, actor))
    })?;
    if let Some(e) = failure.take() {
        return Err(e);
    }
    let (returns, actor) = result.map_err(|e| value_error(e.to_string()))?;
    let episodes = usize::try_from(config.episodes).unwrap_or(usize::MAX);
    let agents = config.agents.len();
    let mut flat = vec![f64::NAN; agents * episodes];
    for (agent, episode, r) in returns {
        if let Some(slot) = flat.get_mut(agent * episodes + episode) {
            *slot = r;
        }
    }
    let array = PyArray1::from_vec(py, flat).reshape([agents, episodes])?;
    Ok((
        array,
        Policy::new(actor, config, None, (observation_size, num_actions)),
    ))
}
