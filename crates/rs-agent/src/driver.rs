//! The batched environment driver: P environments stepped together with a population of TD
//! actor-critic agents, one update after every step.
//!
//! Each agent has its own environment (first reset with the agent's seed, as
//! `env.reset(seed=seed)`), its own action stream, and its own episode budget. An environment
//! resets when `terminated || truncated`; truncation is bootstrapped (the learner sees s' and
//! `terminated = false`). An agent whose budget is spent is frozen: its environment no longer
//! steps and its parameters, optimizer moments and step count stay as they were.

use crate::actor_critic::{ActorCritic, TdBatch};
use crate::seeding::{Stream, sample_categorical, stream};
use crate::{AgentError, EpisodeRecord, float_tensor};
use burn::tensor::backend::AutodiffBackend;
use burn::tensor::{Bool, Int, Tensor, TensorData};
use rs_envs::{Env, NumpyRng};
use serde::{Deserialize, Serialize};

/// Where one agent is in its training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentProgress {
    /// The agent's action stream.
    pub action_rng: NumpyRng,
    /// Episodes completed.
    pub episodes_done: u64,
    /// Episode budget.
    pub episode_budget: u64,
    /// Steps taken in the current episode.
    pub step_in_episode: u64,
    /// Environment steps taken in total.
    pub total_steps: u64,
    /// Undiscounted, unscaled return of the current episode so far.
    pub episode_return: f64,
    /// Sums over the current episode of (certainty equivalent, critic loss, actor loss).
    pub sums: [f64; 3],
}

impl AgentProgress {
    /// True while the agent still has episodes to train.
    pub fn active(&self) -> bool {
        self.episodes_done < self.episode_budget
    }
}

/// P environments and a population learner, stepped together.
pub struct PopulationDriver<B: AutodiffBackend> {
    /// The learner.
    pub learner: ActorCritic<B>,
    envs: Vec<Box<dyn Env + Send>>,
    obs: Vec<f32>,
    progress: Vec<AgentProgress>,
    obs_size: usize,
    num_actions: usize,
}

impl<B: AutodiffBackend> PopulationDriver<B> {
    /// A driver for `learner`'s agents, each with its own environment from `envs` and
    /// `episodes` training episodes. Resets every environment with its agent's seed.
    pub fn new(learner: ActorCritic<B>, mut envs: Vec<Box<dyn Env + Send>>, episodes: u64) -> Self {
        let agents = learner.agents().to_vec();
        assert_eq!(envs.len(), agents.len(), "one environment per agent");
        let obs_size = envs[0].observation_size();
        let num_actions = envs[0].num_actions();
        let mut obs = Vec::with_capacity(agents.len() * obs_size);
        for (env, a) in envs.iter_mut().zip(&agents) {
            obs.extend_from_slice(&env.reset(Some(a.seed)));
        }
        let progress = agents
            .iter()
            .map(|a| AgentProgress {
                action_rng: stream(a.seed, Stream::Actions),
                episodes_done: 0,
                episode_budget: episodes,
                step_in_episode: 0,
                total_steps: 0,
                episode_return: 0.0,
                sums: [0.0; 3],
            })
            .collect();
        PopulationDriver {
            learner,
            envs,
            obs,
            progress,
            obs_size,
            num_actions,
        }
    }

    /// Per-agent progress.
    pub fn progress(&self) -> &[AgentProgress] {
        &self.progress
    }

    /// True once every agent has spent its episode budget.
    pub fn is_done(&self) -> bool {
        self.progress.iter().all(|p| !p.active())
    }

    /// Change every agent's episode budget (to continue a run further).
    pub fn set_episode_budget(&mut self, episodes: u64) {
        for p in &mut self.progress {
            p.episode_budget = episodes;
        }
    }

    /// Give each agent its own episode budget.
    pub fn set_episode_budgets(&mut self, budgets: &[u64]) {
        assert_eq!(budgets.len(), self.progress.len(), "one budget per agent");
        for (p, &b) in self.progress.iter_mut().zip(budgets) {
            p.episode_budget = b;
        }
    }

    /// One environment step and one update for every active agent. Returns the episodes that
    /// ended in this step, and the actions taken (inactive agents: `None`).
    pub fn step(&mut self) -> Result<(Vec<EpisodeRecord>, Vec<Option<usize>>), AgentError> {
        let p = self.progress.len();
        let d = self.obs_size;
        let device = self.learner.device().clone();
        let active: Vec<bool> = self.progress.iter().map(AgentProgress::active).collect();
        let obs: Tensor<B, 3> = float_tensor(self.obs.clone(), [p, 1, d], &device);

        // Act: π(·|s) from the autodiff forward pass whose graph the update reuses.
        let log_probs = self.learner.actor.log_probs(obs.clone());
        let probs: Vec<f32> = log_probs
            .clone()
            .inner()
            .exp()
            .into_data()
            .iter::<f32>()
            .collect();
        let gamma = self.learner.config().gamma;
        let scale = self.learner.config().reward_scale;
        let discount_weighting = self.learner.config().variant.discount_weighting;

        let mut actions = vec![None; p];
        let mut action_ids = vec![0i64; p];
        let mut rewards = vec![0f32; p];
        let mut terminated = vec![false; p];
        let mut weights = vec![1f32; p];
        let mut next_obs = self.obs.clone();
        let mut done = vec![false; p];
        for k in 0..p {
            if !active[k] {
                continue;
            }
            let prog = &mut self.progress[k];
            let a = sample_categorical(
                &probs[k * self.num_actions..(k + 1) * self.num_actions],
                &mut prog.action_rng,
            );
            let step = self.envs[k].step(a)?;
            actions[k] = Some(a);
            action_ids[k] = a as i64;
            rewards[k] = (step.reward * scale) as f32;
            terminated[k] = step.terminated;
            if discount_weighting {
                weights[k] = gamma.powi(prog.step_in_episode as i32) as f32;
            }
            next_obs[k * d..(k + 1) * d].copy_from_slice(&step.observation);
            done[k] = step.terminated || step.truncated;
            prog.episode_return += step.reward;
        }

        let column = |v: Vec<f32>| float_tensor::<B, 3>(v, [p, 1, 1], &device);
        let batch = TdBatch {
            log_probs,
            actions: Tensor::<B, 3, Int>::from_data(
                TensorData::new(action_ids, [p, 1, 1]),
                &device,
            ),
            obs,
            next_obs: float_tensor(next_obs.clone(), [p, 1, d], &device),
            reward: column(rewards),
            terminated: Tensor::<B, 3, Bool>::from_data(
                TensorData::new(terminated, [p, 1, 1]),
                &device,
            ),
            weight: column(weights),
        };
        let stats = self.learner.update(batch, &active);

        let mut finished = Vec::new();
        for k in 0..p {
            if !active[k] {
                continue;
            }
            let s = stats[k];
            let prog = &mut self.progress[k];
            if !(s.critic_loss.is_finite() && s.actor_loss.is_finite()) {
                return Err(AgentError::NonFinite {
                    agent: k,
                    episode: prog.episodes_done,
                    step: prog.step_in_episode,
                    critic_loss: s.critic_loss,
                    actor_loss: s.actor_loss,
                });
            }
            prog.step_in_episode += 1;
            prog.total_steps += 1;
            prog.sums[0] += f64::from(s.certainty_equivalent) / scale;
            prog.sums[1] += f64::from(s.critic_loss);
            prog.sums[2] += f64::from(s.actor_loss);
            if done[k] {
                let n = prog.step_in_episode as f64;
                finished.push(EpisodeRecord {
                    agent: k,
                    episode: prog.episodes_done,
                    episode_return: prog.episode_return,
                    length: prog.step_in_episode,
                    mean_certainty_equivalent: prog.sums[0] / n,
                    mean_critic_loss: prog.sums[1] / n,
                    mean_actor_loss: prog.sums[2] / n,
                });
                prog.episodes_done += 1;
                prog.step_in_episode = 0;
                prog.episode_return = 0.0;
                prog.sums = [0.0; 3];
                let o = self.envs[k].reset(None);
                next_obs[k * d..(k + 1) * d].copy_from_slice(&o);
            }
        }
        self.obs = next_obs;
        Ok((finished, actions))
    }

    /// Step until every agent has spent its budget, calling `on_episode` for each finished
    /// episode.
    pub fn run(&mut self, mut on_episode: impl FnMut(&EpisodeRecord)) -> Result<(), AgentError> {
        while !self.is_done() {
            let (finished, _) = self.step()?;
            finished.iter().for_each(&mut on_episode);
        }
        Ok(())
    }
}
