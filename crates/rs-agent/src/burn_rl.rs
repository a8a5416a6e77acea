//! The environments behind Burn's reinforcement-learning interface, `burn_rl::Environment`
//! (feature `burn-rl`), so Burn's own RL tooling can run the bit-exact Cart-Pole and Acrobot —
//! or any [`Env`] — without a third-party port.
//!
//! `burn_rl`'s `StepResult` separates `done` (a terminal state: Gymnasium's `terminated`)
//! from `truncated` (the time limit); the reward is the environment's, unscaled.

use rs_envs::{Env, Observation};

/// `burn_rl`'s interface, re-exported so no second copy of the crate is needed.
pub use ::burn_rl::{Environment, StepResult};

/// An [`Env`] as a `burn_rl::Environment` whose episodes last at most `MAX_STEPS` steps
/// (500 by default: Gymnasium's limit for `CartPole-v1` and `Acrobot-v1`). The limit that
/// truncates episodes is the wrapped environment's own (`EnvSpec::max_episode_steps`);
/// `MAX_STEPS` only tells `burn_rl` what to expect, so keep the two equal.
///
/// `burn_rl`'s `reset` takes no seed: seed the wrapped environment once with
/// [`BurnRlEnv::new`], as Gymnasium's `env.reset(seed=…)` followed by unseeded resets.
///
/// An action that is not one of the environment's is a programming error in `burn_rl`'s
/// interface (its `step` cannot fail): it panics with the environment's message.
pub struct BurnRlEnv<const MAX_STEPS: usize = 500> {
    env: Box<dyn Env + Send>,
    state: Observation,
}

impl<const MAX_STEPS: usize> BurnRlEnv<MAX_STEPS> {
    /// Wrap `env`, first reset with `seed`.
    pub fn new(mut env: Box<dyn Env + Send>, seed: Option<u64>) -> Self {
        let state = env.reset(seed);
        BurnRlEnv { env, state }
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &(dyn Env + Send) {
        self.env.as_ref()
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
        let step = self
            .env
            .step(action)
            .unwrap_or_else(|e| panic!("burn_rl step: {e}"));
        self.state = step.observation;
        StepResult {
            next_state: self.state.to_vec(),
            reward: step.reward,
            done: step.terminated,
            truncated: step.truncated,
        }
    }

    fn reset(&mut self) {
        self.state = self.env.reset(None);
    }
}
