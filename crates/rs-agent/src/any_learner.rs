//! Either learner behind one type, [`AnyLearner`], so that one training loop, one checkpoint
//! format and one command line serve the TD actor-critic and REINFORCE alike.

use crate::learner::{PopulationLearner, Transitions, UpdateStats};
use crate::nn::{Actor, Critic};
use crate::ops::PopulationBackend;
use crate::optim::PopulationAdam;
use crate::reinforce::Reinforce;
use crate::spec::{AgentError, AgentSpec};
use crate::td::ActorCritic;
use burn::tensor::Tensor;

/// Either learner, so one training loop serves both.
#[derive(Debug, Clone)]
pub enum AnyLearner<B: PopulationBackend> {
    /// TD actor-critic.
    Ac(ActorCritic<B>),
    /// REINFORCE.
    Reinforce(Reinforce<B>),
}

/// What either learner's acting hands to its learning.
pub enum Pending<B: PopulationBackend> {
    /// The TD learner's log-probabilities with their graph.
    Ac(Tensor<B, 3>),
    /// REINFORCE keeps nothing.
    Reinforce,
}

impl<B: PopulationBackend> From<ActorCritic<B>> for AnyLearner<B> {
    fn from(l: ActorCritic<B>) -> Self {
        AnyLearner::Ac(l)
    }
}

impl<B: PopulationBackend> From<Reinforce<B>> for AnyLearner<B> {
    fn from(l: Reinforce<B>) -> Self {
        AnyLearner::Reinforce(l)
    }
}

impl<B: PopulationBackend> AnyLearner<B> {
    /// The actors and the critics.
    pub fn parts(&self) -> (&Actor<B>, &Critic<B>) {
        match self {
            AnyLearner::Ac(l) => (&l.actor, &l.critic),
            AnyLearner::Reinforce(l) => (&l.actor, &l.critic),
        }
    }

    /// The optimizers of the actors and of the critics.
    pub fn optimizers(
        &self,
    ) -> (
        &PopulationAdam<B::InnerBackend>,
        &PopulationAdam<B::InnerBackend>,
    ) {
        match self {
            AnyLearner::Ac(l) => (&l.actor_opt, &l.critic_opt),
            AnyLearner::Reinforce(l) => (&l.actor_opt, &l.critic_opt),
        }
    }

    /// Networks and optimizers, mutably (for restoring a checkpoint).
    #[allow(clippy::type_complexity)]
    pub fn parts_mut(
        &mut self,
    ) -> (
        &mut Actor<B>,
        &mut Critic<B>,
        &mut PopulationAdam<B::InnerBackend>,
        &mut PopulationAdam<B::InnerBackend>,
    ) {
        match self {
            AnyLearner::Ac(l) => (
                &mut l.actor,
                &mut l.critic,
                &mut l.actor_opt,
                &mut l.critic_opt,
            ),
            AnyLearner::Reinforce(l) => (
                &mut l.actor,
                &mut l.critic,
                &mut l.actor_opt,
                &mut l.critic_opt,
            ),
        }
    }
}

impl<B: PopulationBackend> PopulationLearner<B> for AnyLearner<B> {
    type Pending = Pending<B>;

    fn select_agents(&self, keep: &[usize]) -> Option<Self> {
        match self {
            AnyLearner::Ac(l) => l.select_agents(keep).map(AnyLearner::Ac),
            AnyLearner::Reinforce(_) => None,
        }
    }

    fn absorb(&mut self, part: Self, keep: &[usize]) {
        if let (AnyLearner::Ac(l), AnyLearner::Ac(p)) = (self, part) {
            l.absorb(p, keep);
        }
    }

    fn stop_rules(
        &self,
        env: Option<rs_envs::EnvKind>,
    ) -> Result<Vec<Option<crate::variant::AuthorsStopping>>, String> {
        match self {
            AnyLearner::Ac(l) => l.stop_rules(env),
            AnyLearner::Reinforce(l) => l.stop_rules(env),
        }
    }

    fn set_rate_factor(&mut self, agent: usize, factor: f64) {
        match self {
            AnyLearner::Ac(l) => l.set_rate_factor(agent, factor),
            AnyLearner::Reinforce(l) => l.set_rate_factor(agent, factor),
        }
    }

    fn agents(&self) -> &[AgentSpec] {
        match self {
            AnyLearner::Ac(l) => l.agents(),
            AnyLearner::Reinforce(l) => PopulationLearner::agents(l),
        }
    }

    fn actor(&self) -> &Actor<B> {
        self.parts().0
    }

    fn reward_scale(&self, agent: usize) -> f64 {
        match self {
            AnyLearner::Ac(l) => PopulationLearner::reward_scale(l, agent),
            AnyLearner::Reinforce(l) => PopulationLearner::reward_scale(l, agent),
        }
    }

    fn device(&self) -> &B::Device {
        match self {
            AnyLearner::Ac(l) => PopulationLearner::device(l),
            AnyLearner::Reinforce(l) => PopulationLearner::device(l),
        }
    }

    fn act(&mut self, obs: Tensor<B, 3>) -> (Vec<f32>, Pending<B>) {
        match self {
            AnyLearner::Ac(l) => {
                let (p, g) = l.act(obs);
                (p, Pending::Ac(g))
            }
            AnyLearner::Reinforce(l) => (l.act(obs).0, Pending::Reinforce),
        }
    }

    fn learn(
        &mut self,
        pending: Pending<B>,
        obs: Tensor<B, 3>,
        t: &Transitions<'_>,
    ) -> Result<Vec<Option<UpdateStats>>, AgentError> {
        match (self, pending) {
            (AnyLearner::Ac(l), Pending::Ac(g)) => l.learn(g, obs, t),
            (AnyLearner::Reinforce(l), Pending::Reinforce) => l.learn((), obs, t),
            _ => unreachable!("pending data comes from the same learner"),
        }
    }
}
