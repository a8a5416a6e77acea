//! A population's trained policies, for `predict` and `evaluate`: loaded from a run directory
//! (the command line's or `exptd.train`'s) or just trained on Python environments.

use crate::errors::{cli_error, env_error, value_error};
use crate::pyenv::{Failure, PyEnv};
use crate::training::interruptible;
use numpy::{PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use rs_envs::{Env, NumpyRng};
use rs_train::config::RunConfig;
use rs_train::policy::BoxedPolicy;
use std::path::PathBuf;
use std::sync::Mutex;

/// A population's actor with the run's configuration (the Python class `exptd.Run` holds one).
#[pyclass(module = "exptd._exptd")]
pub struct Policy {
    actor: Mutex<BoxedPolicy>,
    config: RunConfig,
    /// The checkpoint it was loaded from (`None`: trained in this process, not saved).
    checkpoint: Option<PathBuf>,
    /// One generator per agent for sampled actions.
    rngs: Mutex<Vec<NumpyRng>>,
    /// The observation size and the number of actions.
    spaces: (usize, usize),
}

impl Policy {
    /// A policy of `config`'s agents, for observations of `spaces.0` values and `spaces.1`
    /// actions.
    pub fn new(
        actor: BoxedPolicy,
        config: RunConfig,
        checkpoint: Option<PathBuf>,
        spaces: (usize, usize),
    ) -> Self {
        let rngs = config
            .agents
            .iter()
            .map(|a| NumpyRng::from_seed(a.seed))
            .collect();
        Policy {
            actor: Mutex::new(actor),
            config,
            checkpoint,
            rngs: Mutex::new(rngs),
            spaces,
        }
    }

    fn actor(&self) -> std::sync::MutexGuard<'_, BoxedPolicy> {
        self.actor.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn check_episodes(&self, episodes: usize) -> PyResult<()> {
        if episodes == 0 {
            return Err(value_error("episodes must be at least 1"));
        }
        rs_train::limits::check_eval("episodes", self.config.agents.len(), episodes)
            .map_err(|e| cli_error(e.into()))
    }

    /// The test of every agent in `envs`, stopped by Ctrl-C.
    fn run_test(
        &self,
        py: Python<'_>,
        envs: Vec<Box<dyn Env + Send>>,
        episodes: usize,
        seed: u64,
    ) -> PyResult<Vec<Vec<f64>>> {
        let seeds: Vec<u64> = self.config.agents.iter().map(|a| a.seed).collect();
        let actor = &self.actor;
        let out = interruptible(py, || {
            let a = actor.lock().unwrap_or_else(|p| p.into_inner());
            a.test(envs, &seeds, episodes, seed)
        })?;
        out.map_err(env_error)?.ok_or_else(|| {
            pyo3::exceptions::PyKeyboardInterrupt::new_err("the test was stopped by Ctrl-C")
        })
    }
}

#[pymethods]
impl Policy {
    /// Actions `[agents]` for observations `[agents, d]` (agent k's in row k): the most probable
    /// where `deterministic`, otherwise drawn with each agent's own generator.
    #[pyo3(signature = (obs, deterministic=true))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
        deterministic: bool,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let (p, d) = (self.config.agents.len(), self.observation_size());
        if obs.shape() != [p, d] {
            return Err(value_error(format!(
                "observations of shape {:?}: this policy takes [{p}, {d}] (one row per agent)",
                obs.shape()
            )));
        }
        let values = obs.as_slice()?;
        if let Some(v) = values.iter().find(|v| !v.is_finite()) {
            return Err(value_error(format!(
                "an observation holding {v}: observations must be finite"
            )));
        }
        let actions = if deterministic {
            self.actor().act(values, None)
        } else {
            let mut rngs = self.rngs.lock().unwrap_or_else(|q| q.into_inner());
            self.actor().act(values, Some(&mut rngs))
        };
        Ok(PyArray1::from_vec(
            py,
            actions.into_iter().map(|a| a as i64).collect(),
        ))
    }

    /// Restart the generators of sampled actions: agent k's from `seed + k`.
    fn seed(&self, seed: u64) {
        let mut rngs = self.rngs.lock().unwrap_or_else(|q| q.into_inner());
        for (k, r) in rngs.iter_mut().enumerate() {
            *r = NumpyRng::from_seed(seed.wrapping_add(k as u64));
        }
    }

    /// `rs-train eval`'s test of a native run (its environment, with the constants `sets`
    /// changed as `--set` changes them): the report as JSON (per agent and pooled: mean, 90%
    /// CI, CVaR10, VaR10).
    #[pyo3(signature = (episodes, seed=None, sets=None))]
    fn evaluate_native(
        &self,
        py: Python<'_>,
        episodes: usize,
        seed: Option<u64>,
        sets: Option<Vec<(String, f64)>>,
    ) -> PyResult<String> {
        self.check_episodes(episodes)?;
        let mut env = self.config.env.clone();
        rs_train::checkpoint_eval::apply_sets(&mut env, &sets.unwrap_or_default())
            .map_err(|e| cli_error(e.into()))?;
        let seed = seed.unwrap_or(self.config.eval_seed);
        let envs = (0..self.config.agents.len())
            .map(|_| rs_envs::EnvSpec::make(&env))
            .collect();
        let returns = self.run_test(py, envs, episodes, seed)?;
        let ckpt = self.checkpoint.clone().unwrap_or_default();
        let mut config = self.config.clone();
        config.env = env;
        let report = rs_train::checkpoint_eval::report(&config, &returns, episodes, seed, &ckpt);
        serde_json::to_string(&report).map_err(|e| value_error(e.to_string()))
    }

    /// The test of every agent in its own Python environment (`envs[k]` for agent k): the
    /// returns and statistics as JSON (`returns`, `per_agent`, `pooled`).
    #[pyo3(signature = (envs, episodes, seed))]
    fn evaluate_python(
        &self,
        py: Python<'_>,
        envs: Vec<Py<PyAny>>,
        episodes: usize,
        seed: u64,
    ) -> PyResult<String> {
        self.check_episodes(episodes)?;
        let p = self.config.agents.len();
        if envs.len() != p {
            return Err(value_error(format!(
                "{} environments for {p} agents",
                envs.len()
            )));
        }
        let (d, n) = (self.observation_size(), self.num_actions());
        let failure = Failure::default();
        let envs = envs
            .into_iter()
            .enumerate()
            .map(|(k, e)| Box::new(PyEnv::new(e, k, d, n, failure.clone())) as Box<dyn Env + Send>)
            .collect();
        let result = self.run_test(py, envs, episodes, seed);
        if let Some(e) = failure.take() {
            return Err(e);
        }
        let eval = rs_agent::Evaluation::of(result?).map_err(env_error)?;
        serde_json::to_string(&eval).map_err(|e| value_error(e.to_string()))
    }

    /// The run's `config.json`, as JSON.
    fn config_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.config).map_err(|e| value_error(e.to_string()))
    }

    /// Number of agents.
    #[getter]
    fn agents(&self) -> usize {
        self.config.agents.len()
    }

    /// Length of an observation.
    #[getter]
    fn observation_size(&self) -> usize {
        self.spaces.0
    }

    /// Number of actions.
    #[getter]
    fn num_actions(&self) -> usize {
        self.spaces.1
    }
}

/// The policy of a run directory or checkpoint (its latest checkpoint, checked against the
/// run's `config.json` as `rs-train eval` checks it).
#[pyfunction]
pub fn load_policy(path: PathBuf) -> PyResult<Policy> {
    let checked = rs_train::commands::shared::checked_state(&path).map_err(cli_error)?;
    let actor = rs_train::policy::load(&checked).map_err(cli_error)?;
    let config = checked.state.payload.config.clone();
    let spaces = (config.env.observation_size(), config.env.num_actions());
    Ok(Policy::new(
        actor,
        config,
        Some(checked.ckpt.clone()),
        spaces,
    ))
}
