//! Small stochastic MDPs whose risk-sensitive optimum is known exactly, and the solver that
//! knows it.
//!
//! Each [`TabularMdp`] exposes its whole transition table — states, actions, p(s′|s,a),
//! r(s,a,s′), terminal states, the start state and the episode cap — and is an
//! [`DiscreteEnv`] (so [`OneHot`](crate::onehot::OneHot) makes it an [`Env`](crate::Env)
//! with one-hot observations for the learners of `rs-agent`).
//!
//! ## The recursion the exponential critic learns, solved exactly
//!
//! With u = ln V̄ (the log-space critic) and u(terminal) = 0 (V̄(terminal) = 1):
//!
//! ```text
//! u*(s) = ext_a ln Σ_{s'} p(s'|s,a) · exp(β·r(s,a,s') + γ·u*(s'))
//! ```
//!
//! ext is max for β > 0 and min for β < 0, so that the certainty equivalent u/β is maximised;
//! β = 0 is the ordinary Bellman optimality equation V*(s) = max_a Σ p (r + γ V*(s′)).
//! [`solve`] iterates it (log-sum-exp, so large |β| neither overflows nor underflows) to a
//! fixed point: the map is a γ-contraction in the sup norm for γ < 1 (ln Σ p e^{x} is
//! 1-Lipschitz), and for γ = 1 on MDPs whose every policy ends (all those here with γ = 1 end
//! in one step). [`evaluate`] does the same for a given stochastic policy,
//! u^π(s) = ln Σ_a π(a|s) Σ_{s'} p · exp(β r + γ u^π(s′)) — the policy's nested entropic value
//! — and [`switching_points`] finds by bisection the β at which the optimal action in the
//! start state changes.
//!
//! The episode cap ([`TabularMdp::max_steps`]) truncates episodes in [`DiscreteEnv::step`].
//! [`solve`] and [`evaluate`] treat the problem as unbounded in time: the recursion's fixed
//! point, which a TD learner that bootstraps at truncation targets. [`horizon`] honours the cap
//! with time-indexed, finite-horizon solutions, of the same nested recursion and of the
//! certainty equivalent of the whole episode's discounted return (what risk-sensitive REINFORCE
//! maximises). On the gambles and the risky shortcut every policy ends before the cap, so the
//! two agree (a test asserts it); on the slippery cliff they do not: a policy that wanders can
//! reach the cap, and without the discount E e^{βR} of a wandering policy grows without bound
//! as β decreases (each further step multiplies it by about e^{−β}), so there only the
//! finite-horizon values are exact.

use crate::onehot::{DiscreteEnv, DiscreteStep};
use crate::{EnvError, NumpyRng};
use serde::{Deserialize, Serialize};

pub mod horizon;
mod mdps;
mod solve;
pub use solve::{MAX_ITERATIONS, Solution, evaluate, solve, switching_points};

/// One outcome of an action: the next state with its probability and the reward.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// p(s′|s,a).
    pub prob: f64,
    /// s′.
    pub next: usize,
    /// r(s,a,s′).
    pub reward: f64,
}

/// A finite MDP given by its table, played as an environment.
///
/// - **Action space**: `Discrete(num_actions)`.
/// - **Observation**: the state's index (one-hot through [`OneHot`](crate::onehot::OneHot)).
/// - **Reward**: r(s,a,s′) from the table.
/// - **Start**: [`TabularMdp::start`], always (a seed only drives the transitions).
/// - **End**: terminated on entering a terminal state; truncated after
///   [`TabularMdp::max_steps`] steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TabularMdp {
    /// A short name (`gamble`, `risky-shortcut`, `cliff-edge`, `slippery-cliff`).
    pub name: String,
    /// `transitions[s][a]`: the outcomes of action a in state s (probabilities summing to 1).
    /// Terminal states have none.
    pub transitions: Vec<Vec<Vec<Outcome>>>,
    /// `terminal[s]`: the episode ends on entering s.
    pub terminal: Vec<bool>,
    /// The start state.
    pub start: usize,
    /// The episode cap (steps).
    pub max_steps: u32,
    /// The action that is "the risky one" in the start state, for reports (the gamble's lottery,
    /// the short path, the cliff-side move).
    pub risky_action: usize,
    /// Names of the actions, for reports.
    pub action_names: Vec<String>,
    /// The state in which reports read the risky choice: the start, except on the cliff (the
    /// state above the start, where "right" runs along the edge).
    pub decision_state: usize,
    /// Names of the states, for reports (`s0`, `s1`, … unless the constructor names them).
    #[serde(default)]
    pub state_names: Vec<String>,
    #[serde(skip)]
    play: Play,
}

/// The environment's playing state.
#[derive(Debug, Clone, Default, PartialEq)]
struct Play {
    state: usize,
    steps: u32,
    rng: Option<NumpyRng>,
}

impl TabularMdp {
    /// An MDP from its table (checked: see [`TabularMdp::validate`]).
    pub fn new(
        name: &str,
        transitions: Vec<Vec<Vec<Outcome>>>,
        terminal: Vec<bool>,
        start: usize,
        max_steps: u32,
    ) -> Result<Self, String> {
        let n_actions = transitions.iter().map(Vec::len).max().unwrap_or(0);
        let n = transitions.len();
        let mdp = TabularMdp {
            name: name.to_string(),
            transitions,
            terminal,
            start,
            max_steps,
            risky_action: 0,
            action_names: (0..n_actions).map(|a| format!("action {a}")).collect(),
            decision_state: start,
            state_names: (0..n).map(|s| format!("s{s}")).collect(),
            play: Play::default(),
        };
        mdp.validate()?;
        Ok(mdp)
    }

    /// Check the table: every non-terminal state has the same number (≥ 1) of actions, every
    /// action's probabilities are positive and sum to 1 (within 1e-12), every next state
    /// exists, every reward is finite, the start state is not terminal, the cap is ≥ 1.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.transitions.len();
        if n == 0 || self.terminal.len() != n {
            return Err("one terminal flag per state, and at least one state".into());
        }
        let actions = self.num_actions();
        if actions == 0 {
            return Err("no actions".into());
        }
        for (s, row) in self.transitions.iter().enumerate() {
            if self.terminal[s] {
                if !row.is_empty() {
                    return Err(format!("terminal state {s} has actions"));
                }
                continue;
            }
            if row.len() != actions {
                return Err(format!(
                    "state {s} has {} actions, not {actions}",
                    row.len()
                ));
            }
            for (a, outcomes) in row.iter().enumerate() {
                let total: f64 = outcomes.iter().map(|o| o.prob).sum();
                if outcomes.is_empty() || (total - 1.0).abs() > 1e-12 {
                    return Err(format!("p(·|{s},{a}) sums to {total}, not 1"));
                }
                if let Some(o) = outcomes.iter().find(|o| {
                    o.prob.is_nan() || o.prob <= 0.0 || o.next >= n || !o.reward.is_finite()
                }) {
                    return Err(format!("outcome {o:?} of ({s},{a}) is not valid"));
                }
            }
        }
        if self.start >= n || self.terminal[self.start] {
            return Err(format!(
                "start state {} is not a non-terminal state",
                self.start
            ));
        }
        if self.max_steps == 0 {
            return Err("the episode cap must be at least 1".into());
        }
        Ok(())
    }

    /// The name of state `s` (its index where it has none).
    pub fn state_name(&self, s: usize) -> String {
        self.state_names
            .get(s)
            .cloned()
            .unwrap_or_else(|| format!("s{s}"))
    }

    /// Number of states.
    pub fn num_states(&self) -> usize {
        self.transitions.len()
    }

    /// Number of actions (the same in every non-terminal state).
    pub fn num_actions(&self) -> usize {
        self.transitions.iter().map(Vec::len).max().unwrap_or(0)
    }

    /// The step at which each state occurs, where that is one step only: `Some(layer)` when
    /// every non-terminal state the start can reach (under any actions) is reached at exactly
    /// one step t
    /// and every episode enters a terminal state within the cap (the deepest reachable
    /// non-terminal state's step + 1 ≤ [`TabularMdp::max_steps`]); terminal states and states
    /// the start cannot reach get 0. In such a *layered* MDP the step is a function of the state, so every
    /// finite-horizon optimum ([`horizon`]) is a stationary policy and the cap never binds.
    pub fn layers(&self) -> Option<Vec<usize>> {
        let n = self.num_states();
        let mut layer: Vec<Option<usize>> = vec![None; n];
        layer[self.start] = Some(0);
        let mut frontier = vec![self.start];
        while !frontier.is_empty() {
            let mut next = Vec::new();
            for &s in &frontier {
                let t = layer[s].expect("a state of the frontier has its step");
                if self.terminal[s] {
                    continue;
                }
                if t + 1 > self.max_steps as usize {
                    return None;
                }
                for o in self.transitions[s].iter().flatten() {
                    if self.terminal[o.next] {
                        continue; // an end may come at any step
                    }
                    match layer[o.next] {
                        Some(u) if u != t + 1 => return None,
                        Some(_) => {}
                        None => {
                            layer[o.next] = Some(t + 1);
                            next.push(o.next);
                        }
                    }
                }
            }
            next.sort_unstable();
            next.dedup();
            frontier = next;
        }
        Some(layer.into_iter().map(|l| l.unwrap_or(0)).collect())
    }
}

impl DiscreteEnv for TabularMdp {
    fn num_states(&self) -> usize {
        TabularMdp::num_states(self)
    }

    fn num_actions(&self) -> usize {
        TabularMdp::num_actions(self)
    }

    fn reset(&mut self, seed: Option<u64>) -> usize {
        match seed {
            Some(s) => self.play.rng = Some(NumpyRng::from_seed(s)),
            None if self.play.rng.is_none() => self.play.rng = Some(NumpyRng::from_seed(0)),
            None => {}
        }
        self.play.state = self.start;
        self.play.steps = 0;
        self.start
    }

    fn step(&mut self, action: usize) -> Result<DiscreteStep, EnvError> {
        if self.play.rng.is_none() {
            return Err(EnvError::ResetNeeded);
        }
        let s = self.play.state;
        if action >= self.num_actions() {
            return Err(EnvError::InvalidAction {
                action,
                num_actions: self.num_actions(),
            });
        }
        if self.terminal[s] {
            // stepping after the end: stay, no reward (as a bare environment past its end)
            return Ok(DiscreteStep {
                state: s,
                reward: 0.0,
                terminated: true,
                truncated: false,
            });
        }
        let outs = &self.transitions[s][action];
        let x = self.play.rng.as_mut().map_or(0.0, NumpyRng::next_double);
        let mut acc = 0.0;
        let mut pick = outs[outs.len() - 1];
        for o in outs {
            acc += o.prob;
            if x < acc {
                pick = *o;
                break;
            }
        }
        self.play.state = pick.next;
        self.play.steps += 1;
        let terminated = self.terminal[pick.next];
        Ok(DiscreteStep {
            state: pick.next,
            reward: pick.reward,
            terminated,
            truncated: !terminated && self.play.steps >= self.max_steps,
        })
    }

    fn state(&self) -> usize {
        self.play.state
    }

    fn set_state(&mut self, state: usize) -> Result<(), EnvError> {
        if state >= self.num_states() {
            return Err(EnvError::StateLength {
                got: state,
                expected: self.num_states(),
            });
        }
        self.play.state = state;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn playing_follows_the_table() {
        let mut mdp = TabularMdp::gamble_default();
        assert_eq!(mdp.step(0), Err(EnvError::ResetNeeded));
        let mut wins = 0;
        mdp.reset(Some(7));
        for _ in 0..10_000 {
            mdp.reset(None);
            let st = mdp.step(1).unwrap();
            assert!(st.terminated && !st.truncated);
            wins += usize::from(st.reward == 2.0);
        }
        assert!((5_800..6_200).contains(&wins), "{wins}");
        assert!(matches!(mdp.step(2), Err(EnvError::InvalidAction { .. })));
        let mut short = TabularMdp::risky_shortcut_default();
        short.reset(Some(1));
        let mut steps = 0;
        loop {
            let st = short.step(1).unwrap();
            steps += 1;
            if st.terminated {
                break;
            }
        }
        assert!(steps <= 8);
    }
}
