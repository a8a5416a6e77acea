//! [`ActorCritic`] as a [`PopulationLearner`]: acting, learning from a step's transitions,
//! splitting and merging populations, the published code's stopping rules.

use super::*;

impl<B: PopulationBackend> PopulationLearner<B> for ActorCritic<B> {
    /// log π(·|s) with its autodiff graph: the update reuses the acting forward pass.
    type Pending = Tensor<B, 3>;

    fn select_agents(&self, keep: &[usize]) -> Option<Self> {
        let agents: Vec<AgentSpec> = keep.iter().map(|&k| self.agents[k]).collect();
        Some(ActorCritic {
            actor: self.actor.select(keep),
            critic: Critic {
                net: self.critic.net.select(keep),
            },
            actor_opt: self.actor_opt.select(keep),
            critic_opt: self.critic_opt.select(keep),
            settings: AgentSettings::new(
                &self.config,
                &agents,
                self.negative_rewards,
                &self.device,
            ),
            config: self.config.clone(),
            agents,
            negative_rewards: self.negative_rewards,
            device: self.device.clone(),
            loss_path: self.loss_path,
        })
    }

    fn stop_rules(
        &self,
        env: Option<rs_envs::EnvKind>,
    ) -> Result<Vec<Option<crate::variant::AuthorsStopping>>, String> {
        use crate::variant::{AuthorsStopping, StopRule};
        self.agents
            .iter()
            .enumerate()
            .map(|(k, a)| {
                if a.variant.unwrap_or(self.config.variant).stop_rule != StopRule::Authors {
                    return Ok(None);
                }
                self.config
                    .stopping
                    .or_else(|| env.map(AuthorsStopping::for_env))
                    .map(Some)
                    .ok_or_else(|| {
                        format!(
                            "agent {k}'s variant stops by the published rules, whose thresholds \
                             come from the environment's returns: give them with \
                             ActorCriticConfig::with_stopping(Some(AuthorsStopping::for_returns(\
                             range, goal))) for an environment that is not Cart-Pole or Acrobot"
                        )
                    })
            })
            .collect()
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

    fn set_rate_factor(&mut self, agent: usize, factor: f64) {
        let a = self.agents[agent];
        self.actor_opt.set_learning_rate(agent, a.lr_actor * factor);
        self.critic_opt
            .set_learning_rate(agent, a.lr_critic * factor);
    }

    fn actor(&self) -> &Actor<B> {
        &self.actor
    }

    fn reward_scale(&self, agent: usize) -> f64 {
        self.settings.reward_scale[agent]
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
        let weights = loss_weights(t.step_in_episode, &self.settings.discount_weighting, gamma);
        let batch = TdBatch {
            log_probs,
            actions: t.actions.to_vec(),
            obs,
            next_obs: float_tensor(t.next_obs.to_vec(), [p, 1, t.obs_size], &device),
            reward: float_tensor(t.rewards.to_vec(), [p, 1, 1], &device),
            terminated: Tensor::from_data(
                TensorData::new(t.terminated.to_vec(), [p, 1, 1]),
                &device,
            ),
            weight: weights.iter().any(|&w| w != 1.0).then_some(weights),
        };
        let stats = self.update(batch, t.active);
        Ok(stats
            .into_iter()
            .zip(t.active)
            .map(|(s, &a)| a.then_some(s))
            .collect())
    }
}
