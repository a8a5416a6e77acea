//! What Stable-Baselines3's `Monitor`, `EvalCallback` and `StopTrainingOnRewardThreshold` (and
//! burn-train's metrics) give, for [`Trainer::run`]: a [`Monitor`] of the finished episodes
//! (rolling means per β, a progress line), an [`EvalCallback`] that tests the current policies
//! on environments of its own every so many episodes, and a [`StopOnThreshold`] that cancels
//! the run once every β group reaches a return. Each is a value the run's callback feeds:
//!
//! ```
//! use rs_agent::prelude::*;
//!
//! let env = EnvSpec::paper_cartpole();
//! let agents: Vec<AgentSpec> = (0..4).map(|s| AgentSpec::new(s, if s < 2 { -0.01 } else { 0.0 }, 7e-4)).collect();
//! let learner = ActorCriticConfig::new()
//!     .init_for::<Autodiff<DefaultBackend>>(&agents, &*env.make(), &Default::default());
//! let mut trainer = Trainer::new(learner, boxed_envs(agents.iter().map(|_| env.make())), 30)?;
//! let mut monitor = Monitor::new(&agents, 10, 30);
//! let mut eval = EvalCallback::new(10, 5, 7, || boxed_envs((0..4).map(|_| env.make())));
//! let stop = StopOnThreshold::new(500.0); // out of reach: the run spends its budget
//! trainer.run(|t, finished| -> Result<(), Box<dyn std::error::Error>> {
//!     monitor.record(finished);
//!     eval.after_step(t)?;
//!     if stop.reached(&monitor) {
//!         t.cancel_token().cancel();
//!     }
//!     Ok(())
//! })?;
//! assert_eq!(monitor.episodes(), 4 * 30);
//! assert_eq!(monitor.groups().len(), 2); // β = −0.01 and β = 0
//! assert_eq!(eval.history().len(), 3); // after 10, 20 and 30 episodes
//! println!("{}", monitor.line());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! [`Trainer::run`]: crate::Trainer::run

use crate::learner::PopulationLearner;
use crate::ops::PopulationBackend;
use crate::runner::evaluation::{Evaluation, evaluate_policy};
use crate::spec::{AgentSpec, EpisodeRecord};
use crate::trainer::Trainer;
use rs_envs::{Env, EnvError};
use std::collections::VecDeque;
use std::time::Instant;

/// The mean of a window, `None` when it is empty.
fn mean(window: &VecDeque<f64>) -> Option<f64> {
    (!window.is_empty()).then(|| window.iter().sum::<f64>() / window.len() as f64)
}

/// The agents of one β, and the returns of their latest episodes.
#[derive(Debug, Clone)]
pub struct MonitorGroup {
    /// Their β.
    pub beta: f64,
    /// How many agents have this β.
    pub agents: usize,
    /// Episodes they finished.
    pub episodes: u64,
    recent: VecDeque<f64>,
}

impl MonitorGroup {
    /// The mean return of the group's last `window` episodes (over its agents), `None` before
    /// the first.
    pub fn rolling_mean(&self) -> Option<f64> {
        mean(&self.recent)
    }
}

/// Rolling statistics of a run's finished episodes, per β (see the module documentation).
#[derive(Debug, Clone)]
pub struct Monitor {
    window: usize,
    groups: Vec<MonitorGroup>,
    group_of: Vec<usize>,
    recent: VecDeque<f64>,
    episodes: u64,
    total: u64,
    start: Instant,
}

impl Monitor {
    /// A monitor of `agents` (in the learner's order), keeping each β group's last
    /// `window` episodes, for a run of `episodes` per agent.
    pub fn new(agents: &[AgentSpec], window: usize, episodes: u64) -> Self {
        let mut groups: Vec<MonitorGroup> = Vec::new();
        let group_of = agents
            .iter()
            .map(|a| {
                match groups
                    .iter()
                    .position(|g| g.beta.to_bits() == a.beta.to_bits())
                {
                    Some(i) => {
                        groups[i].agents += 1;
                        i
                    }
                    None => {
                        groups.push(MonitorGroup {
                            beta: a.beta,
                            agents: 1,
                            episodes: 0,
                            recent: VecDeque::new(),
                        });
                        groups.len() - 1
                    }
                }
            })
            .collect();
        Monitor {
            window: window.max(1),
            groups,
            group_of,
            recent: VecDeque::new(),
            episodes: 0,
            total: episodes.saturating_mul(agents.len() as u64),
            start: Instant::now(),
        }
    }

    /// Take in the episodes that ended in a step (what [`Trainer::run`]'s callback is given).
    pub fn record(&mut self, finished: &[EpisodeRecord]) {
        for e in finished {
            let Some(&g) = self.group_of.get(e.agent) else {
                continue;
            };
            let group = &mut self.groups[g];
            group.episodes += 1;
            group.recent.push_back(e.episode_return);
            if group.recent.len() > self.window {
                group.recent.pop_front();
            }
            self.recent.push_back(e.episode_return);
            if self.recent.len() > self.window {
                self.recent.pop_front();
            }
            self.episodes += 1;
        }
    }

    /// Episodes finished, all agents together.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// The mean return of the last `window` episodes of all agents together, `None` before
    /// the first (the progress bar's `avg100` in `rs-train`).
    pub fn rolling_mean(&self) -> Option<f64> {
        mean(&self.recent)
    }

    /// The β groups, in the order their first agent comes.
    pub fn groups(&self) -> &[MonitorGroup] {
        &self.groups
    }

    /// One line of progress: `episodes 1200/8000 (15%) · β -0.01: 143.2 · β 0: 120.4 · 2.1 s`.
    pub fn line(&self) -> String {
        let pct = if self.total > 0 {
            100.0 * self.episodes as f64 / self.total as f64
        } else {
            0.0
        };
        let mut parts = vec![format!(
            "episodes {}/{} ({pct:.0}%)",
            self.episodes, self.total
        )];
        for g in &self.groups {
            parts.push(match g.rolling_mean() {
                Some(m) => format!("β {}: {m:.1}", g.beta),
                None => format!("β {}: -", g.beta),
            });
        }
        parts.push(format!("{:.1} s", self.start.elapsed().as_secs_f64()));
        parts.join(" · ")
    }
}

/// Every `every` episodes of the slowest agent, test the current policies on environments of
/// the callback's own (`make_envs()`, one per agent) for `episodes` episodes from `seed`, and
/// keep the result (SB3's `EvalCallback`).
pub struct EvalCallback<F> {
    every: u64,
    next: u64,
    episodes: usize,
    seed: u64,
    make_envs: F,
    history: Vec<(u64, Evaluation)>,
}

impl<F: FnMut() -> Vec<Box<dyn Env + Send>>> EvalCallback<F> {
    /// A callback that evaluates every `every` episodes (at least 1).
    pub fn new(every: u64, episodes: usize, seed: u64, make_envs: F) -> Self {
        let every = every.max(1);
        EvalCallback {
            every,
            next: every,
            episodes,
            seed,
            make_envs,
            history: Vec::new(),
        }
    }

    /// Call after every step: evaluates when the slowest agent has reached the next multiple
    /// of `every` episodes, returning the new evaluation (`None` otherwise).
    pub fn after_step<B: PopulationBackend, L: PopulationLearner<B> + Clone>(
        &mut self,
        trainer: &Trainer<B, L>,
    ) -> Result<Option<&Evaluation>, EnvError> {
        let done = trainer.episodes_range().0;
        if done < self.next {
            return Ok(None);
        }
        self.next = (done / self.every + 1).saturating_mul(self.every);
        let seeds: Vec<u64> = trainer
            .learner_view()
            .agents()
            .iter()
            .map(|a| a.seed)
            .collect();
        let eval = evaluate_policy(
            &trainer.policy(),
            (self.make_envs)(),
            &seeds,
            self.episodes,
            self.seed,
        )?;
        self.history.push((done, eval));
        Ok(self.history.last().map(|(_, e)| e))
    }

    /// Every evaluation so far: (episodes of the slowest agent, the evaluation).
    pub fn history(&self) -> &[(u64, Evaluation)] {
        &self.history
    }

    /// The best pooled mean so far, with its episode count.
    pub fn best(&self) -> Option<(u64, f64)> {
        self.history
            .iter()
            .map(|(n, e)| (*n, e.pooled.mean))
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }
}

/// Stop the run once every β group's rolling mean return is at least `threshold` (SB3's
/// `StopTrainingOnRewardThreshold`), or, with [`Self::reached_by`], an evaluation's pooled mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopOnThreshold {
    /// The return to reach.
    pub threshold: f64,
}

impl StopOnThreshold {
    /// Stop at `threshold`.
    pub fn new(threshold: f64) -> Self {
        StopOnThreshold { threshold }
    }

    /// Whether every group of `monitor` has a rolling mean of at least the threshold.
    pub fn reached(&self, monitor: &Monitor) -> bool {
        !monitor.groups().is_empty()
            && monitor
                .groups()
                .iter()
                .all(|g| g.rolling_mean().is_some_and(|m| m >= self.threshold))
    }

    /// Whether `eval`'s pooled mean is at least the threshold.
    pub fn reached_by(&self, eval: &Evaluation) -> bool {
        eval.pooled.mean >= self.threshold
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(agent: usize, episode_return: f64) -> EpisodeRecord {
        EpisodeRecord {
            agent,
            episode: 0,
            episode_return,
            length: 1,
            mean_certainty_equivalent: 0.0,
            mean_critic_loss: 0.0,
            mean_actor_loss: 0.0,
            terminated: true,
            truncated: false,
        }
    }

    #[test]
    fn groups_by_beta_roll_their_window_and_the_threshold_needs_all() {
        let agents = [
            AgentSpec::new(0, -0.5, 1e-3),
            AgentSpec::new(1, 0.0, 1e-3),
            AgentSpec::new(2, -0.5, 1e-3),
        ];
        let mut m = Monitor::new(&agents, 2, 10);
        assert_eq!(m.groups().len(), 2);
        assert_eq!((m.groups()[0].agents, m.groups()[1].agents), (2, 1));
        m.record(&[record(0, 1.0), record(2, 3.0), record(1, 10.0)]);
        m.record(&[record(0, 5.0)]);
        // the window keeps the last two of group β = −0.5: 3 and 5
        assert_eq!(m.groups()[0].rolling_mean(), Some(4.0));
        assert_eq!(m.groups()[1].rolling_mean(), Some(10.0));
        assert_eq!(m.episodes(), 4);
        // all agents together, the last two: 10 and 5
        assert_eq!(m.rolling_mean(), Some(7.5));
        assert!(
            m.line()
                .starts_with("episodes 4/30 (13%) · β -0.5: 4.0 · β 0: 10.0"),
            "{}",
            m.line()
        );
        assert!(StopOnThreshold::new(4.0).reached(&m));
        assert!(!StopOnThreshold::new(4.5).reached(&m));
        assert!(!StopOnThreshold::new(0.0).reached(&Monitor::new(&agents, 2, 10)));
    }
}
