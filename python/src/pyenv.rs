//! A Gymnasium environment written in Python as an [`rs_envs::Env`], so that rs-agent's
//! trainer steps it like a native one: each agent its own instance, every observation and
//! reward checked. What the environment raises, or gives that cannot be used (an observation of
//! another shape, a NaN), stops the run; the trainer's error then gives way to the Python
//! exception, which [`Failure::take`] hands back.

use numpy::{PyArrayMethods, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rs_envs::{Env, EnvError, Observation, Step};
use std::sync::{Arc, Mutex};

/// The first Python exception any of a run's environments raised (shared by them).
#[derive(Clone, Default)]
pub struct Failure(Arc<Mutex<Option<PyErr>>>);

impl Failure {
    /// Keep `e` unless an earlier exception is kept.
    fn record(&self, e: PyErr) {
        let mut slot = self.0.lock().unwrap_or_else(|p| p.into_inner());
        slot.get_or_insert(e);
    }

    /// The exception kept, if any.
    pub fn take(&self) -> Option<PyErr> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).take()
    }
}

/// Agent `agent`'s instance of a Python `gymnasium.Env` with a `Discrete(num_actions)` action
/// space and a `Box` observation space of `observation_size` values.
pub struct PyEnv {
    env: Py<PyAny>,
    agent: usize,
    observation_size: usize,
    num_actions: usize,
    last: Observation,
    failure: Failure,
}

impl PyEnv {
    /// Wrap `env` (its spaces already checked by the Python side).
    pub fn new(
        env: Py<PyAny>,
        agent: usize,
        observation_size: usize,
        num_actions: usize,
        failure: Failure,
    ) -> Self {
        PyEnv {
            env,
            agent,
            observation_size,
            num_actions,
            last: Observation::from_slice(&[]),
            failure,
        }
    }

    /// `obs` as f32 values, refused unless it has the observation space's size; `action` names
    /// the call that returned it in a message (`None`: `reset()`).
    fn observation(
        &self,
        py: Python<'_>,
        obs: &Bound<'_, PyAny>,
        action: Option<usize>,
    ) -> PyResult<Observation> {
        // A flat float32 array (what a Box space of float32 gives) is read as it is; anything
        // else goes through numpy.asarray(obs, dtype=float32).ravel().
        let arr: PyReadonlyArray1<'_, f32> = match obs.extract() {
            Ok(a) => a,
            Err(_) => {
                let np = py.import("numpy")?;
                let kwargs = PyDict::new(py);
                kwargs.set_item("dtype", np.getattr("float32")?)?;
                np.call_method("asarray", (obs,), Some(&kwargs))?
                    .call_method0("ravel")?
                    .extract()?
            }
        };
        let call = || action.map_or_else(|| "reset()".to_string(), |a| format!("step({a})"));
        if arr.len() != self.observation_size {
            return Err(PyValueError::new_err(format!(
                "agent {}'s environment returned an observation of {} values from {}; its observation space has {}",
                self.agent,
                arr.len(),
                call(),
                self.observation_size
            )));
        }
        // A strided view (a column of a larger array) is copied rather than refused.
        let owned;
        let values: &[f32] = match arr.as_slice() {
            Ok(v) => v,
            Err(_) => {
                owned = arr.to_vec()?;
                &owned
            }
        };
        if let Some(v) = values.iter().find(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "agent {}'s environment returned an observation holding {v} from {}: observations must be finite",
                self.agent,
                call()
            )));
        }
        Ok(Observation::from_slice(values))
    }

    fn try_reset(&mut self, seed: Option<u64>) -> PyResult<Observation> {
        Python::attach(|py| {
            let kwargs = PyDict::new(py);
            kwargs.set_item("seed", seed)?;
            let out = self.env.bind(py).call_method("reset", (), Some(&kwargs))?;
            let (obs, _info): (Bound<'_, PyAny>, Bound<'_, PyAny>) =
                out.extract().map_err(|_| {
                    PyValueError::new_err(format!(
                        "agent {}'s environment: reset() must return (observation, info)",
                        self.agent
                    ))
                })?;
            self.observation(py, &obs, None)
        })
    }

    fn try_step(&mut self, action: usize) -> PyResult<Step> {
        Python::attach(|py| {
            let out = self.env.bind(py).call_method1("step", (action,))?;
            type Out<'py> = (Bound<'py, PyAny>, f64, bool, bool, Bound<'py, PyAny>);
            let (obs, reward, terminated, truncated, _info): Out<'_> = out.extract().map_err(|_| {
                PyValueError::new_err(format!(
                    "agent {}'s environment: step() must return (observation, reward, terminated, truncated, info) with a float reward and bool flags",
                    self.agent
                ))
            })?;
            if !reward.is_finite() {
                return Err(PyValueError::new_err(format!(
                    "agent {}'s environment returned the reward {reward} from step({action}): rewards must be finite",
                    self.agent
                )));
            }
            Ok(Step {
                observation: self.observation(py, &obs, Some(action))?,
                reward,
                terminated,
                truncated,
            })
        })
    }

    /// Keep `e` for the caller, and give the trainer an error that stops the run.
    fn fail(&self, e: PyErr) -> EnvError {
        let message = e.to_string();
        self.failure.record(e);
        EnvError::BadOutput(format!(
            "agent {}'s Python environment: {message}",
            self.agent
        ))
    }
}

impl Env for PyEnv {
    fn observation_size(&self) -> usize {
        self.observation_size
    }

    fn num_actions(&self) -> usize {
        self.num_actions
    }

    fn reset(&mut self, seed: Option<u64>) -> Observation {
        match self.try_reset(seed) {
            Ok(obs) => self.last = obs,
            Err(e) => {
                // An empty observation: the trainer refuses it (another length than the
                // policy's) and stops; the exception is the one the caller sees.
                let _ = self.fail(e);
                self.last = Observation::from_slice(&[]);
            }
        }
        self.last.clone()
    }

    fn step(&mut self, action: usize) -> Result<Step, EnvError> {
        let step = self.try_step(action).map_err(|e| self.fail(e))?;
        self.last = step.observation.clone();
        Ok(step)
    }

    fn state(&self) -> Vec<f64> {
        self.last.iter().map(|&v| f64::from(v)).collect()
    }

    fn set_state(&mut self, _state: &[f64]) -> Result<(), EnvError> {
        Err(EnvError::Invalid(
            "a Python environment's state cannot be set from exptd".into(),
        ))
    }

    fn observation(&self) -> Observation {
        self.last.clone()
    }
}
