//! The per-agent settings of a TD actor-critic population as the update reads them: β, the
//! advantage's factor, which critic branch each agent takes, its terminal values, loss
//! weighting and reward scale.

use super::ActorCriticConfig;
use super::terms::PerAgent;
use crate::fused::td_loss::{Branch, TdLossPlan};
use crate::ops::PopulationBackend;
use crate::spec::{AgentSpec, float_tensor};
use crate::variant::{CriticSpace, Variant};
use burn::tensor::{Bool, Tensor, TensorData};
use std::sync::Arc;

/// The per-agent settings of a population, as tensors `[P, 1, 1]` where the update needs them
/// (the targets, computed without a graph, take their inner tensors).
#[derive(Debug, Clone)]
pub(super) struct AgentSettings<B: PopulationBackend> {
    /// β (1 for neutral agents when exponential ones share the population).
    pub(super) beta: Tensor<B, 3>,
    /// The factor of the advantage (β, or the `authors` sign rule).
    pub(super) actor_scale: Tensor<B, 3>,
    /// β = 0 (the neutral learner).
    pub(super) neutral: Tensor<B, 3, Bool>,
    /// β ≠ 0 with the critic in linear space (the `authors` critic).
    pub(super) linear: Tensor<B, 3, Bool>,
    /// Agents outside the log-space exponential branch (neutral or linear).
    pub(super) not_log: Tensor<B, 3, Bool>,
    /// Agents outside the linear-space branch (neutral or log).
    pub(super) not_linear: Tensor<B, 3, Bool>,
    pub(super) any_neutral: bool,
    pub(super) any_log: bool,
    pub(super) any_linear: bool,
    /// u' on termination of the log-space agents (ln V̄(terminal)).
    pub(super) terminal_log: PerAgent<B::InnerBackend>,
    /// V̄' on termination of the linear-space agents.
    pub(super) terminal_linear: PerAgent<B::InnerBackend>,
    /// V' on termination of the neutral agents.
    pub(super) terminal_neutral: PerAgent<B::InnerBackend>,
    /// γ^t weighting of the losses, per agent.
    pub(super) discount_weighting: Vec<bool>,
    /// Reward scale, per agent.
    pub(super) reward_scale: Vec<f64>,
    /// The same description for the fused loss.
    pub(super) plan: Arc<TdLossPlan>,
}

impl<B: PopulationBackend> AgentSettings<B> {
    /// More than one critic branch has agents.
    pub(super) fn mixed(&self) -> bool {
        [self.any_neutral, self.any_log, self.any_linear]
            .iter()
            .filter(|&&b| b)
            .count()
            > 1
    }

    pub(super) fn new(
        config: &ActorCriticConfig,
        agents: &[AgentSpec],
        negative_rewards: bool,
        device: &B::Device,
    ) -> Self {
        let p = agents.len();
        let variants: Vec<Variant> = agents
            .iter()
            .map(|a| a.variant.unwrap_or(config.variant))
            .collect();
        let column = |v: Vec<f32>| float_tensor(v, [p, 1, 1], device);
        let flags = |f: &dyn Fn(usize) -> bool| -> (Tensor<B, 3, Bool>, bool) {
            let v: Vec<bool> = (0..p).map(f).collect();
            let any = v.iter().any(|&x| x);
            (
                Tensor::from_data(TensorData::new(v, [p, 1, 1]), device),
                any,
            )
        };
        let neutral_k = |k: usize| agents[k].beta == 0.0;
        let linear_k = |k: usize| !neutral_k(k) && variants[k].critic_space == CriticSpace::Linear;
        let log_k = |k: usize| !neutral_k(k) && !linear_k(k);
        let (neutral, any_neutral) = flags(&neutral_k);
        let (linear, any_linear) = flags(&linear_k);
        let (not_log, _) = flags(&|k| !log_k(k));
        let (not_linear, _) = flags(&|k| !linear_k(k));
        let any_log = (0..p).any(log_k);
        // β and the actor scale of neutral agents are 0; the exponential branches, which also
        // see them (their results are overwritten), get β = 1 there.
        let exponential_too = any_neutral && (any_log || any_linear);
        let betas: Vec<f32> = (0..p)
            .map(|k| {
                if exponential_too && neutral_k(k) {
                    1.0
                } else {
                    agents[k].beta as f32
                }
            })
            .collect();
        // Terminal values of the agents outside a branch do not matter; give them the
        // branch's first agent's so that a branch of one variant stays a scalar.
        let terminal = |in_branch: &dyn Fn(usize) -> bool, value: &dyn Fn(usize) -> f64| {
            let first = (0..p).find(|&k| in_branch(k)).map_or(0.0, value);
            let values: Vec<f64> = (0..p)
                .map(|k| if in_branch(k) { value(k) } else { first })
                .collect();
            PerAgent::from_values(&values, device)
        };
        let actor_scale: Vec<f32> = agents
            .iter()
            .zip(&variants)
            .map(|(a, v)| v.sign.actor_scale(a.beta, negative_rewards) as f32)
            .collect();
        let plan = TdLossPlan::new(
            (0..p)
                .map(|k| match (neutral_k(k), linear_k(k)) {
                    (true, _) => Branch::Neutral,
                    (false, true) => Branch::Linear,
                    (false, false) => Branch::Log,
                })
                .collect(),
            betas.clone(),
            actor_scale.clone(),
            config.critic_loss,
        );
        AgentSettings {
            beta: column(betas),
            actor_scale: column(actor_scale),
            neutral,
            linear,
            not_log,
            not_linear,
            any_neutral,
            any_log,
            any_linear,
            terminal_log: terminal(&log_k, &|k| variants[k].terminal.log()),
            terminal_linear: terminal(&linear_k, &|k| variants[k].terminal.linear()),
            terminal_neutral: terminal(&neutral_k, &|k| {
                agents[k].terminal_value.unwrap_or(config.terminal_value)
            }),
            discount_weighting: variants.iter().map(|v| v.discount_weighting).collect(),
            reward_scale: agents
                .iter()
                .map(|a| a.reward_scale.unwrap_or(config.reward_scale))
                .collect(),
            plan: Arc::new(plan),
        }
    }
}
