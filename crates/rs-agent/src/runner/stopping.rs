//! The published code's stopping rules ([`crate::variant::StopRule::Authors`]), per agent.
//!
//! As `rsrl.py` (MavridisChristos/RiskSensitiveRL, commit 69629ca) reads: training runs in
//! loops of 10 episodes; after each loop its mean return `avg` (the running mean
//! `avg ← avg + (score − avg)/(i+1)`) is appended to `training_avg`. With L = max(10% of the
//! 200 loops, 20) = 20 and the sensitivity int(2% of the return range 200) = 4:
//!
//! ```text
//! rule 1 (cut_lr = 0, its Cart-Pole scripts):
//!     once len(training_avg) > 3L and max − min of the last L loop means < 4:
//!     stop learning for good (no more updates; the agent keeps playing)
//! rule 2 (cut_lr = 1, its Acrobot scripts):
//!     after every loop whose mean reaches the goal (≥ −100 on Acrobot, ≥ 200 on Cart-Pole),
//!     before it is appended: lr ← 0.01 · lr (so k such loops leave lr · 0.01^k)
//! ```
//!
//! The two rules are exclusive in that code (`cut_lr == 0` and `cut_lr == 1`). Rule 2 does not
//! stop learning outright, it divides the rate by 100 for every loop at the goal; a reading in
//! which it stops once the last L/2 loop means are all at the goal is not what commit 69629ca
//! does, and this module follows the code.

use rs_envs::EnvKind;
use serde::{Deserialize, Serialize};

/// Episodes per loop (`nepochs`).
pub const LOOP_EPISODES: u32 = 10;
/// L = max(int(0.1 · 200 loops), 20).
pub const WINDOW: usize = 20;
/// int(0.02 · |goal_max − goal_min|) for a 200-step episode cap.
pub const SENSITIVITY: f64 = 4.0;
/// The factor of rule 2.
pub const RATE_CUT: f64 = 0.01;

/// Which of the published rules an environment's scripts use.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum AuthorsStopping {
    /// Rule 1: stop once the loop means are flat (Cart-Pole, `cut_lr = 0`).
    Flat,
    /// Rule 2: cut the rate to 1% after each loop whose mean is at least `goal`
    /// (Acrobot, `cut_lr = 1`, goal −100).
    CutAtGoal {
        /// The goal.
        goal: f64,
    },
}

impl AuthorsStopping {
    /// The rule the published scripts use on `env`.
    pub fn for_env(env: EnvKind) -> Self {
        match env {
            EnvKind::Cartpole => AuthorsStopping::Flat,
            EnvKind::Acrobot => AuthorsStopping::CutAtGoal { goal: -100.0 },
        }
    }
}

/// What a finished episode did to the agent's learning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopEvent {
    /// The agent stops learning from its next step on.
    Stopped,
    /// The agent's learning rates are now `factor` times its own.
    RateFactor(f64),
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
    /// Rule 1 has fired.
    pub stopped: bool,
    /// The learning rates' factor (rule 2).
    pub rate_factor: f64,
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
    /// Record a finished episode's return; returns what changed, if anything.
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
        let avg = self.loop_mean;
        self.loop_mean = 0.0;
        self.loop_episodes = 0;
        let mut event = None;
        if let AuthorsStopping::CutAtGoal { goal } = rule
            && avg >= goal
        {
            self.rate_factor *= RATE_CUT;
            event = Some(StopEvent::RateFactor(self.rate_factor));
        }
        self.loop_means.push(avg);
        if rule == AuthorsStopping::Flat && !self.stopped && self.loop_means.len() > 3 * WINDOW {
            let last = &self.loop_means[self.loop_means.len() - WINDOW..];
            let max = last.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let min = last.iter().copied().fold(f64::INFINITY, f64::min);
            if (max - min).abs() < SENSITIVITY {
                self.stopped = true;
                event = Some(StopEvent::Stopped);
            }
        }
        event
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

    #[test]
    fn flat_rule_fires_after_more_than_sixty_loops_of_flat_means() {
        // Rising means for 41 loops, then flat (spread 3.9 < 4): the last 20 are flat from
        // loop 60 on, but the rule needs more than 60 loops: it fires at the end of loop 61
        // (episode 610, 0-based 609).
        let mut loops: Vec<f64> = (0..41).map(|l| 10.0 * l as f64).collect();
        loops.extend((0..30).map(|l| 500.0 + if l % 2 == 0 { 0.0 } else { 3.9 }));
        let (s, events) = run(AuthorsStopping::Flat, &loops);
        assert_eq!(events, vec![(609, StopEvent::Stopped)]);
        assert!(s.stopped);
    }

    #[test]
    fn flat_rule_needs_a_spread_below_four() {
        // Alternating 500 and 504: spread exactly 4 is not < 4.
        let loops: Vec<f64> = (0..100).map(|l| 500.0 + 4.0 * (l % 2) as f64).collect();
        let (s, events) = run(AuthorsStopping::Flat, &loops);
        assert!(events.is_empty() && !s.stopped);
        // Constant from the start: fires at the end of loop 61 (the 61st loop, >60 loops done).
        let (_, events) = run(AuthorsStopping::Flat, &[200.0; 100]);
        assert_eq!(events, vec![(609, StopEvent::Stopped)]);
    }

    #[test]
    fn loop_mean_is_the_running_mean_of_ten_returns() {
        let mut s = StopState::default();
        let returns = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0];
        for r in returns {
            s.after_episode(AuthorsStopping::Flat, r);
        }
        assert_eq!(s.loop_means, vec![5.5]);
        assert_eq!(s.loop_episodes, 0);
    }

    #[test]
    fn goal_rule_cuts_the_rate_after_each_loop_at_the_goal() {
        // Loop means −150, −100 (at the goal: ≥), −120, −90, −99.
        let (s, events) = run(
            AuthorsStopping::CutAtGoal { goal: -100.0 },
            &[-150.0, -100.0, -120.0, -90.0, -99.0],
        );
        assert_eq!(
            events,
            vec![
                (19, StopEvent::RateFactor(0.01)),
                (39, StopEvent::RateFactor(0.01 * 0.01)),
                (49, StopEvent::RateFactor(0.01 * 0.01 * 0.01)),
            ]
        );
        assert!(!s.stopped, "rule 2 never stops learning outright");
        // A loop at −100.1 does not reach the goal; the rate is untouched.
        let (s, events) = run(AuthorsStopping::CutAtGoal { goal: -100.0 }, &[-100.1; 70]);
        assert!(events.is_empty() && s.rate_factor == 1.0 && !s.stopped);
    }

    #[test]
    fn each_environment_gets_its_scripts_rule() {
        assert_eq!(
            AuthorsStopping::for_env(EnvKind::Cartpole),
            AuthorsStopping::Flat
        );
        assert_eq!(
            AuthorsStopping::for_env(EnvKind::Acrobot),
            AuthorsStopping::CutAtGoal { goal: -100.0 }
        );
    }
}
