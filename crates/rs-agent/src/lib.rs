//! # rs-agent — the paper's learners as Burn modules, trained as populations
//!
//! Every learner trains a *population* of P independent agents as one tensor program:
//! parameters carry a leading agent dimension (weights `[P, in, out]`, biases `[P, 1, out]`),
//! the forward pass is a batched matmul, the loss is summed over agents, and Adam is
//! element-wise with per-agent learning rates ([`adam`]). Agent k's trajectory is the one it
//! would have alone with its own seed; one agent is a population of one.
//!
//! - [`neutral_td`]: risk-neutral TD(0) actor-critic (paper eq. 9);
//! - [`exponential_td`]: exponential TD actor-critic (eq. 19) with a log-space critic;
//! - [`authors`]: the published code's departures, each selectable;
//! - [`actor_critic`]: the population TD learner combining them;
//! - [`reinforce`]: risk-sensitive REINFORCE (eq. 14), with or without a critic baseline;
//! - [`driver`]: P environments stepped with a population learner;
//! - [`evaluation`]: test rollouts through `module.valid()` (no autodiff graph).
//!
//! The mathematics and its departures from the paper are in `../shared/spec/algorithm.md`.

pub mod actor_critic;
pub mod adam;
pub mod authors;
pub mod driver;
pub mod env_spec;
pub mod evaluation;
pub mod exponential_td;
pub mod neutral_td;
pub mod population;
pub mod reinforce;
pub mod seeding;

pub use actor_critic::{ActorCritic, ActorCriticConfig, TdBatch, UpdateStats};
pub use adam::{PopulationAdam, PopulationAdamConfig};
pub use authors::{CriticSpace, SignRule, TerminalValue, Variant};
pub use driver::{AgentProgress, DriverState, PopulationDriver, PopulationLearner, Transitions};
pub use env_spec::EnvSpec;
pub use exponential_td::CriticLoss;
pub use population::{Actor, Critic, MlpConfig, PopulationMlp};
pub use reinforce::{Reinforce, ReinforceConfig};

use burn::tensor::backend::Backend;
use burn::tensor::{Bool, Element, Tensor, TensorCreationOptions, TensorData};
use serde::{Deserialize, Serialize};

/// Creation options for a float tensor of the backend's own float type.
///
/// Burn 0.21 resolves an unspecified dtype from per-device settings that backends sharing a
/// device (NdArray<f32> and NdArray<f64> on the CPU) also share; naming the dtype keeps an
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

/// One agent of a population: its seed, risk parameter and learning rates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AgentSpec {
    /// The agent's seed: its initial weights, action stream and environment resets.
    pub seed: u64,
    /// Risk parameter β (0 = risk-neutral learner; < 0 risk-averse; > 0 risk-seeking).
    pub beta: f64,
    /// The actor's learning rate.
    pub lr_actor: f64,
    /// The critic's learning rate.
    pub lr_critic: f64,
    /// This agent's departures from the mathematics where they differ from its learner's
    /// (`ActorCriticConfig::variant`), so that agents of several variants train as one
    /// population. Default: none (the learner's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<Variant>,
    /// This agent's reward scale where it differs from its learner's. Default: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reward_scale: Option<f64>,
    /// This agent's training episodes where they differ from its run's (read by the
    /// command line, not by the learners). Default: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episodes: Option<u64>,
}

impl AgentSpec {
    /// An agent with one learning rate for actor and critic (as in the paper).
    pub fn new(seed: u64, beta: f64, lr: f64) -> Self {
        AgentSpec {
            seed,
            beta,
            lr_actor: lr,
            lr_critic: lr,
            variant: None,
            reward_scale: None,
            episodes: None,
        }
    }

    /// Whether the agent overrides its learner's variant or reward scale.
    pub fn has_overrides(&self) -> bool {
        self.variant.is_some() || self.reward_scale.is_some()
    }
}

/// The critic's terms for a batch of transitions, every tensor `[P, N, 1]`.
#[derive(Debug, Clone)]
pub struct TdTerms<B: Backend> {
    /// The critic's loss (with gradient).
    pub critic_loss: Tensor<B, 3>,
    /// The actor's advantage (detached).
    pub advantage: Tensor<B, 3>,
    /// The certainty-equivalent value of s in (scaled) reward units (detached).
    pub certainty_equivalent: Tensor<B, 3>,
}

/// A number per agent: one shared by every agent, or a `[P, 1, 1]` column.
#[derive(Debug, Clone)]
pub enum PerAgent<B: Backend> {
    /// The same value for every agent.
    All(f64),
    /// Agent k's value in row k, `[P, 1, 1]`.
    Each(Tensor<B, 3>),
}

impl<B: Backend> PerAgent<B> {
    /// `x` with each agent's value where `mask` is true (`x` and `mask` `[P, N, 1]`).
    pub fn fill(&self, x: Tensor<B, 3>, mask: Tensor<B, 3, Bool>) -> Tensor<B, 3> {
        match self {
            PerAgent::All(v) => x.mask_fill(mask, *v),
            PerAgent::Each(column) => {
                let shape = x.dims();
                x.mask_where(mask, column.clone().expand(shape))
            }
        }
    }

    /// One value per agent: [`PerAgent::All`] when they are all equal.
    pub fn from_values(values: &[f64], device: &B::Device) -> Self {
        match values.split_first() {
            Some((&first, rest)) if rest.iter().all(|&v| v.to_bits() == first.to_bits()) => {
                PerAgent::All(first)
            }
            _ => {
                let column = values.iter().map(|&v| v as f32).collect();
                PerAgent::Each(float_tensor(column, [values.len(), 1, 1], device))
            }
        }
    }
}

impl<B: Backend> From<f64> for PerAgent<B> {
    fn from(value: f64) -> Self {
        PerAgent::All(value)
    }
}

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
}
