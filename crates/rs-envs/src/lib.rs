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

pub mod acrobot;
pub mod cartpole;
pub mod f32trig;
pub mod onehot;
pub mod rng;
pub mod spec;
pub mod tabular;

pub use acrobot::{Acrobot, AcrobotConfig, AcrobotDynamics};
pub use cartpole::{CartPole, CartPoleConfig, Integrator};
pub use rng::NumpyRng;
pub use spec::{EnvKind, EnvSpec};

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
    /// True when no reward is positive (Acrobot's −1 per step): the published code's sign
    /// rule (`rs_agent::variant::SignRule::AbsBeta`) depends on it. Default false.
    fn negative_rewards(&self) -> bool {
        false
    }
    /// A serialisable copy of the whole environment (constants, state, generator, counters),
    /// from which [`EnvSnapshot::restore`] continues bit for bit; `None` for environments that
    /// cannot be saved.
    fn snapshot(&self) -> Option<EnvSnapshot> {
        None
    }
}

/// A saved environment, for checkpoints.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "env", rename_all = "kebab-case")]
pub enum EnvSnapshot {
    /// A Cart-Pole.
    Cartpole(CartPole),
    /// An Acrobot.
    Acrobot(Acrobot),
}

impl EnvSnapshot {
    /// The environment's name: `cartpole` or `acrobot`.
    pub fn name(&self) -> &'static str {
        match self {
            EnvSnapshot::Cartpole(_) => "cartpole",
            EnvSnapshot::Acrobot(_) => "acrobot",
        }
    }

    /// Check a saved environment against the environment its run declares (`spec`): the same
    /// kind and constants, a finite state, a reset done. A checkpoint's environments that pass
    /// continue without any panic or silent change of physics.
    pub fn check_against(&self, spec: &crate::EnvSpec) -> Result<(), String> {
        match (self, spec) {
            (EnvSnapshot::Cartpole(e), crate::EnvSpec::Cartpole(c)) => e.check_saved(c),
            (EnvSnapshot::Acrobot(e), crate::EnvSpec::Acrobot(c)) => e.check_saved(c),
            _ => Err(format!(
                "a {} environment in a {} run",
                self.name(),
                spec.name()
            )),
        }
    }

    /// The environment again, exactly as it was saved.
    pub fn restore(self) -> Box<dyn Env + Send> {
        match self {
            EnvSnapshot::Cartpole(e) => Box::new(e),
            EnvSnapshot::Acrobot(e) => Box::new(e),
        }
    }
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
