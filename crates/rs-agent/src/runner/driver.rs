//! The batched environment driver: P environments stepped together with a population learner
//! (the TD actor-critic, which updates after every step, or REINFORCE, which updates each agent
//! at the end of its episodes).
//!
//! Each agent has its own environment (first reset with the agent's seed, as
//! `env.reset(seed=seed)`), its own action stream, and its own episode budget. An environment
//! resets when `terminated || truncated`; truncation is bootstrapped (the learner sees s' and
//! `terminated = false`). An agent whose budget is spent is frozen: its environment no longer
//! steps and its parameters, optimizer moments and step count stay as they were.

use super::stopping::{AuthorsStopping, StopEvent, StopState};
use crate::backends::PopulationBackend;
use crate::learner::{PopulationLearner, Transitions};
use crate::seeding::{Stream, sample_categorical, stream};
use crate::spec::{AgentError, EpisodeRecord, float_tensor};
use burn::tensor::Tensor;
use rs_envs::{Env, NumpyRng, SavedEnv};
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
    /// Sums over the current episode's updates of (certainty equivalent, critic loss, actor
    /// loss).
    pub sums: [f64; 3],
    /// Number of updates summed in `sums`.
    pub updates: u64,
    /// The published stopping rules' statistics (used when the agent has a rule, see
    /// [`PopulationDriver::set_stop_rules`]).
    #[serde(default)]
    pub stop: StopState,
}

impl AgentProgress {
    /// True while the agent still has episodes to train.
    pub fn active(&self) -> bool {
        self.episodes_done < self.episode_budget
    }

    /// True while the agent plays and learns (not stopped by a stopping rule).
    pub fn learning(&self) -> bool {
        self.active() && !self.stop.stopped
    }
}

/// Everything of a driver but its learner, for checkpoints: restoring it continues bit for bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriverState {
    /// Current observations, `P × obs_size`.
    pub obs: Vec<f32>,
    /// Per-agent progress (streams, counters, episode sums).
    pub progress: Vec<AgentProgress>,
    /// The environments.
    pub envs: Vec<SavedEnv>,
}

/// P environments and a population learner, stepped together.
pub struct PopulationDriver<B: PopulationBackend, L: PopulationLearner<B>> {
    learner: L,
    /// While at most three quarters of the agents in training are active: a learner of the active
    /// agents alone and their indices (see [`PopulationDriver::step`]).
    part: Option<(L, Vec<usize>)>,
    /// False once the learner refused to be split.
    splittable: bool,
    envs: Vec<Box<dyn Env + Send>>,
    obs: Vec<f32>,
    progress: Vec<AgentProgress>,
    obs_size: usize,
    num_actions: usize,
    /// Per agent, the published stopping rule it follows, if any.
    stop_rules: Vec<Option<AuthorsStopping>>,
    _backend: std::marker::PhantomData<B>,
}

impl<B: PopulationBackend, L: PopulationLearner<B>> PopulationDriver<B, L> {
    /// A driver for `learner`'s agents, each with its own environment from `envs` and
    /// `episodes` training episodes. Resets every environment with its agent's seed.
    pub fn new(learner: L, mut envs: Vec<Box<dyn Env + Send>>, episodes: u64) -> Self {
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
                updates: 0,
                stop: StopState::default(),
            })
            .collect();
        PopulationDriver {
            stop_rules: vec![None; agents.len()],
            learner,
            part: None,
            splittable: true,
            envs,
            obs,
            progress,
            obs_size,
            num_actions,
            _backend: std::marker::PhantomData,
        }
    }

    /// The driver's state, or `None` if an environment cannot be saved.
    pub fn snapshot(&self) -> Option<DriverState> {
        Some(DriverState {
            obs: self.obs.clone(),
            progress: self.progress.clone(),
            envs: self.envs.iter().map(|e| e.save()).collect::<Option<_>>()?,
        })
    }

    /// The first agent whose environment cannot be saved (a user-defined one), if any.
    pub fn first_unsaveable(&self) -> Option<usize> {
        self.envs.iter().position(|e| e.save().is_none())
    }

    /// A driver continuing from a saved state with `learner` and `envs`, both restored from
    /// the same checkpoint (`crate::checkpoint::read_learner`, `restore_envs`).
    pub fn from_state(learner: L, state: DriverState, envs: Vec<Box<dyn Env + Send>>) -> Self {
        assert_eq!(
            envs.len(),
            learner.agents().len(),
            "one environment per agent"
        );
        PopulationDriver {
            stop_rules: vec![None; envs.len()],
            obs_size: envs[0].observation_size(),
            num_actions: envs[0].num_actions(),
            learner,
            part: None,
            splittable: true,
            envs,
            obs: state.obs,
            progress: state.progress,
            _backend: std::marker::PhantomData,
        }
    }

    /// The learner of the whole population (up to date: a part trained alone is written
    /// back first).
    pub fn learner(&mut self) -> &L {
        self.merge_part();
        &self.learner
    }

    /// The learner of the whole population without `&mut self`: borrowed when no part of it
    /// trains alone, else a copy with the part written in (see [`Self::learner`]).
    pub fn learner_view(&self) -> std::borrow::Cow<'_, L>
    where
        L: Clone,
    {
        match &self.part {
            None => std::borrow::Cow::Borrowed(&self.learner),
            Some((part, keep)) => {
                let mut whole = self.learner.clone();
                whole.absorb(part.clone(), keep);
                std::borrow::Cow::Owned(whole)
            }
        }
    }

    /// The learner, mutably (see [`Self::learner`]).
    pub fn learner_mut(&mut self) -> &mut L {
        self.merge_part();
        &mut self.learner
    }

    /// The learner, by value.
    pub fn into_learner(mut self) -> L {
        self.merge_part();
        self.learner
    }

    fn merge_part(&mut self) {
        if let Some((part, keep)) = self.part.take() {
            self.learner.absorb(part, &keep);
        }
    }

    /// When at most three quarters of the agents in training are still active (and there are
    /// at least [`Self::MIN_SPLIT`]), train a learner of the active agents alone: a population
    /// step costs in proportion to its size, and late in a run most agents have spent their
    /// budgets while a few slow ones go on. (A split copies the active agents' parameters and
    /// optimizer state once; a population of 700 splits about 18 times on its way down to 4.)
    fn maybe_split(&mut self) {
        if !self.splittable {
            return;
        }
        let in_training = self
            .part
            .as_ref()
            .map_or(self.progress.len(), |(_, k)| k.len());
        let active: Vec<usize> = (0..self.progress.len())
            .filter(|&k| self.progress[k].active())
            .collect();
        if !super::should_shrink(active.len(), in_training) {
            return;
        }
        self.merge_part();
        match self.learner.select_agents(&active) {
            Some(part) => self.part = Some((part, active)),
            None => self.splittable = false,
        }
    }

    /// How many agents the learner currently trains (all, or the active part).
    pub fn agents_in_training(&self) -> usize {
        self.part
            .as_ref()
            .map_or(self.progress.len(), |(_, k)| k.len())
    }

    /// The smallest population worth splitting.
    pub const MIN_SPLIT: usize = super::MIN_SHRINK;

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
        self.merge_part(); // frozen agents may be active again
    }

    /// Give each agent the published stopping rule it follows (`None`: learn for the whole
    /// budget), and apply the learning-rate factors its statistics hold (only checkpoints of
    /// the earlier reading of rule 2, a rate cut, have any). Agents stopped by a rule keep
    /// playing their episodes without learning.
    pub fn set_stop_rules(&mut self, rules: Vec<Option<AuthorsStopping>>) {
        assert_eq!(rules.len(), self.progress.len(), "one rule per agent");
        self.merge_part();
        for (k, p) in self.progress.iter().enumerate() {
            if p.stop.rate_factor != 1.0 {
                self.learner.set_rate_factor(k, p.stop.rate_factor);
            }
        }
        self.stop_rules = rules;
    }

    /// Give each agent its own episode budget.
    pub fn set_episode_budgets(&mut self, budgets: &[u64]) {
        assert_eq!(budgets.len(), self.progress.len(), "one budget per agent");
        for (p, &b) in self.progress.iter_mut().zip(budgets) {
            p.episode_budget = b;
        }
        self.merge_part(); // frozen agents may be active again
    }

    /// One environment step and the learner's updates for every active agent. Returns the
    /// episodes that ended in this step, and the actions taken (inactive agents: `None`).
    ///
    /// The learner sees the agents in training: all of them, or, once at most three quarters
    /// are active, a part made of the active ones (see [`PopulationLearner::select_agents`]).
    pub fn step(&mut self) -> Result<(Vec<EpisodeRecord>, Vec<Option<usize>>), AgentError> {
        self.maybe_split();
        let p = self.progress.len();
        let d = self.obs_size;
        let n_act = self.num_actions;
        let (learner, rows): (&mut L, Vec<usize>) = match &mut self.part {
            Some((part, keep)) => (part, keep.clone()),
            None => (&mut self.learner, (0..p).collect()),
        };
        let q = rows.len();
        let device = learner.device().clone();
        let active: Vec<bool> = rows.iter().map(|&k| self.progress[k].active()).collect();
        let learning: Vec<bool> = rows.iter().map(|&k| self.progress[k].learning()).collect();
        let obs_rows: Vec<f32> = rows
            .iter()
            .flat_map(|&k| self.obs[k * d..(k + 1) * d].iter().copied())
            .collect();
        let obs: Tensor<B, 3> = float_tensor(obs_rows.clone(), [q, 1, d], &device);
        let scales: Vec<f64> = (0..q).map(|i| learner.reward_scale(i)).collect();

        // Act: each agent samples from its own π(·|s) with its own stream.
        let (probs, pending) = learner.act(obs.clone());
        let mut actions = vec![None; p];
        let mut action_ids = vec![0usize; q];
        let mut rewards = vec![0f32; q];
        let mut terminated = vec![false; q];
        let mut truncated = vec![false; q];
        let mut next_obs = obs_rows.clone();
        let mut done = vec![false; q];
        let steps_in_episode: Vec<u64> = rows
            .iter()
            .map(|&k| self.progress[k].step_in_episode)
            .collect();
        for (i, &k) in rows.iter().enumerate() {
            if !active[i] {
                continue;
            }
            let prog = &mut self.progress[k];
            let a = sample_categorical(&probs[i * n_act..(i + 1) * n_act], &mut prog.action_rng);
            let step = self.envs[k].step(a)?;
            actions[k] = Some(a);
            action_ids[i] = a;
            rewards[i] = (step.reward * scales[i]) as f32;
            terminated[i] = step.terminated;
            truncated[i] = step.truncated;
            next_obs[i * d..(i + 1) * d].copy_from_slice(&step.observation);
            done[i] = step.terminated || step.truncated;
            prog.episode_return += step.reward;
        }

        // Learn.
        let transitions = Transitions {
            obs: &obs_rows,
            next_obs: &next_obs,
            actions: &action_ids,
            rewards: &rewards,
            terminated: &terminated,
            done: &done,
            step_in_episode: &steps_in_episode,
            active: &learning,
            obs_size: d,
        };
        let stats = learner.learn(pending, obs, &transitions)?;

        let mut finished = Vec::new();
        for (i, &k) in rows.iter().enumerate() {
            if !active[i] {
                continue;
            }
            let prog = &mut self.progress[k];
            if let Some(s) = stats[i] {
                if !(s.critic_loss.is_finite() && s.actor_loss.is_finite()) {
                    return Err(AgentError::NonFinite {
                        agent: k,
                        episode: prog.episodes_done,
                        step: prog.step_in_episode,
                        critic_loss: s.critic_loss,
                        actor_loss: s.actor_loss,
                    });
                }
                prog.sums[0] += f64::from(s.certainty_equivalent) / scales[i];
                prog.sums[1] += f64::from(s.critic_loss);
                prog.sums[2] += f64::from(s.actor_loss);
                prog.updates += 1;
            }
            prog.step_in_episode += 1;
            prog.total_steps += 1;
            if done[i] {
                let n = prog.updates.max(1) as f64;
                finished.push(EpisodeRecord {
                    agent: k,
                    episode: prog.episodes_done,
                    episode_return: prog.episode_return,
                    length: prog.step_in_episode,
                    mean_certainty_equivalent: prog.sums[0] / n,
                    mean_critic_loss: prog.sums[1] / n,
                    mean_actor_loss: prog.sums[2] / n,
                    terminated: terminated[i],
                    truncated: truncated[i],
                });
                if let Some(rule) = self.stop_rules[k] {
                    // sets `stopped`: the agent learns no more from its next step on
                    let _: Option<StopEvent> = prog.stop.after_episode(rule, prog.episode_return);
                }
                prog.episodes_done += 1;
                prog.step_in_episode = 0;
                prog.episode_return = 0.0;
                prog.sums = [0.0; 3];
                prog.updates = 0;
            }
            super::next_observation(
                self.envs[k].as_mut(),
                &next_obs[i * d..(i + 1) * d],
                done[i],
                &mut self.obs[k * d..(k + 1) * d],
            );
        }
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
