//! What the runners need of a learner: [`PopulationLearner`] (act on a batch of states, learn
//! from the step's [`Transitions`], report [`UpdateStats`]), implemented by
//! [`crate::td::ActorCritic`] and [`crate::reinforce::Reinforce`].

use crate::nn::Actor;
use crate::ops::PopulationBackend;
use crate::spec::{AgentError, AgentSpec};
use burn::tensor::Tensor;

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

impl From<[f32; 3]> for UpdateStats {
    /// (critic loss, actor loss, certainty equivalent).
    fn from([critic_loss, actor_loss, certainty_equivalent]: [f32; 3]) -> Self {
        UpdateStats {
            critic_loss,
            actor_loss,
            certainty_equivalent,
        }
    }
}

/// One environment step of the whole population, on the CPU (agent-major vectors).
#[derive(Debug, Clone, Copy)]
pub struct Transitions<'a> {
    /// s, `P × obs_size`.
    pub obs: &'a [f32],
    /// s' (the episode's last observation when it ended), `P × obs_size`.
    pub next_obs: &'a [f32],
    /// Actions taken (0 for inactive agents).
    pub actions: &'a [usize],
    /// Rewards multiplied by the reward scale (0 for inactive agents).
    pub rewards: &'a [f32],
    /// s' is terminal.
    pub terminated: &'a [bool],
    /// The episode ended (terminated or truncated).
    pub done: &'a [bool],
    /// 0-based index of this step within its episode.
    pub step_in_episode: &'a [u64],
    /// The agent took part in this step (its budget is not spent).
    pub active: &'a [bool],
    /// Observation size.
    pub obs_size: usize,
}

/// A population learner the driver can step: it chooses the action distribution and learns
/// from each step's transitions.
pub trait PopulationLearner<B: PopulationBackend> {
    /// What acting hands to learning (the TD learner: the forward pass's graph).
    type Pending;
    /// The agents.
    fn agents(&self) -> &[AgentSpec];
    /// The actors (for evaluation and inspection).
    fn actor(&self) -> &Actor<B>;
    /// The factor applied to agent `agent`'s rewards before learning.
    fn reward_scale(&self, agent: usize) -> f64;
    /// The device.
    fn device(&self) -> &B::Device;
    /// π(·|s) for every agent, `P × num_actions` probabilities, for observations `[P, 1, obs]`.
    fn act(&mut self, obs: Tensor<B, 3>) -> (Vec<f32>, Self::Pending);
    /// The learner of the agents at `keep` (distinct positions, ascending), or `None` when
    /// this learner cannot be split (the default). While most agents are frozen the driver
    /// trains such a part alone and writes it back with [`Self::absorb`]; every agent's
    /// arithmetic is the same either way.
    fn select_agents(&self, _keep: &[usize]) -> Option<Self>
    where
        Self: Sized,
    {
        None
    }
    /// Write `part`, made by `select_agents(keep)`, back into the agents `keep`.
    fn absorb(&mut self, _part: Self, _keep: &[usize])
    where
        Self: Sized,
    {
    }
    /// Per agent, the published stopping rules it follows, if any, for an environment of kind
    /// `env` (`None`: not a built-in one): the rules a learner's settings ask for, which
    /// [`crate::Trainer`] applies. `Err` says why they cannot be had (rules asked for on an
    /// environment with no rules of its own and none given). Default: no agent stops.
    fn stop_rules(
        &self,
        env: Option<rs_envs::EnvKind>,
    ) -> Result<Vec<Option<crate::variant::AuthorsStopping>>, String> {
        let _ = env;
        Ok(vec![None; self.agents().len()])
    }
    /// Set agent `agent`'s actor and critic learning rates to `factor` times its own
    /// ([`AgentSpec::lr_actor`], [`AgentSpec::lr_critic`]).
    fn set_rate_factor(&mut self, agent: usize, factor: f64);
    /// Learn from one step; per agent the numbers of the update it made (`None`: no update).
    fn learn(
        &mut self,
        pending: Self::Pending,
        obs: Tensor<B, 3>,
        transitions: &Transitions<'_>,
    ) -> Result<Vec<Option<UpdateStats>>, AgentError>;
}
