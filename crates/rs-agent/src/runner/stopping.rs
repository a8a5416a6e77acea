//! The published code's stopping rules ([`crate::variant::StopRule::Authors`]), per agent.
//!
//! As `rsrl.py` of MavridisChristos/RiskSensitiveRL reads at ea1378e (2023-04-05, the commit
//! that added the run scripts `run-cartpole-ac.py` and `run-acrobot-ac.py`) and at ae02430
//! (the same for every argument the scripts pass): training runs in loops of 10 episodes;
//! after each loop its mean return `avg` (the running mean `avg ← avg + (score − avg)/(i+1)`)
//! is appended to `training_avg`. With L = max(10% of the 200 loops, 20) = 20 and the
//! sensitivity int(2% of the return range 200) = 4:
//!
//! ```text
//! rule 1 (cut_lr >= 0: both run scripts, Cart-Pole cut_lr = 0 and Acrobot cut_lr = 1):
//!     once len(training_avg) > 3L and max − min of the last L loop means < 4:
//!     stop learning for good
//! rule 2 (cut_lr == 1: Acrobot's run script):
//!     once len(training_avg) > L and the last L/2 loop means are all at the goal (≥ −100):
//!     stop learning for good (the rate cut `lr = 0.01*lr` is commented out)
//! ```
//!
//! Both are checked after every loop, rule 1 first; an agent stopped by either keeps playing
//! its episodes without updates. Earlier readings of the code (commit 69629ca) differ: there
//! rule 1 was Cart-Pole's alone and rule 2 cut the rate instead of stopping.

use serde::{Deserialize, Serialize};

/// Episodes per loop (`nepochs`).
pub const LOOP_EPISODES: u32 = 10;
/// L = max(int(0.1 · 200 loops), 20).
pub const WINDOW: usize = 20;
/// int(0.02 · |goal_max − goal_min|) for a 200-step episode cap (the built-in environments';
/// another environment's is [`AuthorsStopping::sensitivity`]).
pub const SENSITIVITY: f64 = 4.0;

pub use crate::variant::AuthorsStopping;

/// What a finished episode did to the agent's learning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopEvent {
    /// The agent stops learning from its next step on, by rule 1 (flat loop means).
    Flat,
    /// The agent stops learning from its next step on, by rule 2 (at the goal).
    AtGoal,
}

/// One agent's loop statistics under the published rules (saved in checkpoints).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StopState {
    /// Running mean of the current loop's returns.
    pub loop_mean: f64,
    /// Episodes in the current loop.
    pub loop_episodes: u32,
    /// The means of the finished loops (`training_avg`).
    pub loop_means: Vec<f64>,
    /// A rule has fired: the agent learns no more.
    pub stopped: bool,
    /// The learning rates' factor. Always 1 under the rules as the published run scripts
    /// apply them; checkpoints written under the earlier reading (rule 2 as a rate cut) hold
    /// their factor here and resume with it.
    #[serde(default = "one")]
    pub rate_factor: f64,
}

fn one() -> f64 {
    1.0
}

impl Default for StopState {
    fn default() -> Self {
        StopState {
            loop_mean: 0.0,
            loop_episodes: 0,
            loop_means: Vec::new(),
            stopped: false,
            rate_factor: 1.0,
        }
    }
}

impl StopState {
    /// Record a finished episode's return; returns the rule that stopped learning, if one
    /// fired now.
    pub fn after_episode(
        &mut self,
        rule: AuthorsStopping,
        episode_return: f64,
    ) -> Option<StopEvent> {
        // avg = avg + 1/(i+1) * (score - avg)
        let i = f64::from(self.loop_episodes);
        self.loop_mean += 1.0 / (i + 1.0) * (episode_return - self.loop_mean);
        self.loop_episodes += 1;
        if self.loop_episodes < LOOP_EPISODES {
            return None;
        }
        self.loop_means.push(self.loop_mean);
        self.loop_mean = 0.0;
        self.loop_episodes = 0;
        if self.stopped {
            return None;
        }
        let n = self.loop_means.len();
        // rule 1: len(training_avg) > 3L and |max − min| of the last L < sensitivity
        if n > 3 * WINDOW {
            let last = &self.loop_means[n - WINDOW..];
            let max = last.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let min = last.iter().copied().fold(f64::INFINITY, f64::min);
            if (max - min).abs() < rule.sensitivity {
                self.stopped = true;
                return Some(StopEvent::Flat);
            }
        }
        // rule 2: len(training_avg) > L and all of the last L/2 at the goal
        if let Some(goal) = rule.goal
            && n > WINDOW
            && self.loop_means[n - WINDOW / 2..].iter().all(|&m| m >= goal)
        {
            self.stopped = true;
            return Some(StopEvent::AtGoal);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feed `loops` loop means (each loop: ten equal returns); the episode index (0-based)
    /// of every event.
    fn run(rule: AuthorsStopping, loops: &[f64]) -> (StopState, Vec<(usize, StopEvent)>) {
        let mut s = StopState::default();
        let mut events = Vec::new();
        for (l, &m) in loops.iter().enumerate() {
            for e in 0..10 {
                if let Some(ev) = s.after_episode(rule, m) {
                    events.push((l * 10 + e, ev));
                }
            }
        }
        (s, events)
    }

    const ACROBOT: AuthorsStopping = AuthorsStopping::flat_or_goal(-100.0);

    #[test]
    fn flat_rule_fires_after_more_than_sixty_loops_of_flat_means() {
        // Rising means for 41 loops, then flat (spread 3.9 < 4): the last 20 are flat from
        // loop 60 on, but the rule needs more than 60 loops: it fires at the end of loop 61
        // (episode 610, 0-based 609).
        let mut loops: Vec<f64> = (0..41).map(|l| 10.0 * l as f64).collect();
        loops.extend((0..30).map(|l| 500.0 + if l % 2 == 0 { 0.0 } else { 3.9 }));
        let (s, events) = run(AuthorsStopping::flat(), &loops);
        assert_eq!(events, vec![(609, StopEvent::Flat)]);
        assert!(s.stopped);
    }

    #[test]
    fn flat_rule_needs_a_spread_below_four() {
        // Alternating 500 and 504: spread exactly 4 is not < 4.
        let loops: Vec<f64> = (0..100).map(|l| 500.0 + 4.0 * (l % 2) as f64).collect();
        let (s, events) = run(AuthorsStopping::flat(), &loops);
        assert!(events.is_empty() && !s.stopped);
        // Constant from the start: fires at the end of loop 61 (the 61st loop, >60 loops done).
        let (_, events) = run(AuthorsStopping::flat(), &[200.0; 100]);
        assert_eq!(events, vec![(609, StopEvent::Flat)]);
    }

    #[test]
    fn loop_mean_is_the_running_mean_of_ten_returns() {
        let mut s = StopState::default();
        let returns = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0];
        for r in returns {
            s.after_episode(AuthorsStopping::flat(), r);
        }
        assert_eq!(s.loop_means, vec![5.5]);
        assert_eq!(s.loop_episodes, 0);
    }

    #[test]
    fn acrobot_stopped_by_rule_1_before_it_reaches_the_goal() {
        // Stuck at −200 (the cap) with a spread under 4: rule 1 applies to Acrobot too and
        // stops learning at loop 61, although no loop came near the goal.
        let loops: Vec<f64> = (0..100).map(|l| -200.0 + (l % 3) as f64).collect();
        let (s, events) = run(ACROBOT, &loops);
        assert_eq!(events, vec![(609, StopEvent::Flat)]);
        assert!(s.stopped && s.loop_means.iter().all(|&m| m < -100.0));
    }

    #[test]
    fn rule_2_fires_at_loop_21_not_at_loop_20() {
        // Every loop at the goal from the first: after loop 20 there are 20 loops, not more
        // than L = 20, so nothing; after loop 21 the last 10 are at the goal: stop (0-based
        // episode 209).
        let (_, events) = run(ACROBOT, &[-90.0; 21]);
        assert_eq!(events, vec![(209, StopEvent::AtGoal)]);
        let (s, events) = run(ACROBOT, &[-90.0; 20]);
        assert!(events.is_empty() && !s.stopped);
        // −100 counts as the goal (≥); −100.1 does not.
        let (_, events) = run(ACROBOT, &[-100.0; 21]);
        assert_eq!(events, vec![(209, StopEvent::AtGoal)]);
        let (_, events) = run(ACROBOT, &[-100.1; 40]);
        assert!(events.is_empty());
        // Nine of the last ten at the goal is not enough.
        // Loop 16 (0-based 15) off the goal keeps it in the last ten until loop 26.
        let mut loops = vec![-90.0; 30];
        loops[15] = -150.0;
        let (_, events) = run(ACROBOT, &loops);
        assert_eq!(events, vec![(259, StopEvent::AtGoal)]);
    }

    #[test]
    fn an_acrobot_agent_at_the_goal_from_loop_3_stops_after_loop_21() {
        // Two loops far off, then the goal from loop 3 on: rule 2 waits for more than 20
        // loops, so the agent learns until the end of loop 21 (episode 210), not loop 12.
        let mut loops = vec![-200.0, -180.0];
        loops.extend([-80.0; 70]);
        let (s, events) = run(ACROBOT, &loops);
        assert_eq!(events, vec![(209, StopEvent::AtGoal)]);
        assert!(s.stopped);
        assert_eq!(
            s.loop_means.len(),
            72,
            "it keeps playing and counting its loops"
        );
        // Cart-Pole has no rule 2: the same means never stop it before rule 1.
        let (_, events) = run(AuthorsStopping::flat(), &loops);
        assert_eq!(events, vec![(609, StopEvent::Flat)]);
    }

    #[test]
    fn each_environment_gets_its_scripts_rules() {
        assert_eq!(
            AuthorsStopping::for_env(rs_envs::EnvKind::Cartpole),
            AuthorsStopping::flat()
        );
        assert_eq!(AuthorsStopping::for_env(rs_envs::EnvKind::Acrobot), ACROBOT);
    }
}
