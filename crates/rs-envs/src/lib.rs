//! # rs-envs — Gymnasium's Cart-Pole and Acrobot in pure Rust, bit for bit
//!
//! [`CartPole`] and [`Acrobot`] reproduce Gymnasium 1.4's `CartPole-v1` and `Acrobot-v1`
//! (wrapped in `TimeLimit`) exactly: every f64 state bit, every f32 observation bit, every
//! reward and both episode-end flags, for every seed, including changed physical constants,
//! the semi-implicit integrator and the Sutton–Barto reward. The golden trajectories in
//! `tests/data/` (recorded from the real Gymnasium) check it: `cargo test --release -p rs-envs --test it golden`.
//!
//! Acrobot's *reset* observation needs numpy's own float32 SIMD sine and cosine (f64
//! trigonometry rounded to f32 is one ulp off on ~0.2% of seeds); [`f32trig`] reproduces them,
//! so that observation is exact too (on x86-64 with FMA, the machine the goldens come from).
//!
//! The crate knows nothing of Burn or of learning: it is the environment layer that
//! `rs-agent` drives.
//!
//! ```
//! use rs_envs::{CartPole, CartPoleConfig, Env};
//!
//! let mut env = CartPole::new(CartPoleConfig::default());
//! let obs = env.reset(Some(0));
//! assert_eq!(obs.len(), 4);
//! let step = env.step(1).unwrap();
//! assert_eq!(step.reward, 1.0);
//! assert!(!step.terminated && !step.truncated);
//! ```

/// The largest count (steps, updates, episodes) a saved state may hold: far beyond any run
/// (2^62 steps), so a larger one can only be damage, and a run continuing from one below it
/// cannot overflow a 64-bit counter.
pub const COUNTER_LIMIT: u64 = 1 << 62;

pub mod acrobot;
pub mod cartpole;
pub mod check;
pub mod f32trig;
pub mod onehot;
#[cfg(feature = "render")]
pub mod render;
pub mod rng;
pub mod spec;
pub mod tabular;

pub use acrobot::{Acrobot, AcrobotConfig, AcrobotDynamics};
pub use cartpole::{CartPole, CartPoleConfig, Integrator};
pub use check::{EnvCheckError, EnvReport, check_env};
pub use rng::NumpyRng;
pub use spec::{EnvKind, EnvSpec};

/// serde_json, whose map holds a [`SavedEnv`]'s fields.
pub use serde_json;

use std::fmt;
use std::ops::Deref;

/// Observations of at most this many values are stored inline, without an allocation per
/// step (both environments of this crate: Cart-Pole's 4, Acrobot's 6).
pub const INLINE_OBS: usize = 8;

/// An observation: any number of f32 values, inline up to [`INLINE_OBS`], on the heap beyond.
///
/// Dereferences to `&[f32]`.
#[derive(Clone, PartialEq)]
pub struct Observation(Repr);

#[derive(Clone, PartialEq)]
enum Repr {
    Inline { data: [f32; INLINE_OBS], len: u8 },
    Heap(Vec<f32>),
}

impl Observation {
    /// An observation holding `values`.
    pub fn from_slice(values: &[f32]) -> Self {
        if values.len() <= INLINE_OBS {
            let mut data = [0.0; INLINE_OBS];
            data[..values.len()].copy_from_slice(values);
            Observation(Repr::Inline {
                data,
                len: values.len() as u8,
            })
        } else {
            Observation(Repr::Heap(values.to_vec()))
        }
    }

    /// The values as a slice.
    pub fn as_slice(&self) -> &[f32] {
        match &self.0 {
            Repr::Inline { data, len } => &data[..usize::from(*len)],
            Repr::Heap(v) => v,
        }
    }
}

impl From<Vec<f32>> for Observation {
    fn from(values: Vec<f32>) -> Self {
        if values.len() <= INLINE_OBS {
            Observation::from_slice(&values)
        } else {
            Observation(Repr::Heap(values))
        }
    }
}

impl Deref for Observation {
    type Target = [f32];
    fn deref(&self) -> &[f32] {
        self.as_slice()
    }
}

impl fmt::Debug for Observation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.as_slice()).finish()
    }
}

/// What one call of [`Env::step`] returns, as Gymnasium's `(obs, reward, terminated, truncated)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The observation after the step (f32, as Gymnasium returns it).
    pub observation: Observation,
    /// The reward for the step (a Python float in Gymnasium, so f64 here).
    pub reward: f64,
    /// The MDP reached a terminal state (the pole fell; the Acrobot reached the goal).
    pub terminated: bool,
    /// The time limit cut the episode (`TimeLimit`: the step count reached
    /// `max_episode_steps`). The state is *not* terminal; a learner should bootstrap from it.
    pub truncated: bool,
}

/// Errors an environment reports instead of panicking.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvError {
    /// `step` was called before the first `reset` (Gymnasium's `ResetNeeded`).
    #[error("step() called before reset()")]
    ResetNeeded,
    /// The action is not in `0..num_actions`.
    #[error("invalid action {action}: this environment takes actions 0..{num_actions}")]
    InvalidAction {
        /// The action passed.
        action: usize,
        /// The number of actions of the environment.
        num_actions: usize,
    },
    /// The environment cannot be saved ([`Env::save`] returns `None`) or restored.
    #[error(
        "this environment cannot be saved or restored (it does not implement Env::save and Env::restore)"
    )]
    Unsaveable,
    /// A saved environment that cannot become this one.
    #[error("cannot restore a saved environment into `{env}`: {reason}")]
    Restore {
        /// The environment restored into.
        env: String,
        /// Why it cannot be restored.
        reason: String,
    },
    /// `set_state` was given a state of the wrong length.
    #[error("state has {got} values, the environment's state has {expected}")]
    StateLength {
        /// The length passed.
        got: usize,
        /// The length of the environment's state.
        expected: usize,
    },
    /// Reset bounds with `low > high` (or not finite).
    #[error("invalid reset bounds: low {low} must be <= high {high}, both finite")]
    InvalidBounds {
        /// The lower bound.
        low: f64,
        /// The upper bound.
        high: f64,
    },
    /// A physical constant that does not exist.
    #[error("unknown parameter '{name}' (known: {known})")]
    UnknownParameter {
        /// The name given.
        name: String,
        /// The names this environment knows, comma-separated.
        known: String,
    },
    /// A physical constant set to a value it cannot take.
    #[error("invalid value {} for '{name}': {reason}", short_number(*value))]
    InvalidParameter {
        /// The parameter.
        name: String,
        /// The value given.
        value: f64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// What an environment gave cannot be used: an observation of another length than the
    /// policy's, a NaN or infinite observation or reward (said in full, with the agent).
    #[error("{0}")]
    BadOutput(String),
    /// A request that cannot be served as asked (no agents to test, no episodes), said in
    /// full.
    #[error("{0}")]
    Invalid(String),
}

/// A number for a message: as Rust prints it where that is short (0 and magnitudes from 1e-4 to
/// 1e15), in scientific notation otherwise, so that `1e-320` is not printed with 320 digits.
pub fn short_number(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e15).contains(&x.abs()) {
        x.to_string()
    } else {
        format!("{x:e}")
    }
}

/// A Gymnasium-style environment with a discrete action space.
///
/// Semantics follow `gym.make(id)` (the `TimeLimit` and `OrderEnforcing` wrappers included):
/// `step` before `reset` is [`EnvError::ResetNeeded`]; `truncated` is true on the step where the
/// episode's step count reaches the configured `max_episode_steps` and on every step after it;
/// stepping after termination is allowed and behaves as Gymnasium's bare environment does.
pub trait Env {
    /// Length of the observation vector.
    fn observation_size(&self) -> usize;
    /// Number of discrete actions (`Discrete(n)`).
    fn num_actions(&self) -> usize;
    /// Which built-in environment this is, `None` for any other (what settings made for the
    /// built-in environments, such as the published code's stopping rules, are chosen by).
    /// Default `None`.
    fn kind(&self) -> Option<EnvKind> {
        None
    }
    /// Start a new episode and return its first observation.
    ///
    /// `Some(seed)` re-seeds the environment's generator exactly as `env.reset(seed=seed)` does
    /// (numpy `SeedSequence` → `PCG64`); `None` continues the current generator. On an
    /// environment that was never seeded, `None` seeds with 0: Gymnasium would draw OS
    /// entropy, but here every random choice flows from a seed.
    fn reset(&mut self, seed: Option<u64>) -> Observation;
    /// Advance one time step with `action` in `0..num_actions()`.
    fn step(&mut self, action: usize) -> Result<Step, EnvError>;
    /// The internal f64 state (Cart-Pole: x, ẋ, θ, θ̇; Acrobot: θ1, θ2, θ̇1, θ̇2).
    fn state(&self) -> Vec<f64>;
    /// Replace the internal state (as assigning `env.unwrapped.state` in Python). The step
    /// counter and the episode's other bookkeeping are left as they are.
    fn set_state(&mut self, state: &[f64]) -> Result<(), EnvError>;
    /// The observation of the current state.
    fn observation(&self) -> Observation;
    /// The smallest and the largest reward a step can give, where they are known (Cart-Pole:
    /// 0 and 1, or −1 and 0 with the Sutton–Barto reward; Acrobot: −1 and 0). Default `None`:
    /// unknown. [`check_env`] holds an environment's rewards to its bounds.
    fn reward_bounds(&self) -> Option<(f64, f64)> {
        None
    }
    /// A serialisable copy of the whole environment (constants, state, generator, counters),
    /// from which [`Env::restore`] continues bit for bit; `None` for environments that cannot
    /// be saved (the default). A user environment that derives `serde::Serialize` returns
    /// `SavedEnv::of("name", self).ok()`.
    fn save(&self) -> Option<SavedEnv> {
        None
    }
    /// Become the environment `saved` describes (one [`Env::save`] returned, perhaps in
    /// another process), refusing a saved environment of another kind or other constants
    /// than this one's: a checkpoint resumes into fresh environments of the run's own
    /// settings. A user environment that derives `serde::Deserialize` writes
    /// `*self = saved.into_env("name")?; Ok(())`. Default: [`EnvError::Unsaveable`].
    fn restore(&mut self, saved: SavedEnv) -> Result<(), EnvError> {
        let _ = saved;
        Err(EnvError::Unsaveable)
    }
}

/// `env` as the boxed trait object populations are built from.
pub fn boxed<E: Env + Send + 'static>(env: E) -> Box<dyn Env + Send> {
    Box::new(env)
}

/// An environment, or a box of one, as a `Box<dyn Env + Send>` (see [`boxed_envs`]).
pub trait IntoBoxedEnv {
    /// The box.
    fn into_boxed(self) -> Box<dyn Env + Send>;
}

impl<E: Env + Send + 'static> IntoBoxedEnv for E {
    fn into_boxed(self) -> Box<dyn Env + Send> {
        Box::new(self)
    }
}

impl IntoBoxedEnv for Box<dyn Env + Send> {
    fn into_boxed(self) -> Box<dyn Env + Send> {
        self
    }
}

/// Environments (values of a type that implements [`Env`], or boxes already, e.g. from
/// [`EnvSpec::make`]) as the `Vec<Box<dyn Env + Send>>` a population takes, one per agent.
pub fn boxed_envs<E: IntoBoxedEnv>(envs: impl IntoIterator<Item = E>) -> Vec<Box<dyn Env + Send>> {
    envs.into_iter().map(IntoBoxedEnv::into_boxed).collect()
}

/// A saved environment, for checkpoints: its name and its whole state as the fields of one
/// JSON object (`{"env": "cartpole", "config": …, "state": […], "rng": …}`), so that any
/// environment that implements serde can be saved, and a checkpoint names what it holds.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SavedEnv {
    /// The environment's name: `cartpole`, `acrobot`, or a user environment's own.
    pub env: String,
    /// The environment's serde fields.
    #[serde(flatten)]
    pub fields: serde_json::Map<String, serde_json::Value>,
}

impl SavedEnv {
    /// Save `env` (any type that serializes to a struct, its fields beside `"env"`) under
    /// `name`.
    pub fn of<T: serde::Serialize>(name: &str, env: &T) -> Result<Self, EnvError> {
        let bad = |reason: String| EnvError::Restore {
            env: name.to_string(),
            reason,
        };
        match serde_json::to_value(env).map_err(|e| bad(e.to_string()))? {
            serde_json::Value::Object(mut fields) => {
                if fields.remove("env").is_some() {
                    return Err(bad(
                        "a saved environment cannot have a field named `env`".into()
                    ));
                }
                Ok(SavedEnv {
                    env: name.to_string(),
                    fields,
                })
            }
            _ => Err(bad("a saved environment must serialize to a struct".into())),
        }
    }

    /// The environment `self` holds, if it is one named `name`.
    pub fn into_env<T: serde::de::DeserializeOwned>(self, name: &str) -> Result<T, EnvError> {
        if self.env != name {
            return Err(EnvError::Restore {
                env: name.to_string(),
                reason: format!("it is a `{}` environment, not `{name}`", self.env),
            });
        }
        serde_json::from_value(serde_json::Value::Object(self.fields)).map_err(|e| {
            EnvError::Restore {
                env: name.to_string(),
                reason: format!("its saved fields do not parse: {e}"),
            }
        })
    }
}

/// Restore a built-in environment of type `T` named `name` into `target`, after `check`
/// (the saved one against `target`'s constants).
fn restore_checked<T: serde::de::DeserializeOwned>(
    target: &mut T,
    saved: SavedEnv,
    name: &str,
    check: impl FnOnce(&T, &T) -> Result<(), String>,
) -> Result<(), EnvError> {
    let env: T = saved.into_env(name)?;
    check(&env, target).map_err(|reason| EnvError::Restore {
        env: name.to_string(),
        reason,
    })?;
    *target = env;
    Ok(())
}

/// Steps since the last reset and the time limit, as Gymnasium's `TimeLimit` wrapper keeps them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
struct TimeLimit {
    elapsed: u32,
    max: Option<u32>,
}

impl TimeLimit {
    fn new(max: Option<u32>) -> Self {
        TimeLimit { elapsed: 0, max }
    }

    /// Count a step; true when the limit is reached (and on every later step).
    fn tick(&mut self) -> bool {
        self.elapsed = self.elapsed.saturating_add(1);
        self.max.is_some_and(|m| self.elapsed >= m)
    }
}

/// The generator for a reset: a fresh one for `Some(seed)`, the current one for `None`.
fn reseed(rng: &mut Option<NumpyRng>, seed: Option<u64>) -> &mut NumpyRng {
    match seed {
        Some(s) => rng.insert(NumpyRng::from_seed(s)),
        None => rng.get_or_insert_with(|| NumpyRng::from_seed(0)),
    }
}

fn check_bounds(low: f64, high: f64) -> Result<(), EnvError> {
    if low.is_finite() && high.is_finite() && low <= high {
        Ok(())
    } else {
        Err(EnvError::InvalidBounds { low, high })
    }
}

fn check_state_len(state: &[f64], expected: usize) -> Result<(), EnvError> {
    if state.len() == expected {
        Ok(())
    } else {
        Err(EnvError::StateLength {
            got: state.len(),
            expected,
        })
    }
}

/// Checks shared by every `set_param`: the value is finite, and positive where `positive`.
/// The largest magnitude a physical constant may be set to. The built-in constants are all
/// between 0.001 and 10 in SI units; past 1e6 the dynamics' products (mass × length × angular
/// velocity², force / mass) leave the range of f64 within a few steps.
pub const MAX_PARAM: f64 = 1e6;
/// The smallest value a positive constant may be set to (masses, lengths, time steps).
pub const MIN_POSITIVE_PARAM: f64 = 1e-6;

/// A time limit given as a float: a positive whole number that fits in u32.
fn steps_param(name: &str, value: f64) -> Result<u32, EnvError> {
    if value.fract() == 0.0 && value >= 1.0 && value <= f64::from(u32::MAX) {
        Ok(value as u32)
    } else {
        Err(EnvError::InvalidParameter {
            name: name.to_string(),
            value,
            reason: "must be a positive whole number of steps",
        })
    }
}

fn check_param(name: &str, value: f64, positive: bool) -> Result<(), EnvError> {
    let reason = if !value.is_finite() {
        "must be finite"
    } else if positive && value <= 0.0 {
        "must be positive"
    } else if value.abs() > MAX_PARAM {
        "is not physical: at most 1e6 in magnitude (larger constants overflow the dynamics)"
    } else if positive && value < MIN_POSITIVE_PARAM {
        "is not physical: a positive constant must be at least 1e-6 (smaller ones overflow the dynamics)"
    } else {
        return Ok(());
    };
    Err(EnvError::InvalidParameter {
        name: name.to_string(),
        value,
        reason,
    })
}
