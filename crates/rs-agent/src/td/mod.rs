//! The TD actor-critic for a population: the neutral learner (eq. 9) for agents with β = 0
//! and the exponential learner (eq. 19) for the others, in one tensor program.
//!
//! After every environment step, for each agent k (shapes `[P, 1, ·]`, one transition each):
//!
//! ```text
//! critic terms      neutral_td (β_k = 0) or exponential_td (β_k ≠ 0), see those modules
//! actor loss        −A_k · log π_k(a|s)
//! loss              Σ_k w_k · (critic loss_k + actor loss_k)      w_k = γ^t or 1 (variant)
//! ```
//!
//! then one backward pass on the summed loss and one element-wise Adam step for the actors
//! and one for the critics, each agent with its own learning rates. Agents are independent:
//! the gradient of the sum restricted to agent k's parameters is agent k's own gradient.
//!
//! Agents may differ in their variant and reward scale ([`AgentSpec::variant`],
//! [`AgentSpec::reward_scale`]): the neutral, log-space and linear-space critic terms are each
//! computed for the agents that use them and merged per agent, so agents of several variants
//! share one network architecture's tensor program.

pub mod authors;
pub mod exponential;
mod learner;
pub mod neutral;
mod settings;
pub mod terms;

pub use exponential::CriticLoss;

use crate::fused::td_loss::{TdLossStep, try_fused_td_loss};
use crate::learner::{PopulationLearner, Transitions, UpdateStats};
use crate::nn::{Actor, Critic, MlpConfig, init_actor_critic};
use crate::ops::PopulationBackend;
use crate::optim::{self, PopulationAdam, PopulationAdamConfig};
use crate::spec::{AgentError, AgentSpec, float_tensor};
use crate::variant::Variant;
use authors::{linear_exponential_td, linear_target};
use burn::config::Config;
use burn::module::AutodiffModule;
use burn::tensor::{Bool, Int, Tensor, TensorData};
use exponential::{exponential_target, exponential_td};
use neutral::{neutral_target, neutral_td};
use settings::AgentSettings;
use terms::TdTerms;

/// Everything that defines a TD actor-critic learner except the agents.
#[derive(Config, Debug, PartialEq)]
pub struct ActorCriticConfig {
    /// The actor's network. Default: one hidden layer of 64 units.
    #[config(default = "MlpConfig::new()")]
    pub actor: MlpConfig,
    /// The critic's network. Default: one hidden layer of 64 units.
    #[config(default = "MlpConfig::new()")]
    pub critic: MlpConfig,
    /// Discount factor γ. Default 0.99 (the paper).
    #[config(default = 0.99)]
    pub gamma: f64,
    /// Factor applied to rewards before learning (never to reported returns). Default 1.
    #[config(default = 1.0)]
    pub reward_scale: f64,
    /// Loss form of the exponential critic. Default [`CriticLoss::Paper`].
    #[config(default = "CriticLoss::Paper")]
    pub critic_loss: CriticLoss,
    /// V(terminal) of the neutral learner (β = 0): 0 in the mathematics; a negative constant
    /// is the failure-penalty control (the reported return is unchanged). Default 0.
    #[config(default = 0.0)]
    pub terminal_value: f64,
    /// Departures from the mathematics (the published code's behaviour). Default: none.
    #[config(default = "Variant::default()")]
    pub variant: Variant,
    /// Adam's hyper-parameters. Default PyTorch's.
    #[config(default = "PopulationAdamConfig::new()")]
    pub adam: PopulationAdamConfig,
    /// The published stopping rules' parameters for the agents whose variant stops by them
    /// ([`crate::variant::StopRule::Authors`]). Default `None`: those of the environment's
    /// published run script, for Cart-Pole and Acrobot; another environment needs them given
    /// (e.g. [`crate::variant::AuthorsStopping::for_returns`]).
    pub stopping: Option<crate::variant::AuthorsStopping>,
}

impl ActorCriticConfig {
    /// A learner for `agents` on `env`'s observation size, action count and reward sign (its
    /// `reward_bounds`, for the published sign rule: [`crate::variant::rewards_are_negative`]).
    ///
    /// ```
    /// use rs_agent::prelude::*;
    /// use rs_envs::{Acrobot, AcrobotConfig};
    ///
    /// let env = Acrobot::new(AcrobotConfig::default());
    /// let agents = [AgentSpec::new(0, -0.01, 7e-4)];
    /// let learner = ActorCriticConfig::new()
    ///     .init_for::<Autodiff<DefaultBackend>>(&agents, &env, &Default::default());
    /// assert_eq!(learner.actor.net.layers[0].weight.dims(), [1, 6, 64]);
    /// ```
    pub fn init_for<B: PopulationBackend>(
        &self,
        agents: &[AgentSpec],
        env: &dyn rs_envs::Env,
        device: &B::Device,
    ) -> ActorCritic<B> {
        self.init(
            agents,
            env.observation_size(),
            env.num_actions(),
            crate::variant::rewards_are_negative(env.reward_bounds()),
            device,
        )
    }

    /// A learner for `agents` on an environment with `obs_size` observations and
    /// `num_actions` actions; `negative_rewards` tells the `authors` sign rule about the
    /// environment (true for Acrobot).
    pub fn init<B: PopulationBackend>(
        &self,
        agents: &[AgentSpec],
        obs_size: usize,
        num_actions: usize,
        negative_rewards: bool,
        device: &B::Device,
    ) -> ActorCritic<B> {
        let (actor, critic) = init_actor_critic(
            &self.actor,
            &self.critic,
            agents,
            obs_size,
            num_actions,
            device,
        );
        let (actor_opt, critic_opt) =
            optim::init_pair(&self.adam, agents, &actor.net, &critic.net, device);
        ActorCritic {
            actor_opt,
            critic_opt,
            actor,
            critic,
            settings: AgentSettings::new(self, agents, negative_rewards, device),
            config: self.clone(),
            agents: agents.to_vec(),
            negative_rewards,
            device: device.clone(),
            loss_path: LossPath::Fused,
        }
    }
}

/// One transition per agent, as tensors `[P, 1, ·]`.
#[derive(Debug, Clone)]
pub struct TdBatch<B: PopulationBackend> {
    /// log π(·|s) from the forward pass that chose the actions (with its graph), `[P, 1, A]`.
    pub log_probs: Tensor<B, 3>,
    /// The actions taken, one per agent.
    pub actions: Vec<usize>,
    /// s, `[P, 1, obs]`.
    pub obs: Tensor<B, 3>,
    /// s', `[P, 1, obs]` (the last observation of the episode when it ended); it only enters
    /// the targets, which are computed on the inner backend.
    pub next_obs: Tensor<B::InnerBackend, 3>,
    /// Rewards, already multiplied by the reward scale, `[P, 1, 1]`.
    pub reward: Tensor<B::InnerBackend, 3>,
    /// True where s' is terminal (not merely truncated), `[P, 1, 1]`.
    pub terminated: Tensor<B::InnerBackend, 3, Bool>,
    /// Loss weights w_k (γ^t under the `authors` weighting), one per agent; `None` when every
    /// w_k is 1 (the product is then skipped: w·x = x exactly, forward and backward).
    pub weight: Option<Vec<f32>>,
}

/// A population of TD actor-critic agents: modules, optimizers and per-agent settings.
#[derive(Debug, Clone)]
pub struct ActorCritic<B: PopulationBackend> {
    /// The actors of all agents.
    pub actor: Actor<B>,
    /// The critics of all agents.
    pub critic: Critic<B>,
    /// Adam for the actors.
    pub actor_opt: PopulationAdam<B::InnerBackend>,
    /// Adam for the critics.
    pub critic_opt: PopulationAdam<B::InnerBackend>,
    config: ActorCriticConfig,
    agents: Vec<AgentSpec>,
    settings: AgentSettings<B>,
    negative_rewards: bool,
    device: B::Device,
    loss_path: LossPath,
}

impl<B: PopulationBackend> ActorCritic<B> {
    /// How [`Self::update`] builds the summed loss: [`LossPath::Fused`] by default;
    /// [`LossPath::Composed`] gives the same bits through Burn's operations (to compare and
    /// to time them).
    pub fn set_loss_path(&mut self, path: LossPath) {
        self.loss_path = path;
    }

    /// The learner's configuration.
    pub fn config(&self) -> &ActorCriticConfig {
        &self.config
    }

    /// The agents.
    pub fn agents(&self) -> &[AgentSpec] {
        &self.agents
    }

    /// Whether the environment's rewards are never positive (the `authors` sign rule).
    pub fn negative_rewards(&self) -> bool {
        self.negative_rewards
    }

    /// The device the modules live on.
    pub fn device(&self) -> &B::Device {
        &self.device
    }

    /// Each branch's target for a batch (`[P, N, 1]` each, on the inner backend, without a
    /// graph): r + γV' for the neutral agents, τ = βr + γu' for the log-space ones, the
    /// `authors` target for the linear-space ones; `None` for a branch without agents.
    /// `next_value` is the critic's output on s'.
    pub fn targets(
        &self,
        next_value: Tensor<B::InnerBackend, 3>,
        reward: Tensor<B::InnerBackend, 3>,
        terminated: Tensor<B::InnerBackend, 3, Bool>,
    ) -> Targets<B> {
        let gamma = self.config.gamma;
        let st = &self.settings;
        let shape = next_value.dims();
        // Each branch sees only its own agents' values: the others' are replaced by a
        // harmless constant (no neutral value V ≈ 50 reaches an exponential).
        let only_next = |outside: &Tensor<B, 3, Bool>, fill: f64| {
            if st.mixed() {
                next_value
                    .clone()
                    .mask_fill(outside.clone().inner().expand(shape), fill)
            } else {
                next_value.clone()
            }
        };
        Targets {
            neutral: st.any_neutral.then(|| {
                neutral_target(
                    next_value.clone(),
                    reward.clone(),
                    terminated.clone(),
                    gamma,
                    &st.terminal_neutral,
                )
            }),
            log: st.any_log.then(|| {
                exponential_target(
                    only_next(&st.not_log, 0.0),
                    reward.clone(),
                    terminated.clone(),
                    st.beta.clone().inner(),
                    gamma,
                    &st.terminal_log,
                )
            }),
            linear: st.any_linear.then(|| {
                linear_target(
                    only_next(&st.not_linear, 1.0),
                    reward.clone(),
                    terminated.clone(),
                    st.beta.clone().inner(),
                    gamma,
                    &st.terminal_linear,
                )
            }),
        }
    }

    /// The critic terms of every agent for a batch (`[P, N, 1]` each): the neutral ones where
    /// β = 0, the exponential ones elsewhere. `value` is the critic's output on s (with its
    /// graph); `next_value` (on s'), `reward` and `terminated` only enter the targets, which are
    /// computed on the inner backend, without a graph.
    pub fn td_terms(
        &self,
        value: Tensor<B, 3>,
        next_value: Tensor<B::InnerBackend, 3>,
        reward: Tensor<B::InnerBackend, 3>,
        terminated: Tensor<B::InnerBackend, 3, Bool>,
    ) -> TdTerms<B> {
        let targets = self.targets(next_value, reward, terminated);
        self.terms_of(value, &targets)
    }

    /// The critic terms for a batch from the critic's output on s and the branches' targets.
    fn terms_of(&self, value: Tensor<B, 3>, targets: &Targets<B>) -> TdTerms<B> {
        let st = &self.settings;
        let shape = value.dims();
        let mask = |m: &Tensor<B, 3, Bool>| m.clone().expand(shape);
        let mixed = st.mixed();
        // Each branch sees only its own agents' values (the others' are replaced by a
        // harmless constant, forward and backward), and its per-agent results are merged.
        let only = |x: &Tensor<B, 3>, outside: &Tensor<B, 3, Bool>, fill: f64| {
            if mixed {
                x.clone().mask_fill(mask(outside), fill)
            } else {
                x.clone()
            }
        };
        let neutral_terms = targets
            .neutral
            .clone()
            .map(|target| neutral_td(value.clone(), Tensor::from_inner(target)));
        let log_terms = targets.log.clone().map(|tau| {
            exponential_td(
                only(&value, &st.not_log, 0.0),
                Tensor::from_inner(tau),
                st.beta.clone(),
                st.actor_scale.clone(),
                self.config.critic_loss,
            )
        });
        let linear_terms = targets.linear.clone().map(|target| {
            linear_exponential_td(
                only(&value, &st.not_linear, 1.0),
                Tensor::from_inner(target),
                st.beta.clone(),
                st.actor_scale.clone(),
            )
        });
        // Merge: the log-space terms, overwritten by the linear ones on linear agents and by
        // the neutral ones on neutral agents.
        let merge = |base: Option<TdTerms<B>>, over: TdTerms<B>, on: &Tensor<B, 3, Bool>| match base
        {
            None => over,
            Some(b) => TdTerms {
                critic_loss: b.critic_loss.mask_where(mask(on), over.critic_loss),
                advantage: b.advantage.mask_where(mask(on), over.advantage),
                certainty_equivalent: b
                    .certainty_equivalent
                    .mask_where(mask(on), over.certainty_equivalent),
            },
        };
        let terms = log_terms;
        let terms = match linear_terms {
            Some(l) => Some(merge(terms, l, &st.linear)),
            None => terms,
        };
        let terms = match neutral_terms {
            Some(n) => Some(merge(terms, n, &st.neutral)),
            None => terms,
        };
        terms.expect("a population has at least one agent")
    }

    /// Per-agent losses `[P, N, 1]` (critic, actor, certainty equivalent) for a batch of
    /// transitions (the arguments of [`Self::td_terms`], with log π and the actions).
    pub fn losses(
        &self,
        log_probs: Tensor<B, 3>,
        actions: Tensor<B, 3, Int>,
        value: Tensor<B, 3>,
        next_value: Tensor<B::InnerBackend, 3>,
        reward: Tensor<B::InnerBackend, 3>,
        terminated: Tensor<B::InnerBackend, 3, Bool>,
    ) -> (Tensor<B, 3>, Tensor<B, 3>, Tensor<B, 3>) {
        let terms = self.td_terms(value, next_value, reward, terminated);
        Self::with_actor_loss(terms, log_probs, actions)
    }

    /// The critic loss, the actor loss −A · log π(a|s) and the certainty equivalent.
    fn with_actor_loss(
        terms: TdTerms<B>,
        log_probs: Tensor<B, 3>,
        actions: Tensor<B, 3, Int>,
    ) -> (Tensor<B, 3>, Tensor<B, 3>, Tensor<B, 3>) {
        // actor loss = −A · log π(a|s) (negating the detached A: the same bits, one recorded
        // operation fewer)
        let log_pi_a = log_probs.gather(2, actions);
        let actor_loss = log_pi_a * terms.advantage.neg();
        (terms.critic_loss, actor_loss, terms.certainty_equivalent)
    }

    /// The summed loss of one update and each agent's numbers, for one transition per agent:
    /// `value` is the critic's output on s (with its graph), `next_value` on s'.
    ///
    /// ```text
    /// loss = Σ_k [frozen_k ? 0 : w_k · (critic loss_k + actor loss_k)]
    /// ```
    ///
    /// [`LossPath::Fused`] builds it as one node of the graph ([`crate::fused::td_loss`])
    /// where that applies, [`LossPath::Composed`] from Burn's operations; both give the same
    /// bits of the per-agent numbers and of the gradients.
    pub fn loss(
        &self,
        value: Tensor<B, 3>,
        next_value: Tensor<B::InnerBackend, 3>,
        batch: TdBatch<B>,
        active: &[bool],
        path: LossPath,
    ) -> (Tensor<B, 1>, Vec<UpdateStats>) {
        let p = self.agents.len();
        let targets = self.targets(next_value, batch.reward, batch.terminated);
        let frozen = active
            .iter()
            .any(|a| !a)
            .then(|| active.iter().map(|a| !a).collect::<Vec<bool>>());
        let (value, log_probs) = match path {
            LossPath::Composed => (value, batch.log_probs),
            LossPath::Fused => {
                let host = |t: &Option<Tensor<B::InnerBackend, 3>>| {
                    t.as_ref()
                        .map(|t| t.clone().into_data().iter::<f32>().collect::<Vec<f32>>())
                };
                let step = TdLossStep {
                    neutral_target: host(&targets.neutral),
                    log_target: host(&targets.log),
                    linear_target: host(&targets.linear),
                    actions: batch.actions.clone(),
                    weight: batch.weight.clone(),
                    frozen: frozen.clone(),
                };
                match try_fused_td_loss(value, batch.log_probs, &self.settings.plan, &step) {
                    Ok((loss, terms)) => {
                        let stats = terms.iter().map(|&t| UpdateStats::from(t)).collect();
                        return (loss, stats);
                    }
                    Err(args) => args,
                }
            }
        };
        let actions: Vec<i64> = batch.actions.iter().map(|&a| a as i64).collect();
        let actions = Tensor::from_data(TensorData::new(actions, [p, 1, 1]), &self.device);
        let terms = self.terms_of(value, &targets);
        let (critic_loss, actor_loss, ce) = Self::with_actor_loss(terms, log_probs, actions);
        // loss = Σ_k w_k (critic_k + actor_k), frozen agents contributing nothing.
        let mut per_agent = critic_loss.clone() + actor_loss.clone();
        if let Some(weight) = batch.weight {
            per_agent = per_agent * float_tensor::<B, 3>(weight, [p, 1, 1], &self.device);
        }
        if let Some(frozen) = frozen {
            let frozen =
                Tensor::<B, 3, Bool>::from_data(TensorData::new(frozen, [p, 1, 1]), &self.device);
            per_agent = per_agent.mask_fill(frozen, 0.0);
        }
        let stats = Tensor::cat(vec![critic_loss.inner(), actor_loss.inner(), ce.inner()], 2)
            .into_data()
            .iter::<f32>()
            .collect::<Vec<_>>();
        let stats = stats
            .chunks_exact(3)
            .map(|c| UpdateStats::from([c[0], c[1], c[2]]))
            .collect();
        (per_agent.sum(), stats)
    }

    /// One update of every active agent on one transition each; returns each agent's numbers.
    pub fn update(&mut self, batch: TdBatch<B>, active: &[bool]) -> Vec<UpdateStats> {
        // V(s) with its graph, [P, 1, obs] → [P, 1, 1]; V(s') is only a (detached) target,
        // so it is computed on the inner backend, without a graph.
        let value = self.critic.forward(batch.obs.clone());
        let next_value = self.critic.valid().forward(batch.next_obs.clone());
        // loss = Σ_k w_k (critic_k + actor_k), frozen agents contributing nothing.
        let (loss, stats) = self.loss(value, next_value, batch, active, self.loss_path);
        // backward: gradients of every agent's parameters at once.
        let mut grads = loss.backward();
        // optimizer steps: element-wise Adam, each agent with its own rates.
        self.actor_opt.step(&mut self.actor.net, &mut grads, active);
        self.critic_opt
            .step(&mut self.critic.net, &mut grads, active);
        stats
    }
}

/// How [`ActorCritic::loss`] builds the summed loss.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LossPath {
    /// One fused node where it applies (autodiff over flex or ndarray), Burn's operations
    /// otherwise.
    Fused,
    /// Burn's composed operations.
    Composed,
}

/// Each critic branch's target for a batch, `[P, N, 1]` on the inner backend; `None` for a
/// branch without agents.
#[derive(Debug, Clone)]
pub struct Targets<B: PopulationBackend> {
    /// r + γV' (neutral agents).
    pub neutral: Option<Tensor<B::InnerBackend, 3>>,
    /// τ = βr + γu' (log-space agents).
    pub log: Option<Tensor<B::InnerBackend, 3>>,
    /// The `authors` target (linear-space agents).
    pub linear: Option<Tensor<B::InnerBackend, 3>>,
}

/// The loss weights w_k: γ^t (t = the step's 0-based index in its episode, the published
/// code's `gammaAC**t`) for agents with the γ^t weighting, else 1.
pub fn loss_weights(step_in_episode: &[u64], discount_weighting: &[bool], gamma: f64) -> Vec<f32> {
    step_in_episode
        .iter()
        .zip(discount_weighting)
        .map(|(&s, &w)| if w { gamma.powi(s as i32) as f32 } else { 1.0 })
        .collect()
}

#[cfg(test)]
mod tests;
