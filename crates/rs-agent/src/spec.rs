//! What a population is made of and what it reports: each agent's settings ([`AgentSpec`]),
//! a finished episode ([`EpisodeRecord`]), the learners' errors ([`AgentError`]), and the
//! helpers that make float tensors of a backend's own dtype.

use burn::tensor::backend::Backend;
use burn::tensor::{Element, Tensor, TensorCreationOptions, TensorData};
use serde::{Deserialize, Serialize};

/// Creation options for a float tensor of the backend's own float type.
///
/// Burn 0.21 resolves an unspecified dtype from per-device settings that backends sharing a
/// device (`NdArray<f32>` and `NdArray<f64>` on the CPU) also share; naming the dtype keeps an
/// f64 backend in f64.
pub fn float_options<B: Backend>(device: &B::Device) -> TensorCreationOptions<B> {
    (device, <B::FloatElem as Element>::dtype()).into()
}

/// A float tensor of the backend's float type from f32 values.
pub fn float_tensor<B: Backend, const D: usize>(
    values: Vec<f32>,
    shape: [usize; D],
    device: &B::Device,
) -> Tensor<B, D> {
    Tensor::from_data(
        TensorData::new(values, shape).convert::<B::FloatElem>(),
        float_options::<B>(device),
    )
}

pub use rs_settings::AgentSpec;

/// One finished training episode of one agent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Index of the agent in its population.
    pub agent: usize,
    /// 0-based episode index.
    pub episode: u64,
    /// Undiscounted return (unscaled rewards).
    pub episode_return: f64,
    /// Steps in the episode.
    pub length: u64,
    /// Mean over the episode's steps of the certainty-equivalent value of s, reward units.
    pub mean_certainty_equivalent: f64,
    /// Mean critic loss over the episode.
    pub mean_critic_loss: f64,
    /// Mean actor loss over the episode.
    pub mean_actor_loss: f64,
    /// The episode ended in a terminal state (the pole fell; the Acrobot reached the goal).
    pub terminated: bool,
    /// The time limit cut the episode (not terminal).
    pub truncated: bool,
}

impl EpisodeRecord {
    /// The record as bits, NaN included (REINFORCE's certainty equivalent is NaN, which `==`
    /// never matches): what two runs' records are compared by when they should agree bit for
    /// bit.
    pub fn bits(&self) -> [u64; 9] {
        [
            self.agent as u64,
            self.episode,
            self.episode_return.to_bits(),
            self.length,
            self.mean_certainty_equivalent.to_bits(),
            self.mean_critic_loss.to_bits(),
            self.mean_actor_loss.to_bits(),
            u64::from(self.terminated),
            u64::from(self.truncated),
        ]
    }
}

/// Errors of the learners.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AgentError {
    /// A loss was NaN or infinite: training through it would corrupt the agent.
    #[error(
        "non-finite loss for agent {agent} in episode {episode} at step {step} \
         (critic loss {critic_loss}, actor loss {actor_loss}); for large |beta|*|return| try \
         the relative critic loss or a smaller reward scale"
    )]
    NonFinite {
        /// Agent index.
        agent: usize,
        /// 0-based episode.
        episode: u64,
        /// 0-based step within the episode.
        step: u64,
        /// The critic loss.
        critic_loss: f32,
        /// The actor loss.
        actor_loss: f32,
    },
    /// The environment refused a step.
    #[error("environment error: {0}")]
    Env(#[from] rs_envs::EnvError),
    /// An environment gave what no learner can train on: an observation of another length
    /// than the learner's, a NaN or infinite observation, a NaN or infinite reward. Training
    /// through it would corrupt the agent (a NaN observation turns every first-layer weight
    /// NaN while the losses stay finite).
    #[error(
        "agent {agent}'s environment {what}: an environment must give observations of the \
         learner's length with finite values, and finite rewards"
    )]
    BadEnvironment {
        /// Agent index.
        agent: usize,
        /// What it gave, and when (`returned the reward inf at step 3 of episode 0`).
        what: String,
    },
    /// The learner and the environments do not fit together, or there is nothing to train
    /// (no agent, one environment too few, spaces that differ).
    #[error("{0}")]
    Mismatch(String),
}
