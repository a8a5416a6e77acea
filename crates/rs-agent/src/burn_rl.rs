//! The environments behind Burn's reinforcement-learning interface, `burn_rl::Environment`
//! (feature `burn-rl`), so Burn's own RL tooling can run the bit-exact Cart-Pole and Acrobot —
//! or any [`Env`] — without a third-party port.
//!
//! `burn_rl`'s `StepResult` separates `done` (a terminal state: Gymnasium's `terminated`)
//! from `truncated` (the time limit); the reward is the environment's, unscaled.

use rs_envs::{Env, EnvSpec, Observation};

/// `burn_rl`'s interface, re-exported so no second copy of the crate is needed.
pub use ::burn_rl::{Environment, StepResult};

/// Why a [`BurnRlEnv`] cannot be built or stepped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BurnRlError {
    /// The environment's time limit is not the wrapper's `MAX_STEPS`.
    #[error(
        "the environment truncates episodes at {limit:?} steps, but this BurnRlEnv tells burn_rl \
         {max} (use BurnRlEnv::<N> with N the environment's limit)"
    )]
    StepLimit {
        /// The environment's limit (`None`: it never truncates).
        limit: Option<u32>,
        /// The wrapper's `MAX_STEPS`.
        max: usize,
    },
    /// The environment refused a step (an action outside `0..num_actions()`).
    #[error(transparent)]
    Env(#[from] rs_envs::EnvError),
}

/// An [`Env`] as a `burn_rl::Environment` whose episodes last at most `MAX_STEPS` steps
/// (200 by default: the paper's limit for Cart-Pole and Acrobot). The limit that truncates
/// episodes is the wrapped environment's own; [`BurnRlEnv::from_spec`] checks that the two
/// agree.
///
/// `burn_rl`'s `reset` takes no seed: seed the wrapped environment once when building it, as
/// Gymnasium's `env.reset(seed=…)` followed by unseeded resets.
///
/// [`BurnRlEnv::try_step`] returns an invalid action as an error. `burn_rl`'s
/// `Environment::step` cannot fail, so there an invalid action panics with the environment's
/// message.
pub struct BurnRlEnv<const MAX_STEPS: usize = 200> {
    env: Box<dyn Env + Send>,
    state: Observation,
}

impl<const MAX_STEPS: usize> BurnRlEnv<MAX_STEPS> {
    /// Wrap `env`, first reset with `seed`. Its time limit should be `MAX_STEPS` (see
    /// [`Self::from_spec`], which checks it).
    pub fn new(mut env: Box<dyn Env + Send>, seed: Option<u64>) -> Self {
        let state = env.reset(seed);
        BurnRlEnv { env, state }
    }

    /// A built-in environment of `spec`, first reset with `seed`, refused unless the spec's
    /// time limit is `MAX_STEPS` (`BurnRlEnv::<500>` for Gymnasium's own limit).
    pub fn from_spec(spec: &EnvSpec, seed: Option<u64>) -> Result<Self, BurnRlError> {
        let limit = spec.max_episode_steps();
        if limit.map(|l| l as usize) != Some(MAX_STEPS) {
            return Err(BurnRlError::StepLimit {
                limit,
                max: MAX_STEPS,
            });
        }
        Ok(Self::new(spec.make(), seed))
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &(dyn Env + Send) {
        self.env.as_ref()
    }

    /// One step, with an invalid action as an error (the state is then unchanged).
    pub fn try_step(&mut self, action: usize) -> Result<StepResult<Vec<f32>>, BurnRlError> {
        let step = self.env.step(action)?;
        self.state = step.observation;
        Ok(StepResult {
            next_state: self.state.to_vec(),
            reward: step.reward,
            done: step.terminated,
            truncated: step.truncated,
        })
    }
}

impl<const MAX_STEPS: usize> Environment for BurnRlEnv<MAX_STEPS> {
    /// The observation, `observation_size()` values.
    type State = Vec<f32>;
    /// An action in `0..num_actions()`.
    type Action = usize;

    const MAX_STEPS: usize = MAX_STEPS;

    fn state(&self) -> Vec<f32> {
        self.state.to_vec()
    }

    fn step(&mut self, action: usize) -> StepResult<Vec<f32>> {
        self.try_step(action)
            .unwrap_or_else(|e| panic!("burn_rl step: {e}"))
    }

    fn reset(&mut self) {
        self.state = self.env.reset(None);
    }
}
