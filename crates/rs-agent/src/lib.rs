//! # rs-agent — the paper's learners as Burn modules, trained as populations
//!
//! Every learner trains a *population* of P independent agents as one tensor program:
//! parameters carry a leading agent dimension (weights `[P, in, out]`, biases `[P, 1, out]`),
//! each layer is a batched matmul (a fused kernel on the CPU backends: [`fused`]), the loss is
//! summed over agents, and Adam is element-wise with per-agent learning rates ([`optim`]).
//! Agent k's trajectory is the one it would have alone with its own seed; one agent is a
//! population of one.
//!
//! The plain settings come from rs-settings (no Burn), re-exported here at their old paths:
//! [`variant`] (the published code's departures), [`AgentSpec`], [`CriticLoss`],
//! [`BackendKind`], [`seeding`] (every agent's independent random streams), [`stats`] (the
//! statistics of test returns: mean, 90% interval, CVaR, VaR), [`CancelToken`].
//!
//! The modules, each importing only from those listed before it:
//!
//! - [`spec`]: episode records, errors, float-tensor helpers;
//! - [`ops`]: what the networks and the TD loss ask of a backend ([`PopulationOps`], Burn's
//!   defaults) and what a kernel is handed;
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
//! - [`backends`]: the backends compiled in, [`PopulationOps`] on each (the fused kernels on
//!   the CPU backends), the dispatch from a name to a type;
//! - [`runner`]: P environments stepped with a learner ([`runner::driver`]) and test rollouts
//!   ([`runner::evaluation`]), sharing the vectorised stepping and the shrink-to-active rule;
//! - [`checkpoint`]: Burn-native checkpoints (networks and Adam's moments as records,
//!   metadata, the learner's settings and the caller's payload in `state.json`) and a
//!   [`checkpoint::CheckpointStore`] of them (`ep-NNNNNN`, `latest`, retention);
//! - [`trainer`]: the training loop as an API — per-episode records through a callback or an
//!   iterator, a cancellation token, checkpoint and resume, the episode history;
//! - [`monitor`]: what the run's callback feeds — a [`monitor::Monitor`] (rolling means per β,
//!   a progress line), periodic evaluation and stopping at a threshold;
//! - `burn_rl` (feature `burn-rl`): the environments behind Burn's `burn_rl::Environment`;
//! - [`prelude`]: what a program that trains needs, in one `use`.
//!
//! A population trained on a user's own environment, saved, loaded again from the checkpoint
//! alone and evaluated (on whichever backend the crate's features enable, [`DefaultBackend`]):
//!
//! ```
//! use rs_agent::prelude::*;
//!
//! let env = EnvSpec::paper_cartpole(); // or any type that implements `Env`
//! let agents: Vec<AgentSpec> = (0..3).map(|s| AgentSpec::new(s, -0.01, 7e-4)).collect();
//! let device = Default::default();
//! let learner = ActorCriticConfig::new()
//!     .with_actor(MlpConfig::new().with_hidden(vec![16]))
//!     .with_critic(MlpConfig::new().with_hidden(vec![16]))
//!     .init_for::<Autodiff<DefaultBackend>>(&agents, &*env.make(), &device);
//! let mut trainer = Trainer::new(learner, boxed_envs(agents.iter().map(|_| env.make())), 3)?;
//! trainer.run(|_, episodes| {
//!     for e in episodes {
//!         assert!(e.terminated || e.truncated);
//!     }
//! })?;
//! let dir = tempfile::tempdir()?;
//! trainer.save(&dir.path().join("ckpt"))?;
//! let loaded = Trainer::<Autodiff<DefaultBackend>>::load(
//!     &dir.path().join("ckpt"),
//!     boxed_envs(agents.iter().map(|_| env.make())),
//!     &device,
//! )?;
//! assert_eq!(loaded.episodes_range(), (3, 3));
//! let eval = evaluate_policy(&loaded.policy(), boxed_envs((0..3).map(|_| env.make())), &[0, 1, 2], 2, 7)?;
//! assert_eq!(eval.per_agent.len(), 3);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The mathematics and its departures from the paper are in `docs/algorithm.md` (in this repository).

pub mod any_learner;
pub mod backends;
#[cfg(feature = "burn-rl")]
pub mod burn_rl;
pub mod checkpoint;
pub mod fused;
pub mod learner;
pub mod monitor;
pub mod nn;
pub mod ops;
pub mod optim;
pub mod reference;
pub mod reinforce;
pub mod runner;
pub mod spec;
pub mod td;
pub mod trainer;

/// The Burn this crate is built on (0.21), with the backends its features enable: depend on
/// `rs_agent::burn` rather than a second copy of `burn`.
pub use burn;

/// The plain settings (agents, variants, critic loss, backend names, seeds, statistics), in
/// rs-settings so that files naming them are read without Burn; here at their old paths.
pub use rs_settings::{seeding, stats, variant};

pub use any_learner::{AnyLearner, Pending};
pub use checkpoint::{
    CheckpointError, CheckpointLearner, CheckpointStore, LearnerSettings, Retention,
};
pub use learner::{PopulationLearner, Transitions, UpdateStats};
pub use nn::{Actor, Critic, MlpConfig, PopulationMlp};
pub use optim::{AdamSnapshot, PopulationAdam, PopulationAdamConfig};
pub use reinforce::{Reinforce, ReinforceConfig};
pub use rs_envs::{EnvKind, EnvSpec};
pub use runner::driver::{AgentProgress, DriverState, PopulationDriver};
pub use runner::evaluation::{EvalConfig, Evaluation, evaluate_envs, evaluate_policy};
pub use spec::{AgentError, AgentSpec, EpisodeRecord, float_options, float_tensor};
pub use td::{ActorCritic, ActorCriticConfig, CriticLoss, LossPath, Targets, TdBatch};
pub use trainer::{CancelToken, Outcome, StepControl, Trainer, TrainerConfig};

#[cfg(any(feature = "ndarray", feature = "flex", feature = "wgpu"))]
pub use backends::DefaultBackend;
pub use backends::{BackendKind, PopulationBackend, PopulationOps, RunOn, WithBackend};

/// What a program that trains, saves, loads and evaluates populations needs, in one `use`:
/// the environment trait and its types (no second dependency on `rs-envs`), the learners'
/// configs, the trainer, checkpoints, evaluation, and the backends the features enable.
pub mod prelude {
    pub use crate::backends::{BackendKind, PopulationBackend, PopulationOps, RunOn};
    pub use crate::burn::backend::Autodiff;
    #[cfg(feature = "flex")]
    pub use crate::burn::backend::Flex;
    #[cfg(feature = "ndarray")]
    pub use crate::burn::backend::NdArray;
    /// A backend's device (`Device<Autodiff<DefaultBackend>>`), without naming `burn::tensor`.
    pub use crate::burn::tensor::Device;
    pub use crate::checkpoint::{
        CheckpointError, CheckpointLearner, CheckpointStore, LearnerSettings, Retention,
    };
    pub use crate::monitor::{EvalCallback, Monitor, StopOnThreshold};
    pub use crate::runner::evaluation::{EvalConfig, Evaluation, evaluate_envs, evaluate_policy};
    pub use crate::stats::Summary;
    pub use crate::trainer::{CancelToken, Outcome, Trainer, TrainerConfig};
    pub use crate::variant::{AuthorsStopping, CriticSpace, StopRule};
    pub use crate::{
        Actor, ActorCritic, ActorCriticConfig, AgentError, AgentSpec, AnyLearner, EpisodeRecord,
        MlpConfig, PopulationAdamConfig, PopulationLearner, ReinforceConfig, Variant,
    };
    #[cfg(any(feature = "ndarray", feature = "flex", feature = "wgpu"))]
    pub use crate::{DefaultBackend, DefaultTrainer};
    pub use rs_envs::{
        Env, EnvCheckError, EnvError, EnvReport, EnvSpec, NumpyRng, Observation, SavedEnv, Step,
        boxed, boxed_envs, check_env,
    };
    /// serde's derives, for a user's environment that saves itself ([`SavedEnv`]): with
    /// `#[serde(crate = "rs_agent::serde")]` it needs no serde dependency of its own.
    pub use serde::{Deserialize, Serialize};
}

/// serde, as this crate uses it (see [`prelude`]).
pub use serde;

/// A [`Trainer`] on [`DefaultBackend`] with autodiff, of either learner ([`AnyLearner`]): the
/// type [`Trainer::load`] gives there, named without a turbofish.
#[cfg(any(feature = "ndarray", feature = "flex", feature = "wgpu"))]
pub type DefaultTrainer = Trainer<burn::backend::Autodiff<DefaultBackend>>;

// The code of the README, of docs/learners.md and of this crate's README, compiled and run by
// `cargo test --doc`: an example there that does not compile fails the tests.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
struct ReadmeDoctests;
#[cfg(doctest)]
#[doc = include_str!("../../../docs/learners.md")]
struct LearnersDoctests;
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct CrateReadmeDoctests;
pub use variant::{CriticSpace, SignRule, TerminalValue, Variant};
