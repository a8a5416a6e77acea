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
use crate::learner::{PopulationLearner, Transitions, UpdateStats};
use crate::nn::Actor;
use crate::ops::{PopulationBackend, PopulationOps};
use crate::seeding::{Stream, sample_categorical, stream};
use crate::spec::{AgentError, EpisodeRecord, float_tensor};
use burn::module::AutodiffModule;
use burn::tensor::Tensor;
use rs_envs::{Env, NumpyRng, SavedEnv};
use serde::{Deserialize, Serialize};

mod step;
use step::Agents;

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

impl DriverState {
    /// Refuse counters no run reaches (above [`rs_envs::COUNTER_LIMIT`]: only damage gives
    /// them, and continuing from them could overflow) and stopping-rule state no run has (a
    /// rate factor outside (0, 1], means that are not finite); `Err` names the field
    /// (`driver.progress[3].total_steps`).
    pub fn check_counters(&self) -> Result<(), String> {
        for (k, q) in self.progress.iter().enumerate() {
            for (name, v) in [
                ("episodes_done", q.episodes_done),
                ("episode_budget", q.episode_budget),
                ("step_in_episode", q.step_in_episode),
                ("total_steps", q.total_steps),
                ("updates", q.updates),
            ] {
                if v > rs_envs::COUNTER_LIMIT {
                    return Err(format!(
                        "driver.progress[{k}].{name} is {v}, above {} (not a count a run \
                         reaches)",
                        rs_envs::COUNTER_LIMIT
                    ));
                }
            }
            let s = &q.stop;
            if !(s.rate_factor > 0.0 && s.rate_factor <= 1.0) {
                return Err(format!(
                    "driver.progress[{k}].stop.rate_factor is {}, not a factor in (0, 1]",
                    s.rate_factor
                ));
            }
            if !s.loop_mean.is_finite() || s.loop_means.iter().any(|m| !m.is_finite()) {
                return Err(format!(
                    "driver.progress[{k}].stop holds a loop mean that is not finite"
                ));
            }
        }
        Ok(())
    }
}

/// The population as the driver steps it once it has split (see [`PopulationDriver::step`]).
struct Split<B: PopulationBackend, L> {
    /// A learner of the agents that learned when it was made, and their indices (`None`: no
    /// agent learned).
    learners: Option<(L, Vec<usize>)>,
    /// The actors (on the inner backend) of the agents that a stopping rule had stopped while
    /// they had episodes left, and their indices (`None`: none had). These agents play on and
    /// never learn, so their parameters stay those of the whole learner.
    players: Option<(Actor<B::InnerBackend>, Vec<usize>)>,
}

/// The learner's observation size and action count, once `envs` are known to fit it: at least
/// one agent, one environment per agent, each with the learner's spaces.
pub fn check_spaces<B: PopulationBackend, L: PopulationLearner<B>>(
    learner: &L,
    envs: &[Box<dyn Env + Send>],
) -> Result<(usize, usize), AgentError> {
    let p = learner.agents().len();
    if p == 0 {
        return Err(AgentError::Mismatch(
            "the learner has no agents: a population needs at least one".into(),
        ));
    }
    if envs.len() != p {
        return Err(AgentError::Mismatch(format!(
            "{} environments for {p} agents: one environment per agent",
            envs.len()
        )));
    }
    let (d, n) = learner.actor().spaces();
    for (k, e) in envs.iter().enumerate() {
        if (e.observation_size(), e.num_actions()) != (d, n) {
            return Err(AgentError::Mismatch(format!(
                "agent {k}'s environment has observations of {} values and {} actions, the \
                 learner {d} and {n}: build the learner for this environment (init_for)",
                e.observation_size(),
                e.num_actions()
            )));
        }
    }
    Ok((d, n))
}

/// P environments and a population learner, stepped together.
pub struct PopulationDriver<B: PopulationBackend, L: PopulationLearner<B>> {
    learner: L,
    /// Once at most seven eighths of a part's agents still do what it steps them for (learn,
    /// or play): the population as parts of their own (see [`PopulationDriver::step`]).
    split: Option<Split<B, L>>,
    /// False once the learner refused to be split.
    splittable: bool,
    envs: Vec<Box<dyn Env + Send>>,
    obs: Vec<f32>,
    progress: Vec<AgentProgress>,
    obs_size: usize,
    num_actions: usize,
    /// Per agent, the published stopping rule it follows, if any.
    stop_rules: Vec<Option<AuthorsStopping>>,
}

impl<B: PopulationBackend, L: PopulationLearner<B>> PopulationDriver<B, L> {
    /// A driver for `learner`'s agents, each with its own environment from `envs` and
    /// `episodes` training episodes. Resets every environment with its agent's seed. Refused
    /// ([`AgentError::Mismatch`], [`AgentError::BadEnvironment`]): no agent, not one
    /// environment per agent, an environment whose spaces are not the learner's, a first
    /// observation of another length or not finite.
    pub fn new(
        learner: L,
        mut envs: Vec<Box<dyn Env + Send>>,
        episodes: u64,
    ) -> Result<Self, AgentError> {
        let agents = learner.agents().to_vec();
        let (obs_size, num_actions) = check_spaces(&learner, &envs)?;
        let mut obs = Vec::with_capacity(agents.len() * obs_size);
        for (k, (env, a)) in envs.iter_mut().zip(&agents).enumerate() {
            let first = env.reset(Some(a.seed));
            if let Some(why) = super::observation_fault(&first, obs_size) {
                return Err(AgentError::BadEnvironment {
                    agent: k,
                    what: format!("returned {why} from reset(seed = {})", a.seed),
                });
            }
            obs.extend_from_slice(&first);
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
        Ok(PopulationDriver {
            stop_rules: vec![None; agents.len()],
            learner,
            split: None,
            splittable: true,
            envs,
            obs,
            progress,
            obs_size,
            num_actions,
        })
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
            split: None,
            splittable: true,
            envs,
            obs: state.obs,
            progress: state.progress,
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
        match self.split.as_ref().and_then(|s| s.learners.as_ref()) {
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

    /// Write the learning part back into the whole learner and step the population whole
    /// again (the players, who never learn, have nothing to write back).
    fn merge_part(&mut self) {
        if let Some(Split {
            learners: Some((part, keep)),
            ..
        }) = self.split.take()
        {
            self.learner.absorb(part, &keep);
        }
    }

    /// Split the population when at most seven eighths of a part's agents still do what it
    /// steps them for (and it has at least [`Self::MIN_SPLIT`]): the agents that learn become
    /// a learner of their own, and the agents that a stopping rule stopped, which play on
    /// without learning, one that only acts. A population step costs in proportion to its
    /// size, and acting alone costs a fraction of a learning update: late in a run most agents
    /// have spent their budgets while a few slow ones go on, and the published code's rules
    /// stop most `authors` agents from learning long before their budgets are spent. (A split
    /// copies the parts' parameters and optimizer state once; a population of 700 splits about
    /// 40 times on its way down to 4.)
    fn maybe_split(&mut self) {
        if !self.splittable {
            return;
        }
        let p = self.progress.len();
        let learning = |k: &usize| self.progress[*k].learning();
        let learning_now = (0..p).filter(learning).count();
        let (learner_rows, players_now) = match &self.split {
            None => (p, None),
            Some(s) => (
                s.learners.as_ref().map_or(0, |(_, rows)| rows.len()),
                s.players.as_ref().map(|(_, rows)| {
                    let playing = rows.iter().filter(|&&k| self.progress[k].active()).count();
                    (rows.len(), playing)
                }),
            ),
        };
        let stale = |rows: usize, useful: usize| rows >= Self::MIN_SPLIT && useful * 8 <= rows * 7;
        if !(stale(learner_rows, learning_now)
            || players_now.is_some_and(|(rows, playing)| stale(rows, playing)))
        {
            return;
        }
        let learning: Vec<usize> = (0..p).filter(learning).collect();
        let playing: Vec<usize> = (0..p)
            .filter(|&k| self.progress[k].active() && self.progress[k].stop.stopped)
            .collect();
        self.merge_part();
        let learners = match learning.is_empty() {
            true => None,
            false => match self.learner.select_agents(&learning) {
                Some(part) => Some((part, learning)),
                None => {
                    self.splittable = false;
                    return;
                }
            },
        };
        let players =
            (!playing.is_empty()).then(|| (self.learner.actor().valid().select(&playing), playing));
        self.split = Some(Split { learners, players });
    }

    /// How many agents the learner currently trains (all, or the learning part; 0 once none
    /// learns).
    pub fn agents_in_training(&self) -> usize {
        match &self.split {
            None => self.progress.len(),
            Some(s) => s.learners.as_ref().map_or(0, |(_, rows)| rows.len()),
        }
    }

    /// How many agents play without learning in a part of their own (stopped by a rule).
    pub fn agents_playing_apart(&self) -> usize {
        self.split
            .as_ref()
            .and_then(|s| s.players.as_ref())
            .map_or(0, |(_, rows)| rows.len())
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
    /// episodes that ended in this step (by agent), and the actions taken (inactive agents:
    /// `None`).
    ///
    /// The learner sees the agents in training: all of them, or, once the population has split
    /// (see [`Self::maybe_split`] and [`PopulationLearner::select_agents`]), a part made of
    /// the agents that learn, while the agents that a stopping rule stopped act from a part of
    /// their own. Every agent's arithmetic is its own, whatever the part.
    pub fn step(&mut self) -> Result<(Vec<EpisodeRecord>, Vec<Option<usize>>), AgentError> {
        self.maybe_split();
        let p = self.progress.len();
        let mut agents = Agents {
            envs: &mut self.envs,
            obs: &mut self.obs,
            progress: &mut self.progress,
            stop_rules: &self.stop_rules,
            obs_size: self.obs_size,
            num_actions: self.num_actions,
            actions: vec![None; p],
            finished: Vec::new(),
        };
        match &mut self.split {
            None => agents.learn(&mut self.learner, &(0..p).collect::<Vec<_>>())?,
            Some(split) => {
                if let Some((learner, rows)) = &mut split.learners {
                    agents.learn(learner, rows)?;
                }
                if let Some((players, rows)) = &split.players {
                    agents.act(players, rows)?;
                }
                // the order of a population stepped whole (one episode an agent at most)
                agents.finished.sort_by_key(|e| e.agent);
            }
        }
        Ok((agents.finished, agents.actions))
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
