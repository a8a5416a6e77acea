//! # rs-agent — the paper's learners as Burn modules, trained as populations
//!
//! Every learner trains a *population* of P independent agents as one tensor program:
//! parameters carry a leading agent dimension (weights `[P, in, out]`, biases `[P, 1, out]`),
//! each layer is a batched matmul (a fused kernel on the CPU backends: [`fused`]), the loss is
//! summed over agents, and Adam is element-wise with per-agent learning rates ([`optim`]).
//! Agent k's trajectory is the one it would have alone with its own seed; one agent is a
//! population of one.
//!
//! The modules, each importing only from those listed before it:
//!
//! - [`variant`]: the published code's departures, as settings;
//! - [`spec`]: an agent's settings, episode records, errors, float-tensor helpers;
//! - [`seeding`]: every agent's independent random streams;
//! - [`fused`]: the networks' hot operations (the population layer, the log-softmax) as fused
//!   host kernels on the CPU backends, each one autodiff node with the bits of Burn's own;
//! - [`nn`]: population networks — the actor π_θ and the critic;
//! - [`optim`]: per-agent Adam over a population's parameters;
//! - [`learner`]: what the runners need of a learner (the trait, a step's transitions, an
//!   update's numbers);
//! - [`td`]: the TD actor-critic — [`td::neutral`] (paper eq. 9), [`td::exponential`]
//!   (eq. 19, log-space critic), [`td::authors`] (the published code's departures, each
//!   selectable), and the population learner that combines them;
//! - [`reinforce`]: risk-sensitive REINFORCE (eq. 14), with or without a critic baseline;
//! - [`any_learner`]: either learner behind one type, for programs that choose at run time;
//! - [`mod@reference`]: the same update written by hand without Burn (the speed limit, and a
//!   second implementation for the tests);
//! - [`runner`]: P environments stepped with a learner ([`runner::driver`]) and test rollouts
//!   ([`runner::evaluation`]), sharing the vectorised stepping and the shrink-to-active rule;
//! - [`checkpoint`]: Burn-native checkpoints (networks and Adam's moments as records,
//!   metadata in `state.json`);
//! - [`trainer`]: the training loop as an API — per-episode records through a callback or an
//!   iterator, a cancellation token, checkpoint and resume;
//! - `burn_rl` (feature `burn-rl`): the environments behind Burn's `burn_rl::Environment`.
//!
//! The mathematics and its departures from the paper are in `docs/algorithm.md` (in this repository).

pub mod any_learner;
#[cfg(feature = "burn-rl")]
pub mod burn_rl;
pub mod checkpoint;
pub mod fused;
pub mod learner;
pub mod nn;
pub mod optim;
pub mod reference;
pub mod reinforce;
pub mod runner;
pub mod seeding;
pub mod spec;
pub mod td;
pub mod trainer;
pub mod variant;

/// The Burn this crate is built on (0.21), with the backends its features enable: depend on
/// `rs_agent::burn` rather than a second copy of `burn`.
pub use burn;

pub use any_learner::{Learner, Pending};
pub use learner::{PopulationLearner, Transitions, UpdateStats};
pub use nn::{Actor, Critic, MlpConfig, PopulationMlp};
pub use optim::{AdamSnapshot, PopulationAdam, PopulationAdamConfig};
pub use reinforce::{Reinforce, ReinforceConfig};
pub use rs_envs::{EnvKind, EnvSpec};
pub use runner::driver::{AgentProgress, DriverState, PopulationDriver};
pub use spec::{AgentError, AgentSpec, EpisodeRecord, float_options, float_tensor};
pub use td::{ActorCritic, ActorCriticConfig, CriticLoss, TdBatch};
pub use trainer::{CancelToken, Outcome, Trainer, TrainerConfig};
pub use variant::{CriticSpace, SignRule, TerminalValue, Variant};
