//! [`CheckpointLearner`] for the crate's learners: the TD actor-critic, REINFORCE (whose
//! episodes in progress are its own state) and [`AnyLearner`].

use super::{CheckpointLearner, LearnerConfig, LearnerSettings, Networks, NetworksMut};
use crate::any_learner::AnyLearner;
use crate::learner::PopulationLearner;
use crate::ops::PopulationBackend;
use crate::reinforce::Reinforce;
use crate::td::ActorCritic;

/// `networks` and `networks_mut` of a learner whose fields are `actor`, `critic`,
/// `actor_opt` and `critic_opt`.
macro_rules! networks_of_fields {
    () => {
        fn networks(&self) -> Networks<'_, B> {
            (&self.actor, &self.critic, &self.actor_opt, &self.critic_opt)
        }

        fn networks_mut(&mut self) -> NetworksMut<'_, B> {
            (
                &mut self.actor,
                &mut self.critic,
                &mut self.actor_opt,
                &mut self.critic_opt,
            )
        }
    };
}

impl<B: PopulationBackend> CheckpointLearner<B> for ActorCritic<B> {
    networks_of_fields!();

    fn settings(&self) -> LearnerSettings {
        let (observation_size, num_actions) = self.actor.spaces();
        LearnerSettings {
            config: LearnerConfig::ActorCritic(self.config().clone()),
            agents: self.agents().to_vec(),
            observation_size,
            num_actions,
            negative_rewards: self.negative_rewards(),
        }
    }
}

impl<B: PopulationBackend> CheckpointLearner<B> for Reinforce<B> {
    networks_of_fields!();

    fn settings(&self) -> LearnerSettings {
        let (observation_size, num_actions) = self.actor.spaces();
        LearnerSettings {
            config: LearnerConfig::Reinforce(self.config().clone()),
            agents: PopulationLearner::agents(self).to_vec(),
            observation_size,
            num_actions,
            negative_rewards: false,
        }
    }

    fn save_state(&self) -> Option<serde_json::Value> {
        Some(serde_json::to_value(self.pending()).expect("episodes serialize"))
    }

    fn restore_state(&mut self, state: Option<&serde_json::Value>) -> Result<(), String> {
        let p = PopulationLearner::agents(self).len();
        let wrong = || "the state is not that of the learner's algorithm".to_string();
        let (episodes, index): (Vec<crate::reinforce::Episode>, Vec<u64>) =
            serde_json::from_value(state.ok_or_else(wrong)?.clone())
                .map_err(|e| format!("REINFORCE's episodes in progress do not parse: {e}"))?;
        if episodes.len() != p || index.len() != p {
            return Err(format!(
                "REINFORCE's episodes in progress are for {} agents, the learner has {p}",
                episodes.len()
            ));
        }
        self.set_pending(episodes, index);
        Ok(())
    }
}

impl<B: PopulationBackend> CheckpointLearner<B> for AnyLearner<B> {
    fn networks(&self) -> Networks<'_, B> {
        match self {
            AnyLearner::Ac(l) => l.networks(),
            AnyLearner::Reinforce(l) => l.networks(),
        }
    }

    fn networks_mut(&mut self) -> NetworksMut<'_, B> {
        match self {
            AnyLearner::Ac(l) => l.networks_mut(),
            AnyLearner::Reinforce(l) => l.networks_mut(),
        }
    }

    fn settings(&self) -> LearnerSettings {
        match self {
            AnyLearner::Ac(l) => l.settings(),
            AnyLearner::Reinforce(l) => l.settings(),
        }
    }

    fn save_state(&self) -> Option<serde_json::Value> {
        match self {
            AnyLearner::Ac(l) => l.save_state(),
            AnyLearner::Reinforce(l) => l.save_state(),
        }
    }

    fn restore_state(&mut self, state: Option<&serde_json::Value>) -> Result<(), String> {
        match self {
            AnyLearner::Ac(l) => l.restore_state(state),
            AnyLearner::Reinforce(l) => l.restore_state(state),
        }
    }
}
