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

use crate::adam::{self, PopulationAdam, PopulationAdamConfig};
use crate::authors::{CriticSpace, Variant, linear_exponential_td};
use crate::driver::{PopulationLearner, Transitions};
use crate::exponential_td::{CriticLoss, exponential_td};
use crate::neutral_td::neutral_td;
use crate::population::{Actor, Critic, MlpConfig, init_actor_critic};
use crate::{AgentError, AgentSpec, TdTerms, float_tensor};
use burn::config::Config;
use burn::module::AutodiffModule;
use burn::tensor::backend::AutodiffBackend;
use burn::tensor::{Bool, Int, Tensor, TensorData};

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
    /// Departures from the mathematics (the published code's behaviour). Default: none.
    #[config(default = "Variant::default()")]
    pub variant: Variant,
    /// Adam's hyper-parameters. Default PyTorch's.
    #[config(default = "PopulationAdamConfig::new()")]
    pub adam: PopulationAdamConfig,
}

impl ActorCriticConfig {
    /// A learner for `agents` on an environment with `obs_size` observations and
    /// `num_actions` actions; `negative_rewards` tells the `authors` sign rule about the
    /// environment (true for Acrobot).
    pub fn init<B: AutodiffBackend>(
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
            adam::init_pair(&self.adam, agents, &actor.net, &critic.net, device);
        let p = agents.len();
        let column = |v: Vec<f32>| float_tensor(v, [p, 1, 1], device);
        let beta = column(agents.iter().map(|a| a.beta as f32).collect());
        let actor_scale = column(
            agents
                .iter()
                .map(|a| self.variant.sign.actor_scale(a.beta, negative_rewards) as f32)
                .collect(),
        );
        let neutral: Vec<bool> = agents.iter().map(|a| a.beta == 0.0).collect();
        ActorCritic {
            actor_opt,
            critic_opt,
            actor,
            critic,
            config: self.clone(),
            agents: agents.to_vec(),
            beta,
            actor_scale,
            any_neutral: neutral.iter().any(|&n| n),
            any_exponential: neutral.iter().any(|&n| !n),
            neutral: Tensor::from_data(TensorData::new(neutral, [p, 1, 1]), device),
            device: device.clone(),
        }
    }
}

/// One transition per agent, as tensors `[P, 1, ·]`.
#[derive(Debug, Clone)]
pub struct TdBatch<B: AutodiffBackend> {
    /// log π(·|s) from the forward pass that chose the actions (with its graph), `[P, 1, A]`.
    pub log_probs: Tensor<B, 3>,
    /// The actions taken, `[P, 1, 1]`.
    pub actions: Tensor<B, 3, Int>,
    /// s, `[P, 1, obs]`.
    pub obs: Tensor<B, 3>,
    /// s', `[P, 1, obs]` (the last observation of the episode when it ended).
    pub next_obs: Tensor<B, 3>,
    /// Rewards, already multiplied by the reward scale, `[P, 1, 1]`.
    pub reward: Tensor<B, 3>,
    /// True where s' is terminal (not merely truncated), `[P, 1, 1]`.
    pub terminated: Tensor<B, 3, Bool>,
    /// Loss weights w_k (γ^t under the `authors` weighting, else 1), `[P, 1, 1]`.
    pub weight: Tensor<B, 3>,
}

/// Per-agent numbers from one update, on the CPU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateStats {
    /// The agent's critic loss.
    pub critic_loss: f32,
    /// The agent's actor loss.
    pub actor_loss: f32,
    /// The certainty-equivalent value of s in (scaled) reward units: V(s) for β = 0,
    /// (1/β)·u(s) otherwise.
    pub certainty_equivalent: f32,
}

/// A population of TD actor-critic agents: modules, optimizers and per-agent settings.
#[derive(Debug)]
pub struct ActorCritic<B: AutodiffBackend> {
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
    beta: Tensor<B, 3>,
    actor_scale: Tensor<B, 3>,
    neutral: Tensor<B, 3, Bool>,
    any_neutral: bool,
    any_exponential: bool,
    device: B::Device,
}

impl<B: AutodiffBackend> ActorCritic<B> {
    /// The learner's configuration.
    pub fn config(&self) -> &ActorCriticConfig {
        &self.config
    }

    /// The agents.
    pub fn agents(&self) -> &[AgentSpec] {
        &self.agents
    }

    /// The device the modules live on.
    pub fn device(&self) -> &B::Device {
        &self.device
    }

    /// The critic terms of every agent for a batch (`[P, N, 1]` each): the neutral ones where
    /// β = 0, the exponential ones elsewhere.
    pub fn td_terms(
        &self,
        value: Tensor<B, 3>,
        next_value: Tensor<B, 3>,
        reward: Tensor<B, 3>,
        terminated: Tensor<B, 3, Bool>,
    ) -> TdTerms<B> {
        let gamma = self.config.gamma;
        let variant = self.config.variant;
        let neutral_terms = self.any_neutral.then(|| {
            neutral_td(
                value.clone(),
                next_value.clone(),
                reward.clone(),
                terminated.clone(),
                gamma,
            )
        });
        if !self.any_exponential {
            return neutral_terms.expect("a population has at least one agent");
        }
        let shape = value.dims();
        let neutral = self.neutral.clone().expand(shape);
        // Neutral agents' values are not log-values: keep them out of the exponentials, so no
        // overflow reaches the (masked) exponential branch, forward or backward.
        let (value_x, next_x) = if self.any_neutral {
            let fill = match variant.critic_space {
                CriticSpace::Log => 0.0,
                CriticSpace::Linear => 1.0,
            };
            (
                value.mask_fill(neutral.clone(), fill),
                next_value.mask_fill(neutral.clone(), fill),
            )
        } else {
            (value, next_value)
        };
        // β and the actor scale of neutral agents are 0; give the exponential branch 1 there.
        let beta = self.beta.clone().mask_fill(self.neutral.clone(), 1.0);
        let exp_terms = match variant.critic_space {
            CriticSpace::Log => exponential_td(
                value_x,
                next_x,
                reward,
                terminated,
                beta,
                self.actor_scale.clone(),
                gamma,
                variant.terminal.log(),
                self.config.critic_loss,
            ),
            CriticSpace::Linear => linear_exponential_td(
                value_x,
                next_x,
                reward,
                terminated,
                beta,
                self.actor_scale.clone(),
                gamma,
                variant.terminal.linear(),
            ),
        };
        match neutral_terms {
            None => exp_terms,
            Some(n) => TdTerms {
                critic_loss: exp_terms
                    .critic_loss
                    .mask_where(neutral.clone(), n.critic_loss),
                advantage: exp_terms.advantage.mask_where(neutral.clone(), n.advantage),
                certainty_equivalent: exp_terms
                    .certainty_equivalent
                    .mask_where(neutral, n.certainty_equivalent),
            },
        }
    }

    /// Per-agent losses `[P, N, 1]` (critic, actor) for a batch of transitions.
    pub fn losses(
        &self,
        log_probs: Tensor<B, 3>,
        actions: Tensor<B, 3, Int>,
        value: Tensor<B, 3>,
        next_value: Tensor<B, 3>,
        reward: Tensor<B, 3>,
        terminated: Tensor<B, 3, Bool>,
    ) -> (Tensor<B, 3>, Tensor<B, 3>, Tensor<B, 3>) {
        let terms = self.td_terms(value, next_value, reward, terminated);
        // actor loss = −A · log π(a|s)
        let log_pi_a = log_probs.gather(2, actions);
        let actor_loss = (terms.advantage * log_pi_a).neg();
        (terms.critic_loss, actor_loss, terms.certainty_equivalent)
    }

    /// One update of every active agent on one transition each; returns each agent's numbers.
    pub fn update(&mut self, batch: TdBatch<B>, active: &[bool]) -> Vec<UpdateStats> {
        let p = self.agents.len();
        // V(s) with its graph, [P, 1, obs] → [P, 1, 1]; V(s') is only a (detached) target,
        // so it is computed on the inner backend, without a graph.
        let value = self.critic.forward(batch.obs);
        let next_value = Tensor::from_inner(self.critic.valid().forward(batch.next_obs.inner()));
        let (critic_loss, actor_loss, ce) = self.losses(
            batch.log_probs,
            batch.actions,
            value,
            next_value,
            batch.reward,
            batch.terminated,
        );
        // loss = Σ_k w_k (critic_k + actor_k), frozen agents contributing nothing.
        let mut per_agent = (critic_loss.clone() + actor_loss.clone()) * batch.weight;
        if active.iter().any(|a| !a) {
            let frozen: Vec<bool> = active.iter().map(|a| !a).collect();
            let frozen =
                Tensor::<B, 3, Bool>::from_data(TensorData::new(frozen, [p, 1, 1]), &self.device);
            per_agent = per_agent.mask_fill(frozen, 0.0);
        }
        let loss = per_agent.sum();
        // backward: gradients of every agent's parameters at once.
        let mut grads = loss.backward();
        // optimizer steps: element-wise Adam, each agent with its own rates.
        self.actor_opt.step(&mut self.actor.net, &mut grads, active);
        self.critic_opt
            .step(&mut self.critic.net, &mut grads, active);

        let stats = Tensor::cat(vec![critic_loss.inner(), actor_loss.inner(), ce.inner()], 2)
            .into_data()
            .iter::<f32>()
            .collect::<Vec<_>>();
        stats
            .chunks_exact(3)
            .map(|c| UpdateStats {
                critic_loss: c[0],
                actor_loss: c[1],
                certainty_equivalent: c[2],
            })
            .collect()
    }
}

impl<B: AutodiffBackend> PopulationLearner<B> for ActorCritic<B> {
    /// log π(·|s) with its autodiff graph: the update reuses the acting forward pass.
    type Pending = Tensor<B, 3>;

    fn select_agents(&self, keep: &[usize]) -> Option<Self> {
        let idx = Tensor::<B, 1, Int>::from_data(
            TensorData::new(keep.iter().map(|&k| k as i64).collect(), [keep.len()]),
            &self.device,
        );
        let agents: Vec<AgentSpec> = keep.iter().map(|&k| self.agents[k]).collect();
        Some(ActorCritic {
            actor: self.actor.select(keep),
            critic: Critic {
                net: self.critic.net.select(keep),
            },
            actor_opt: self.actor_opt.select(keep),
            critic_opt: self.critic_opt.select(keep),
            config: self.config.clone(),
            any_neutral: agents.iter().any(|a| a.beta == 0.0),
            any_exponential: agents.iter().any(|a| a.beta != 0.0),
            agents,
            beta: self.beta.clone().select(0, idx.clone()),
            actor_scale: self.actor_scale.clone().select(0, idx.clone()),
            neutral: self.neutral.clone().select(0, idx),
            device: self.device.clone(),
        })
    }

    fn absorb(&mut self, part: Self, keep: &[usize]) {
        self.actor.net.absorb(&part.actor.net, keep);
        self.critic.net.absorb(&part.critic.net, keep);
        self.actor_opt.absorb(&part.actor_opt, keep);
        self.critic_opt.absorb(&part.critic_opt, keep);
    }

    fn agents(&self) -> &[AgentSpec] {
        &self.agents
    }

    fn actor(&self) -> &Actor<B> {
        &self.actor
    }

    fn reward_scale(&self) -> f64 {
        self.config.reward_scale
    }

    fn device(&self) -> &B::Device {
        &self.device
    }

    fn act(&mut self, obs: Tensor<B, 3>) -> (Vec<f32>, Tensor<B, 3>) {
        let log_probs = self.actor.log_probs(obs);
        let probs = log_probs
            .clone()
            .inner()
            .exp()
            .into_data()
            .iter::<f32>()
            .collect();
        (probs, log_probs)
    }

    fn learn(
        &mut self,
        log_probs: Tensor<B, 3>,
        obs: Tensor<B, 3>,
        t: &Transitions<'_>,
    ) -> Result<Vec<Option<UpdateStats>>, AgentError> {
        let p = self.agents.len();
        let device = self.device.clone();
        let gamma = self.config.gamma;
        let weights: Vec<f32> = if self.config.variant.discount_weighting {
            t.step_in_episode
                .iter()
                .map(|&s| gamma.powi(s as i32) as f32)
                .collect()
        } else {
            vec![1.0; p]
        };
        let column = |v: Vec<f32>| float_tensor::<B, 3>(v, [p, 1, 1], &device);
        let actions: Vec<i64> = t.actions.iter().map(|&a| a as i64).collect();
        let batch = TdBatch {
            log_probs,
            actions: Tensor::from_data(TensorData::new(actions, [p, 1, 1]), &device),
            obs,
            next_obs: float_tensor(t.next_obs.to_vec(), [p, 1, t.obs_size], &device),
            reward: column(t.rewards.to_vec()),
            terminated: Tensor::from_data(
                TensorData::new(t.terminated.to_vec(), [p, 1, 1]),
                &device,
            ),
            weight: column(weights),
        };
        let stats = self.update(batch, t.active);
        Ok(stats
            .into_iter()
            .zip(t.active)
            .map(|(s, &a)| a.then_some(s))
            .collect())
    }
}
