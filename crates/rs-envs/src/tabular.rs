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
//! The episode cap ([`TabularMdp::max_steps`]) truncates episodes in [`DiscreteEnv::step`];
//! the solver treats the problem as unbounded in time, which is exact for the MDPs here: every
//! policy they are tested with ends well before the cap with probability 1 − O(tiny).

use crate::onehot::{DiscreteEnv, DiscreteStep};
use crate::{EnvError, NumpyRng};
use serde::{Deserialize, Serialize};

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
    /// With `win = sure + d`, `lose = sure − d` shifted by any constant the switching β is
    /// the same; with `win = 2·sure`, `lose = 0` (or the costs version, every reward less a
    /// constant) the switching point has the closed form β* = ln((1 − p)/p) / sure.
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
    /// The route along the cliff is shortest; as β decreases the optimal route moves away from
    /// it. [`TabularMdp::risky_action`] is "right" (along the cliff edge); in the start state the
    /// choice is "up" either way, so [`TabularMdp::decision_state`] is the state above it.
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
    /// route runs along the edge, and the optimum in the decision state switches once in
    /// β ∈ [−2, 1], away from the edge, at β* ≈ −1.05.
    pub fn slippery_cliff_default() -> Self {
        Self::slippery_cliff(3, 5, 0.1, 10.0)
    }
}

/// A state's value and action: the solution of the optimality recursion.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// u*(s) (for β = 0: V*(s)); 0 in terminal states.
    pub u: Vec<f64>,
    /// The optimal action in each non-terminal state (ties: the lowest index); 0 in terminal
    /// states.
    pub policy: Vec<usize>,
    /// Per state, the value of each action (the inner expression of the recursion).
    pub q: Vec<Vec<f64>>,
}

impl Solution {
    /// The certainty equivalent u*(s)/β (V*(s) for β = 0) in reward units.
    pub fn certainty_equivalent(&self, s: usize, beta: f64) -> f64 {
        if beta == 0.0 {
            self.u[s]
        } else {
            self.u[s] / beta
        }
    }
}

/// ln Σ_i p_i e^{x_i}, stably.
fn log_sum_exp(terms: impl Iterator<Item = (f64, f64)> + Clone) -> f64 {
    let max = terms
        .clone()
        .map(|(_, x)| x)
        .fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return max;
    }
    max + terms.map(|(p, x)| p * (x - max).exp()).sum::<f64>().ln()
}

/// The value of action `a` in state `s` under `u`: ln Σ p e^{βr + γu(s′)} (β ≠ 0) or
/// Σ p (r + γ u(s′)) (β = 0).
fn action_value(mdp: &TabularMdp, s: usize, a: usize, beta: f64, gamma: f64, u: &[f64]) -> f64 {
    let outs = &mdp.transitions[s][a];
    if beta == 0.0 {
        outs.iter()
            .map(|o| o.prob * (o.reward + gamma * u[o.next]))
            .sum()
    } else {
        log_sum_exp(
            outs.iter()
                .map(|o| (o.prob, beta * o.reward + gamma * u[o.next])),
        )
    }
}

/// Iterations of [`solve`] and [`evaluate`] before giving up.
pub const MAX_ITERATIONS: usize = 1_000_000;

/// Solve u*(s) = ext_a ln Σ p e^{βr + γu*(s′)} (see the module documentation) to a sup-norm
/// change below `tol` (1e-12 is fine for the MDPs here).
pub fn solve(mdp: &TabularMdp, beta: f64, gamma: f64, tol: f64) -> Solution {
    let n = mdp.num_states();
    let mut u = vec![0.0; n];
    let better = |x: f64, y: f64| if beta < 0.0 { x < y } else { x > y };
    for _ in 0..MAX_ITERATIONS {
        let mut next = vec![0.0; n];
        let mut change = 0.0f64;
        for s in 0..n {
            if mdp.terminal[s] {
                continue;
            }
            let mut best = f64::NAN;
            for a in 0..mdp.num_actions() {
                let v = action_value(mdp, s, a, beta, gamma, &u);
                if best.is_nan() || better(v, best) {
                    best = v;
                }
            }
            change = change.max((best - u[s]).abs());
            next[s] = best;
        }
        u = next;
        if change < tol {
            break;
        }
    }
    let q: Vec<Vec<f64>> = (0..n)
        .map(|s| {
            if mdp.terminal[s] {
                Vec::new()
            } else {
                (0..mdp.num_actions())
                    .map(|a| action_value(mdp, s, a, beta, gamma, &u))
                    .collect()
            }
        })
        .collect();
    let policy = q
        .iter()
        .map(|qs| (0..qs.len()).fold(0, |best, a| if better(qs[a], qs[best]) { a } else { best }))
        .collect();
    Solution { u, policy, q }
}

/// Exact evaluation of the stochastic policy `pi[s][a]` under the same recursion:
/// u^π(s) = ln Σ_a π(a|s) Σ_{s'} p e^{βr + γu^π(s′)} (β ≠ 0), or the expected discounted return
/// (β = 0). Terminal states are 0.
pub fn evaluate(mdp: &TabularMdp, pi: &[Vec<f64>], beta: f64, gamma: f64, tol: f64) -> Vec<f64> {
    let n = mdp.num_states();
    let mut u = vec![0.0; n];
    for _ in 0..MAX_ITERATIONS {
        let mut next = vec![0.0; n];
        let mut change = 0.0f64;
        for s in 0..n {
            if mdp.terminal[s] {
                continue;
            }
            let v = if beta == 0.0 {
                (0..mdp.num_actions())
                    .map(|a| pi[s][a] * action_value(mdp, s, a, beta, gamma, &u))
                    .sum()
            } else {
                log_sum_exp(
                    (0..mdp.num_actions())
                        .filter(|&a| pi[s][a] > 0.0)
                        .map(|a| (pi[s][a], action_value(mdp, s, a, beta, gamma, &u)))
                        .collect::<Vec<_>>()
                        .into_iter(),
                )
            };
            change = change.max((v - u[s]).abs());
            next[s] = v;
        }
        u = next;
        if change < tol {
            break;
        }
    }
    u
}

/// The β in `[lo, hi]` at which the optimal action in `state` changes, each to within
/// `tol`: the grid of `steps` points is scanned for changes and each change bisected.
pub fn switching_points(
    mdp: &TabularMdp,
    state: usize,
    gamma: f64,
    lo: f64,
    hi: f64,
    steps: usize,
    tol: f64,
) -> Vec<f64> {
    let action = |beta: f64| solve(mdp, beta, gamma, 1e-13).policy[state];
    let grid: Vec<f64> = (0..=steps)
        .map(|i| lo + (hi - lo) * i as f64 / steps as f64)
        .collect();
    let mut out = Vec::new();
    for w in grid.windows(2) {
        let (mut a, mut b) = (w[0], w[1]);
        let left = action(a);
        if action(b) == left {
            continue;
        }
        while b - a > tol {
            let m = 0.5 * (a + b);
            if action(m) == left { a = m } else { b = m }
        }
        out.push(0.5 * (a + b));
    }
    out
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
    fn the_gambles_switching_point_is_the_closed_form() {
        // p·e^{2β} + (1 − p) = e^{β}: e^{β} = (1 − p)/p, so β* = ln((1 − p)/p).
        for (mdp, sure) in [
            (TabularMdp::gamble_default(), 1.0),
            (TabularMdp::gamble_costs(), 1.0),
        ] {
            let want = (0.4f64 / 0.6).ln() / sure;
            let found = switching_points(&mdp, 0, 0.99, -2.0, 2.0, 40, 1e-12);
            assert_eq!(found.len(), 1, "{}: {found:?}", mdp.name);
            assert!(
                (found[0] - want).abs() < 1e-9,
                "{}: {found:?} vs {want}",
                mdp.name
            );
            // the lottery above β*, the sure reward below it
            assert_eq!(solve(&mdp, 0.0, 0.99, 1e-13).policy[0], 1);
            assert_eq!(solve(&mdp, want + 0.05, 0.99, 1e-13).policy[0], 1);
            assert_eq!(solve(&mdp, want - 0.05, 0.99, 1e-13).policy[0], 0);
        }
        // u*(start) by hand at β = −1: min(−1, ln(0.6 e^{−2} + 0.4)).
        let s = solve(&TabularMdp::gamble_default(), -1.0, 0.99, 1e-13);
        let lottery = (0.6 * (-2.0f64).exp() + 0.4).ln();
        assert!((s.u[0] - (-1.0f64).min(lottery)).abs() < 1e-15);
        assert_eq!(s.q[0], vec![-1.0, lottery]);
    }

    /// A two-state chain by hand: from state 0 the only action pays 1 and goes to state 1
    /// w.p. ½ or ends; state 1 pays 2 and ends. u(1) = 2β, u(0) = ln(½ e^{β+γ2β} + ½ e^{β}).
    #[test]
    fn a_two_state_chain_by_hand() {
        let t = vec![
            vec![vec![
                Outcome {
                    prob: 0.5,
                    next: 1,
                    reward: 1.0,
                },
                Outcome {
                    prob: 0.5,
                    next: 2,
                    reward: 1.0,
                },
            ]],
            vec![vec![Outcome {
                prob: 1.0,
                next: 2,
                reward: 2.0,
            }]],
            vec![],
        ];
        let mdp = TabularMdp::new("chain", t, vec![false, false, true], 0, 10).unwrap();
        for beta in [-0.7f64, 0.3] {
            let g = 0.9;
            let u1 = 2.0 * beta;
            let u0 = (0.5 * (beta + g * u1).exp() + 0.5 * beta.exp()).ln();
            let s = solve(&mdp, beta, g, 1e-14);
            assert!(
                (s.u[1] - u1).abs() < 1e-14 && (s.u[0] - u0).abs() < 1e-14,
                "{s:?}"
            );
            let e = evaluate(&mdp, &[vec![1.0], vec![1.0], vec![]], beta, g, 1e-14);
            assert!((e[0] - u0).abs() < 1e-14);
        }
        // β = 0: V(0) = 1 + ½·0.9·2
        let s = solve(&mdp, 0.0, 0.9, 1e-14);
        assert!((s.u[0] - 1.9).abs() < 1e-14);
    }

    #[test]
    fn evaluation_of_a_mixed_policy_and_of_the_optimum() {
        let mdp = TabularMdp::gamble_default();
        let beta = -1.0;
        let s = solve(&mdp, beta, 0.99, 1e-13);
        let opt = evaluate(&mdp, &[vec![1.0, 0.0], vec![]], beta, 0.99, 1e-13);
        assert!((opt[0] - s.u[0]).abs() < 1e-15);
        // a 50/50 mixture: ln(½ e^{−1} + ½ (0.6 e^{−2} + 0.4))
        let mix = evaluate(&mdp, &[vec![0.5, 0.5], vec![]], beta, 0.99, 1e-13);
        let want = (0.5 * (-1.0f64).exp() + 0.5 * (0.6 * (-2.0f64).exp() + 0.4)).ln();
        assert!((mix[0] - want).abs() < 1e-15);
        // the optimum is no worse than any policy (u/β maximised: u minimised for β < 0)
        assert!(s.u[0] <= mix[0]);
    }

    #[test]
    fn the_shortcut_and_the_cliff_switch_with_beta() {
        let g = 0.99;
        let short = TabularMdp::risky_shortcut_default();
        assert_eq!(
            solve(&short, 0.0, g, 1e-13).policy[0],
            0,
            "neutral: the shortcut"
        );
        let found = switching_points(&short, 0, g, -1.0, 0.5, 60, 1e-10);
        assert_eq!(found.len(), 1, "{found:?}");
        assert!((-0.09..-0.07).contains(&found[0]), "{found:?}");
        assert_eq!(
            solve(&short, found[0] - 0.05, g, 1e-13).policy[0],
            1,
            "averse: safe"
        );
        let cliff = TabularMdp::slippery_cliff_default();
        let d = cliff.decision_state;
        assert_eq!(d, 5, "the state above the start of a 3 × 5 grid");
        assert_eq!(
            solve(&cliff, 0.0, g, 1e-13).policy[d],
            1,
            "neutral: along the edge"
        );
        let found = switching_points(&cliff, d, g, -2.0, 1.0, 60, 1e-10);
        assert_eq!(found.len(), 1, "{found:?}");
        assert!((-1.06..-1.04).contains(&found[0]), "{found:?}");
        let averse = solve(&cliff, found[0] - 0.2, g, 1e-13);
        assert_ne!(averse.policy[d], 1, "averse: not along the edge");
    }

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
