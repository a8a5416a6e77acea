//! N native environments stepped together for Python: one call per batch, arrays in and out,
//! with Gymnasium 1.x's autoreset (`AutoresetMode.NEXT_STEP`, `SyncVectorEnv`'s default): the
//! step after an episode ends resets that environment (its action ignored), returning the first
//! observation of the next episode with reward 0 and both flags false.

use crate::envs::{Native, bounds, default_bounds, spec_of};
use crate::errors::{env_error, value_error};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use rs_envs::EnvSpec;
use std::collections::HashMap;

/// The largest number of environments in one vector (each holds a few hundred bytes).
const MAX_ENVS: usize = 1 << 20;

/// `(observations [N, d] f32, rewards [N] f64, terminated [N] bool, truncated [N] bool)`.
type Batch<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
);

/// N copies of one Cart-Pole or Acrobot (the Python class `exptd.envs.CartPoleVectorEnv`
/// wraps it).
#[pyclass(module = "exptd._exptd")]
pub struct NativeVectorEnv {
    spec: EnvSpec,
    envs: Vec<Native>,
    /// Environment k ended its episode on the last step: the next step resets it.
    autoreset: Vec<bool>,
    /// Environment k has been reset at least once.
    started: Vec<bool>,
}

impl NativeVectorEnv {
    fn observations<'py>(
        &mut self,
        py: Python<'py>,
        rows: Vec<f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (n, d) = (self.envs.len(), self.spec.observation_size());
        PyArray1::from_vec(py, rows).reshape([n, d])
    }
}

#[pymethods]
impl NativeVectorEnv {
    /// `NativeVectorEnv(name, num_envs, params=None, max_episode_steps=None,
    /// sutton_barto_reward=False)`.
    #[new]
    #[pyo3(signature = (name, num_envs, params=None, max_episode_steps=None, sutton_barto_reward=false))]
    fn new(
        name: &str,
        num_envs: usize,
        params: Option<HashMap<String, f64>>,
        max_episode_steps: Option<u32>,
        sutton_barto_reward: bool,
    ) -> PyResult<Self> {
        if !(1..=MAX_ENVS).contains(&num_envs) {
            return Err(value_error(format!(
                "num_envs = {num_envs}: a vector holds 1 to {MAX_ENVS} environments"
            )));
        }
        let spec = spec_of(name, params, max_episode_steps, sutton_barto_reward)?;
        Ok(NativeVectorEnv {
            envs: (0..num_envs).map(|_| Native::new(&spec)).collect(),
            autoreset: vec![false; num_envs],
            started: vec![false; num_envs],
            spec,
        })
    }

    /// Reset the environments `mask` selects (all without one): environment k with
    /// `seeds[k]` (`None` continues its generator), `low`/`high` Gymnasium's bounds. Returns
    /// every environment's observation (those not reset: their current one).
    #[pyo3(signature = (seeds=None, low=None, high=None, mask=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<Vec<Option<u64>>>,
        low: Option<f64>,
        high: Option<f64>,
        mask: Option<Vec<bool>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let n = self.envs.len();
        let seeds = seeds.unwrap_or_else(|| vec![None; n]);
        if seeds.len() != n {
            return Err(value_error(format!(
                "{} seeds for {n} environments",
                seeds.len()
            )));
        }
        let mask = mask.unwrap_or_else(|| vec![true; n]);
        if mask.len() != n {
            return Err(value_error(format!(
                "a reset mask of {} for {n} environments",
                mask.len()
            )));
        }
        if let Some(k) = (0..n).find(|&k| !mask[k] && !self.started[k]) {
            return Err(value_error(format!(
                "environment {k} was never reset: the first reset must include every environment"
            )));
        }
        let b = bounds(low, high, default_bounds(self.spec.kind()));
        let d = self.spec.observation_size();
        let mut rows = Vec::with_capacity(n * d);
        for (k, env) in self.envs.iter_mut().enumerate() {
            if mask[k] {
                rows.extend_from_slice(&env.reset(seeds[k], b).map_err(env_error)?);
                self.autoreset[k] = false;
                self.started[k] = true;
            } else {
                rows.extend_from_slice(&env.env().observation());
            }
        }
        self.observations(py, rows)
    }

    /// One step of every environment, `actions[k]` for environment k (autoreset as the module
    /// says).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<Batch<'py>> {
        let n = self.envs.len();
        let actions = actions.as_slice()?;
        if actions.len() != n {
            return Err(value_error(format!(
                "{} actions for {n} environments",
                actions.len()
            )));
        }
        let num_actions = self.spec.num_actions();
        if let Some(k) = actions
            .iter()
            .position(|&a| a < 0 || a as usize >= num_actions)
        {
            return Err(value_error(format!(
                "invalid action {} for environment {k}: this environment takes actions 0..{num_actions}",
                actions[k]
            )));
        }
        if let Some(k) = self.started.iter().position(|s| !s) {
            return Err(value_error(format!(
                "step() before reset(): environment {k} was never reset"
            )));
        }
        let d = self.spec.observation_size();
        let mut rows = Vec::with_capacity(n * d);
        let mut rewards = vec![0.0; n];
        let mut terminated = vec![false; n];
        let mut truncated = vec![false; n];
        for (k, env) in self.envs.iter_mut().enumerate() {
            if self.autoreset[k] {
                rows.extend_from_slice(&env.env().reset(None));
                self.autoreset[k] = false;
                continue;
            }
            let s = env.env().step(actions[k] as usize).map_err(env_error)?;
            rows.extend_from_slice(&s.observation);
            rewards[k] = s.reward;
            terminated[k] = s.terminated;
            truncated[k] = s.truncated;
            self.autoreset[k] = s.terminated || s.truncated;
        }
        Ok((
            self.observations(py, rows)?,
            PyArray1::from_vec(py, rewards),
            PyArray1::from_vec(py, terminated),
            PyArray1::from_vec(py, truncated),
        ))
    }

    /// A picture of environment `index`'s state, `(height, width, 3)` `uint8`.
    #[pyo3(signature = (index=0))]
    fn render<'py>(&mut self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let n = self.envs.len();
        let env = self
            .envs
            .get_mut(index)
            .ok_or_else(|| value_error(format!("no environment {index}: the vector has {n}")))?;
        let state = env.env().state();
        crate::envs::frame(py, &self.spec, &state, None)
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// Length of one observation.
    #[getter]
    fn observation_size(&self) -> usize {
        self.spec.observation_size()
    }

    /// Number of actions.
    #[getter]
    fn num_actions(&self) -> usize {
        self.spec.num_actions()
    }
}
