//! One native environment for Python: rs-envs' Cart-Pole or Acrobot, whose observations,
//! rewards and episode ends are Gymnasium 1.4's bit for bit.

use crate::errors::{env_error, value_error};
use numpy::{PyArray1, PyArray3, PyArrayMethods};
use pyo3::prelude::*;
use rs_envs::{Acrobot, CartPole, Env, EnvKind, EnvSpec};
use std::collections::HashMap;

/// A built-in environment, by value (no box: the vector form keeps them side by side).
pub enum Native {
    /// Cart-Pole.
    CartPole(CartPole),
    /// Acrobot.
    Acrobot(Acrobot),
}

impl Native {
    /// The environment `spec` describes.
    pub fn new(spec: &EnvSpec) -> Self {
        match spec {
            EnvSpec::Cartpole(c) => Native::CartPole(CartPole::new(c.clone())),
            EnvSpec::Acrobot(c) => Native::Acrobot(Acrobot::new(c.clone())),
        }
    }

    /// As the [`Env`] it is.
    pub fn env(&mut self) -> &mut dyn Env {
        match self {
            Native::CartPole(e) => e,
            Native::Acrobot(e) => e,
        }
    }

    /// A reset, with Gymnasium's `options={"low": …, "high": …}` bounds where given.
    pub fn reset(
        &mut self,
        seed: Option<u64>,
        bounds: Option<(f64, f64)>,
    ) -> Result<rs_envs::Observation, rs_envs::EnvError> {
        match (self, bounds) {
            (Native::CartPole(e), Some((lo, hi))) => e.reset_with_bounds(seed, lo, hi),
            (Native::Acrobot(e), Some((lo, hi))) => e.reset_with_bounds(seed, lo, hi),
            (n, None) => Ok(n.env().reset(seed)),
        }
    }
}

/// The environment `name` (`cartpole` or `acrobot`) with Gymnasium's constants, changed by
/// `params` (the names of `param_names(name)`, as `rs-train --set` takes them), the time limit
/// `max_episode_steps` (`None`: none, as Gymnasium's bare environment) and the Sutton–Barto
/// reward where asked.
pub fn spec_of(
    name: &str,
    params: Option<HashMap<String, f64>>,
    max_episode_steps: Option<u32>,
    sutton_barto_reward: bool,
) -> PyResult<EnvSpec> {
    let mut spec = match name {
        "cartpole" => EnvSpec::Cartpole(rs_envs::CartPoleConfig::v1()),
        "acrobot" => EnvSpec::Acrobot(rs_envs::AcrobotConfig::default()),
        other => {
            return Err(value_error(format!(
                "unknown environment {other:?}: exptd's native environments are \"cartpole\" and \"acrobot\""
            )));
        }
    };
    let mut params: Vec<(String, f64)> = params.unwrap_or_default().into_iter().collect();
    // polemass_length after length and masspole, whatever order the caller's dict had.
    params.sort_by_key(|(k, _)| k == "polemass_length");
    if params.iter().any(|(k, _)| k == "max_episode_steps") {
        return Err(value_error(
            "give the time limit as max_episode_steps, not among the constants",
        ));
    }
    for (k, v) in params {
        spec.set_param(&k, v).map_err(env_error)?;
    }
    if max_episode_steps == Some(0) {
        return Err(value_error(
            "max_episode_steps must be at least 1 (None: no time limit)",
        ));
    }
    match &mut spec {
        EnvSpec::Cartpole(c) => c.max_episode_steps = max_episode_steps,
        EnvSpec::Acrobot(c) => c.max_episode_steps = max_episode_steps,
    }
    if sutton_barto_reward {
        match &mut spec {
            EnvSpec::Cartpole(c) => c.sutton_barto_reward = true,
            EnvSpec::Acrobot(_) => {
                return Err(value_error(
                    "sutton_barto_reward is Cart-Pole's; Acrobot has no such reward",
                ));
            }
        }
    }
    Ok(spec)
}

/// The constants `NativeEnv(name, params)` takes for environment `name`.
#[pyfunction]
pub fn param_names(name: &str) -> PyResult<Vec<&'static str>> {
    match name {
        "cartpole" => Ok(rs_envs::CartPoleConfig::PARAMS.to_vec()),
        "acrobot" => Ok(rs_envs::AcrobotConfig::PARAMS.to_vec()),
        other => Err(value_error(format!(
            "unknown environment {other:?}: exptd's native environments are \"cartpole\" and \"acrobot\""
        ))),
    }
}

/// `reset` bounds as Gymnasium's `options` give them.
pub fn bounds(low: Option<f64>, high: Option<f64>, default: (f64, f64)) -> Option<(f64, f64)> {
    match (low, high) {
        (None, None) => None,
        (l, h) => Some((l.unwrap_or(default.0), h.unwrap_or(default.1))),
    }
}

/// The default reset bounds of `kind` (Gymnasium's).
pub fn default_bounds(kind: EnvKind) -> (f64, f64) {
    match kind {
        EnvKind::Cartpole => CartPole::RESET_BOUNDS,
        EnvKind::Acrobot => Acrobot::RESET_BOUNDS,
    }
}

/// A picture of `spec` at `state` as a `(height, width, 3)` `uint8` array.
pub fn frame<'py>(
    py: Python<'py>,
    spec: &EnvSpec,
    state: &[f64],
    size: Option<(u32, u32)>,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let f = rs_envs::render::draw(spec, state, size).map_err(env_error)?;
    let (h, w) = (f.height as usize, f.width as usize);
    PyArray1::from_vec(py, f.rgb).reshape([h, w, 3])
}

/// One Cart-Pole or Acrobot (the Python class `exptd.envs.CartPoleEnv` wraps it).
#[pyclass(module = "exptd._exptd")]
pub struct NativeEnv {
    spec: EnvSpec,
    env: Native,
}

#[pymethods]
impl NativeEnv {
    /// `NativeEnv(name, params=None, max_episode_steps=None, sutton_barto_reward=False)`.
    #[new]
    #[pyo3(signature = (name, params=None, max_episode_steps=None, sutton_barto_reward=false))]
    fn new(
        name: &str,
        params: Option<HashMap<String, f64>>,
        max_episode_steps: Option<u32>,
        sutton_barto_reward: bool,
    ) -> PyResult<Self> {
        let spec = spec_of(name, params, max_episode_steps, sutton_barto_reward)?;
        Ok(NativeEnv {
            env: Native::new(&spec),
            spec,
        })
    }

    /// Start an episode: `seed` re-seeds as Gymnasium's `reset(seed=…)` does, `None` continues
    /// the generator; `low`/`high` are Gymnasium's reset bounds. Returns the observation.
    #[pyo3(signature = (seed=None, low=None, high=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        low: Option<f64>,
        high: Option<f64>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let b = bounds(low, high, default_bounds(self.spec.kind()));
        let obs = self.env.reset(seed, b).map_err(env_error)?;
        Ok(PyArray1::from_slice(py, &obs))
    }

    /// One step: `(observation, reward, terminated, truncated)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: i64,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, bool, bool)> {
        let n = self.spec.num_actions();
        let a = usize::try_from(action)
            .ok()
            .filter(|&a| a < n)
            .ok_or_else(|| {
                value_error(format!(
                    "invalid action {action}: this environment takes actions 0..{n}"
                ))
            })?;
        let s = self.env.env().step(a).map_err(env_error)?;
        Ok((
            PyArray1::from_slice(py, &s.observation),
            s.reward,
            s.terminated,
            s.truncated,
        ))
    }

    /// The internal f64 state (Cart-Pole: x, ẋ, θ, θ̇; Acrobot: θ1, θ2, θ̇1, θ̇2).
    fn get_state(&mut self) -> Vec<f64> {
        self.env.env().state()
    }

    /// Replace the internal state (as assigning `env.unwrapped.state` in Gymnasium).
    fn set_state(&mut self, state: Vec<f64>) -> PyResult<()> {
        self.env.env().set_state(&state).map_err(env_error)
    }

    /// A picture of the current state, `(height, width, 3)` `uint8` (Gymnasium's size by
    /// default).
    #[pyo3(signature = (width=None, height=None))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        width: Option<u32>,
        height: Option<u32>,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let state = self.env.env().state();
        let (dw, dh) = rs_envs::render::default_size(self.spec.kind());
        let size = Some((width.unwrap_or(dw), height.unwrap_or(dh)));
        frame(py, &self.spec, &state, size)
    }

    /// Length of the observation.
    #[getter]
    fn observation_size(&self) -> usize {
        self.spec.observation_size()
    }

    /// Number of actions.
    #[getter]
    fn num_actions(&self) -> usize {
        self.spec.num_actions()
    }

    /// The time limit in steps (`None`: none).
    #[getter]
    fn max_episode_steps(&self) -> Option<u32> {
        self.spec.max_episode_steps()
    }
}
