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
    /// A short name (`gamble`, `risky-shortcut`, `slippery-cliff`).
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
        let mdp = TabularMdp {
            name: name.to_string(),
            transitions,
            terminal,
            start,
            max_steps,
            risky_action: 0,
            action_names: (0..n_actions).map(|a| format!("action {a}")).collect(),
            decision_state: start,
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

    /// Number of states.
    pub fn num_states(&self) -> usize {
        self.transitions.len()
    }

    /// Number of actions (the same in every non-terminal state).
    pub fn num_actions(&self) -> usize {
        self.transitions.iter().map(Vec::len).max().unwrap_or(0)
    }

    /// **Gamble.** One decision, then the episode ends: action 0 pays `sure` for certain,
    /// action 1 (the lottery) pays `win` with probability `p` and `lose` otherwise.
    ///
    /// With `win = sure + d` and `lose = sure − d` (d = win − sure > 0), p·e^{βd} + (1 − p)·e^{−βd}
    /// = 1 at the switch, whose root other than β = 0 is the closed form
    /// β* = ln((1 − p)/p) / (win − sure); shifting every reward by a constant (the costs
    /// version) shifts both certainty equivalents alike and leaves β* where it is.
    pub fn gamble(sure: f64, win: f64, lose: f64, p: f64) -> Self {
        let t = vec![
            vec![
                vec![Outcome {
                    prob: 1.0,
                    next: 1,
                    reward: sure,
                }],
                vec![
                    Outcome {
                        prob: p,
                        next: 1,
                        reward: win,
                    },
                    Outcome {
                        prob: 1.0 - p,
                        next: 1,
                        reward: lose,
                    },
                ],
            ],
            vec![],
        ];
        let mut mdp = TabularMdp::new("gamble", t, vec![false, true], 0, 1)
            .expect("a valid gamble for 0 < p < 1");
        mdp.risky_action = 1;
        mdp.action_names = vec!["sure".into(), "lottery".into()];
        mdp
    }

    /// The paper-sized gamble: a sure 1, or 2 with probability 0.6 and 0 otherwise (mean 1.2).
    /// The risk-neutral choice is the lottery; below β* = ln(0.4/0.6) ≈ −0.405 the sure 1.
    pub fn gamble_default() -> Self {
        Self::gamble(1.0, 2.0, 0.0, 0.6)
    }

    /// The costs version of [`TabularMdp::gamble_default`], every reward less 2 (as Acrobot's
    /// rewards are costs): a sure −1, or 0 with probability 0.6 and −2 otherwise. The switching
    /// β is the same (the certainty equivalent shifts by the constant).
    pub fn gamble_costs() -> Self {
        let mut m = Self::gamble(-1.0, 0.0, -2.0, 0.6);
        m.name = "gamble-costs".into();
        m
    }

    /// **Risky shortcut.** From the start (state 0), action 0 takes the short path of `short`
    /// steps, each of which crashes with probability `q` (terminal, reward `−crash`) and
    /// otherwise moves on at −1; action 1 takes the safe path of `long` steps at −1 each. Both
    /// paths end in the goal (terminal). Along a path both actions do the same.
    ///
    /// States: 0 start, 1..short the short path's, then the long path's, then the goal and the
    /// crash.
    pub fn risky_shortcut(short: usize, long: usize, q: f64, crash: f64) -> Self {
        let n = 1 + (short - 1) + (long - 1) + 2;
        let goal = n - 2;
        let wreck = n - 1;
        let mut t = vec![Vec::new(); n];
        let mut terminal = vec![false; n];
        terminal[goal] = true;
        terminal[wreck] = true;
        let on_short = |k: usize| if k == short { goal } else { k }; // short-path state k (1-based)
        let on_long = |k: usize| if k == long { goal } else { short - 1 + k };
        let risky = |next: usize| {
            vec![
                Outcome {
                    prob: 1.0 - q,
                    next,
                    reward: -1.0,
                },
                Outcome {
                    prob: q,
                    next: wreck,
                    reward: -crash,
                },
            ]
        };
        let safe = |next: usize| {
            vec![Outcome {
                prob: 1.0,
                next,
                reward: -1.0,
            }]
        };
        t[0] = vec![risky(on_short(1)), safe(on_long(1))];
        for (k, slot) in t.iter_mut().enumerate().take(short).skip(1) {
            let row = risky(on_short(k + 1));
            *slot = vec![row.clone(), row];
        }
        for k in 1..long {
            let row = safe(on_long(k + 1));
            t[short - 1 + k] = vec![row.clone(), row];
        }
        let mut mdp = TabularMdp::new("risky-shortcut", t, terminal, 0, 100)
            .expect("a valid shortcut for short, long >= 1 and 0 < q < 1");
        mdp.risky_action = 0;
        mdp.action_names = vec!["short".into(), "safe".into()];
        mdp
    }

    /// The default shortcut: 3 steps with a crash probability of 0.05 each (reward −20)
    /// against 8 safe steps; γ = 0.99 in its tests.
    pub fn risky_shortcut_default() -> Self {
        Self::risky_shortcut(3, 8, 0.05, 20.0)
    }

    /// **Slippery cliff.** A grid of `rows` × `cols` (row 0 at the top) with the start at the
    /// bottom left, the goal at the bottom right and the cliff between them on the bottom row.
    /// Actions 0 up, 1 right, 2 down, 3 left; each step costs −1, and with probability `slip`
    /// the move goes in one of the two perpendicular directions instead (half each). Moving
    /// off the grid stays in place; entering the cliff ends the episode with reward −`fall`;
    /// entering the goal ends it.
    ///
    /// The route along the cliff is shortest. [`TabularMdp::risky_action`] is "right" (along the
    /// cliff edge) and [`TabularMdp::decision_state`] the state above the start. What the
    /// default cliff's optimum does as β decreases is not a safer route: see
    /// [`TabularMdp::slippery_cliff_default`].
    pub fn slippery_cliff(rows: usize, cols: usize, slip: f64, fall: f64) -> Self {
        let n = rows * cols;
        let id = |r: usize, c: usize| r * cols + c;
        let start = id(rows - 1, 0);
        let goal = id(rows - 1, cols - 1);
        let is_cliff = |r: usize, c: usize| r == rows - 1 && c > 0 && c < cols - 1;
        let mut terminal = vec![false; n];
        terminal[goal] = true;
        for c in 1..cols - 1 {
            terminal[id(rows - 1, c)] = true;
        }
        let moves: [(isize, isize); 4] = [(-1, 0), (0, 1), (1, 0), (0, -1)];
        let mut t = vec![Vec::new(); n];
        for r in 0..rows {
            for c in 0..cols {
                let s = id(r, c);
                if terminal[s] {
                    continue;
                }
                t[s] = (0..4)
                    .map(|a| {
                        let dirs = [
                            (a, 1.0 - slip),
                            ((a + 1) % 4, slip / 2.0),
                            ((a + 3) % 4, slip / 2.0),
                        ];
                        let mut outs: Vec<Outcome> = Vec::new();
                        for (d, prob) in dirs {
                            if prob <= 0.0 {
                                continue;
                            }
                            let (dr, dc) = moves[d];
                            let (nr, nc) = (r as isize + dr, c as isize + dc);
                            let (nr, nc) =
                                if nr < 0 || nc < 0 || nr >= rows as isize || nc >= cols as isize {
                                    (r, c)
                                } else {
                                    (nr as usize, nc as usize)
                                };
                            let next = id(nr, nc);
                            let reward = if is_cliff(nr, nc) { -fall } else { -1.0 };
                            match outs.iter_mut().find(|o| o.next == next) {
                                Some(o) => o.prob += prob,
                                None => outs.push(Outcome { prob, next, reward }),
                            }
                        }
                        outs
                    })
                    .collect();
            }
        }
        let mut mdp = TabularMdp::new("slippery-cliff", t, terminal, start, 100)
            .expect("a valid cliff for rows >= 2, cols >= 3 and 0 <= slip < 1");
        mdp.risky_action = 1;
        mdp.action_names = vec!["up".into(), "right".into(), "down".into(), "left".into()];
        mdp.decision_state = id(rows - 2, 0);
        mdp
    }

    /// The default cliff: 3 × 5, slip 0.1, a fall costs −10. With γ = 0.99 the risk-neutral
    /// route runs along the edge. Under the nested recursion the decision state (above the
    /// start) switches once in β ∈ [−2, 1], at β* ≈ −1.05, from "right" to "down": back to the
    /// start, to jump into the cliff (a sure −10 ends the episode). The start state itself
    /// switches from "up" to jumping at β ≈ −0.5487. The route along the top row is never
    /// optimal in that range (the tests assert each of these).
    pub fn slippery_cliff_default() -> Self {
        Self::slippery_cliff(3, 5, 0.1, 10.0)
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
