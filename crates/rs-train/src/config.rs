//! The run's configuration (`config.json`, [`RunConfig`]: plain data, in rs-report so that the
//! report reads it without Burn) and what only the engine does with it: the learner it
//! describes, on a backend.

pub use rs_report::config::*;

/// Which checkpoints a run keeps (the library store's strategy).
pub use rs_agent::checkpoint::Retention;

use rs_agent::{
    ActorCriticConfig, AnyLearner, MlpConfig, PopulationAdamConfig, PopulationBackend,
    ReinforceConfig,
};

/// The learners a [`RunConfig`] describes.
pub trait RunLearners {
    /// A fresh learner for this run.
    fn learner<B: PopulationBackend>(&self, device: &B::Device) -> AnyLearner<B>;
    /// A fresh learner with this run's settings for another environment: observations of
    /// `observation_size` values, `num_actions` actions, rewards never positive where
    /// `rewards_negative` (what the `authors` sign rule reads).
    fn learner_for<B: PopulationBackend>(
        &self,
        observation_size: usize,
        num_actions: usize,
        rewards_negative: bool,
        device: &B::Device,
    ) -> AnyLearner<B>;
    /// Which checkpoints the run keeps.
    fn retention(&self) -> Retention;
    /// The TD learner's configuration.
    fn actor_critic(&self) -> ActorCriticConfig;
    /// The REINFORCE learner's configuration.
    fn reinforce(&self) -> ReinforceConfig;
}

impl RunLearners for RunConfig {
    fn learner<B: PopulationBackend>(&self, device: &B::Device) -> AnyLearner<B> {
        let env = &self.env;
        self.learner_for(
            env.observation_size(),
            env.num_actions(),
            rs_agent::variant::rewards_are_negative(env.reward_bounds()),
            device,
        )
    }

    fn learner_for<B: PopulationBackend>(
        &self,
        d: usize,
        a: usize,
        rewards_negative: bool,
        device: &B::Device,
    ) -> AnyLearner<B> {
        match self.algo {
            Algo::Ac => AnyLearner::Ac(self.actor_critic().init(
                &self.agents,
                d,
                a,
                rewards_negative,
                device,
            )),
            Algo::Reinforce => {
                AnyLearner::Reinforce(self.reinforce().init(&self.agents, d, a, device))
            }
        }
    }

    fn retention(&self) -> Retention {
        Retention {
            keep_last: self.keep_checkpoints,
            keep_every: self.keep_every,
        }
    }

    fn actor_critic(&self) -> ActorCriticConfig {
        ActorCriticConfig::new()
            .with_actor(MlpConfig::new().with_hidden(self.hidden.clone()))
            .with_critic(MlpConfig::new().with_hidden(self.hidden.clone()))
            .with_gamma(self.gamma)
            .with_reward_scale(self.reward_scale)
            .with_critic_loss(self.critic_loss)
            .with_variant(self.variant)
            .with_terminal_value(self.terminal_value)
            .with_adam(PopulationAdamConfig::new())
    }

    fn reinforce(&self) -> ReinforceConfig {
        ReinforceConfig::new()
            .with_actor(MlpConfig::new().with_hidden(self.hidden.clone()))
            .with_critic(MlpConfig::new().with_hidden(self.hidden.clone()))
            .with_gamma(self.gamma)
            .with_reward_scale(self.reward_scale)
            .with_baseline(self.baseline)
    }
}
