//! The episode cap honoured: time-indexed, finite-horizon solutions of what each learner
//! maximises, with T = [`TabularMdp::max_steps`] and t the step (0 at the start).
//!
//! ```text
//! Nested (the TD learners' critic):   u_t(s) = ext_a ln Σ p(s′|s,a) · exp(β·r + γ·u_{t+1}(s′))
//! Return (risk-sensitive REINFORCE):  w_t(s) = ext_a ln Σ p(s′|s,a) · exp(β·γ^t·r + w_{t+1}(s′))
//! u_T = w_T = 0, and 0 in terminal states; ext = max for β > 0, min for β < 0
//! ```
//!
//! *Nested* is the recursion of [`super::solve`] cut at the cap. *Return* is ln E e^{βG} of the
//! whole episode's discounted return G = Σ_{t<τ} γ^t·r_t (REINFORCE weights each episode by
//! e^{βG}), certainty equivalent w_0(start)/β: the exponential of a sum factorises over steps,
//! so a policy of (t, s) is optimal, and the optimum may change with t (the effective risk
//! parameter β·γ^t fades). At β = 0 both are the expected discounted return. Every function
//! here is exact (a finite recursion, no iteration to a tolerance).

use super::TabularMdp;
use super::solve::{Solution, log_sum_exp};

/// What a learner maximises, under the episode cap.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// The nested entropic value of the exponential critic (the TD learners).
    Nested,
    /// The certainty equivalent of the episode's discounted return (REINFORCE).
    Return,
    /// What the published code's losses target (the `authors` variant): its critic V̄ = e^u
    /// has the fixed point V̄(s) = E[e^{βr}·(ε + V̄(s′))^γ] with V̄ = 0 at an end and
    /// ε = [`AUTHORS_FLOOR`], i.e. u(s) = ln Σ p·exp(β·r + γ·ln(ε + e^{u(s′)})) — the nested
    /// recursion with an end worth ln ε ≈ −34.5 instead of 0, so that the episode's length
    /// weighs in (γ^τ·ln ε); and its actor ascends V̄ scaled by |β|, negated for β < 0 only
    /// where every reward is ≤ 0 (`negative_rewards`): there it minimises u (maximises the
    /// certainty equivalent), elsewhere it maximises u — for β < 0 that is the *least*
    /// certainty equivalent. At β = 0 it is [`Objective::Nested`]'s.
    Authors {
        /// Every reward of the MDP is ≤ 0 (the sign rule's condition).
        negative_rewards: bool,
    },
}

/// ε of the published code's critic target exp(βr + γ·ln(ε + relu(V̄(s′)))).
pub const AUTHORS_FLOOR: f64 = 1e-15;

impl Objective {
    /// Whether the objective's optimum minimises the value u at `beta` (β < 0 for the nested
    /// and return objectives; for the published code's, β < 0 on an MDP of costs only).
    pub fn minimises(self, beta: f64) -> bool {
        match self {
            Objective::Nested | Objective::Return => beta < 0.0,
            Objective::Authors { negative_rewards } => beta < 0.0 && negative_rewards,
        }
    }

    /// How far `value` falls short of the optimum's `best`, in reward units (≥ 0 where `best`
    /// is the optimum): (best − value)/|β| in the optimum's direction, best − value at β = 0.
    pub fn shortfall(self, best: f64, value: f64, beta: f64) -> f64 {
        if beta == 0.0 {
            best - value
        } else if self.minimises(beta) {
            (value - best) / beta.abs()
        } else {
            (best - value) / beta.abs()
        }
    }
}

/// ln(ε + e^u), stably (u = −∞ gives ln ε).
fn ln_floor_plus_exp(u: f64) -> f64 {
    let floor = AUTHORS_FLOOR.ln();
    if u > floor {
        u + (floor - u).exp().ln_1p()
    } else {
        floor + (u - floor).exp().ln_1p()
    }
}

/// A policy for [`evaluate_horizon`] and [`reach_probability`].
#[derive(Debug, Clone, Copy)]
pub enum Policy<'a> {
    /// π(a|s) for every step: `pi[s][a]`.
    Stationary(&'a [Vec<f64>]),
    /// One action per (step, state): `actions[t][s]` (an optimum of [`solve_horizon`]).
    ByStep(&'a [Vec<usize>]),
}

impl Policy<'_> {
    fn prob(&self, t: usize, s: usize, a: usize) -> f64 {
        match self {
            Policy::Stationary(pi) => pi[s][a],
            Policy::ByStep(actions) => f64::from(u8::from(actions[t][s] == a)),
        }
    }
}

/// The optimum of an objective under the cap.
#[derive(Debug, Clone, PartialEq)]
pub struct HorizonSolution {
    /// `value[t][s]`, t = 0..=T (`value[T]` is 0): u_t or w_t (for β = 0 the expected return,
    /// from step t, in step-t units for Nested and step-0 units for Return).
    pub value: Vec<Vec<f64>>,
    /// `policy[t][s]`, t = 0..T: an optimal action (ties: the lowest index); 0 in terminal
    /// states.
    pub policy: Vec<Vec<usize>>,
}

impl HorizonSolution {
    /// The certainty equivalent of state `s` at step 0, in reward units.
    pub fn certainty_equivalent(&self, s: usize, beta: f64) -> f64 {
        certainty_equivalent(self.value[0][s], beta)
    }
}

/// value/β (the value itself for β = 0).
pub fn certainty_equivalent(value: f64, beta: f64) -> f64 {
    if beta == 0.0 { value } else { value / beta }
}

/// One action's value at step `t` from the next step's values.
fn action_value(
    mdp: &TabularMdp,
    (s, a, t): (usize, usize, usize),
    beta: f64,
    gamma: f64,
    objective: Objective,
    next: &[f64],
) -> f64 {
    let outs = &mdp.transitions[s][a];
    let (weight, carry) = match objective {
        Objective::Nested | Objective::Authors { .. } => (1.0, gamma),
        Objective::Return => (gamma.powi(t as i32), 1.0),
    };
    if beta == 0.0 {
        return outs
            .iter()
            .map(|o| o.prob * (weight * o.reward + carry * next[o.next]))
            .sum();
    }
    // the published code's critic: an end is V̄ = 0, every next state ε + V̄
    let after = |o: &super::Outcome| match objective {
        Objective::Authors { .. } if mdp.terminal[o.next] => AUTHORS_FLOOR.ln(),
        Objective::Authors { .. } => ln_floor_plus_exp(next[o.next]),
        _ => next[o.next],
    };
    log_sum_exp(
        outs.iter()
            .map(|o| (o.prob, beta * weight * o.reward + carry * after(o))),
    )
}

/// The optimum of `objective` under the cap, by backward induction over t = T−1..0.
pub fn solve_horizon(
    mdp: &TabularMdp,
    beta: f64,
    gamma: f64,
    objective: Objective,
) -> HorizonSolution {
    solve_to(mdp, beta, gamma, objective, mdp.max_steps as usize)
}

/// Backward induction over t = `horizon`−1..0 (values 0 at `horizon`).
fn solve_to(
    mdp: &TabularMdp,
    beta: f64,
    gamma: f64,
    objective: Objective,
    horizon: usize,
) -> HorizonSolution {
    let n = mdp.num_states();
    let minimise = objective.minimises(beta);
    let better = |x: f64, y: f64| if minimise { x < y } else { x > y };
    let mut value = vec![vec![0.0; n]; horizon + 1];
    let mut policy = vec![vec![0usize; n]; horizon];
    for t in (0..horizon).rev() {
        for s in (0..n).filter(|&s| !mdp.terminal[s]) {
            let q: Vec<f64> = (0..mdp.num_actions())
                .map(|a| action_value(mdp, (s, a, t), beta, gamma, objective, &value[t + 1]))
                .collect();
            let best = (0..q.len()).fold(0, |b, a| if better(q[a], q[b]) { a } else { b });
            policy[t][s] = best;
            value[t][s] = q[best];
        }
    }
    HorizonSolution { value, policy }
}

/// The exact value of `policy` under `objective` and the cap, per state at step 0.
pub fn evaluate_horizon(
    mdp: &TabularMdp,
    policy: Policy,
    beta: f64,
    gamma: f64,
    objective: Objective,
) -> Vec<f64> {
    let (n, horizon) = (mdp.num_states(), mdp.max_steps as usize);
    let mut next = vec![0.0; n];
    for t in (0..horizon).rev() {
        let mut here = vec![0.0; n];
        for s in (0..n).filter(|&s| !mdp.terminal[s]) {
            let actions = (0..mdp.num_actions()).filter(|&a| policy.prob(t, s, a) > 0.0);
            here[s] = if beta == 0.0 {
                actions
                    .map(|a| {
                        policy.prob(t, s, a)
                            * action_value(mdp, (s, a, t), beta, gamma, objective, &next)
                    })
                    .sum()
            } else {
                let terms: Vec<(f64, f64)> = actions
                    .map(|a| {
                        (
                            policy.prob(t, s, a),
                            action_value(mdp, (s, a, t), beta, gamma, objective, &next),
                        )
                    })
                    .collect();
                log_sum_exp(terms.into_iter())
            };
        }
        next = here;
    }
    next
}

/// The probability that an episode from the start visits each state (the start included) under
/// `policy` before it ends or reaches the cap.
pub fn reach_probability(mdp: &TabularMdp, policy: Policy) -> Vec<f64> {
    let (n, horizon) = (mdp.num_states(), mdp.max_steps as usize);
    (0..n)
        .map(|target| {
            // h_t(s): P(visit `target` at some step ≥ t | s at step t)
            let mut next: Vec<f64> = (0..n).map(|s| f64::from(u8::from(s == target))).collect();
            for t in (0..horizon).rev() {
                let here: Vec<f64> = (0..n)
                    .map(|s| {
                        if s == target {
                            1.0
                        } else if mdp.terminal[s] {
                            0.0
                        } else {
                            (0..mdp.num_actions())
                                .map(|a| {
                                    policy.prob(t, s, a)
                                        * mdp.transitions[s][a]
                                            .iter()
                                            .map(|o| o.prob * next[o.next])
                                            .sum::<f64>()
                                })
                                .sum()
                        }
                    })
                    .collect();
                next = here;
            }
            next[mdp.start]
        })
        .collect()
}

/// The probability that an episode from the start is still running after T steps (truncated
/// by the cap) under `policy`.
pub fn cap_probability(mdp: &TabularMdp, policy: Policy) -> f64 {
    let n = mdp.num_states();
    let mut mass = vec![0.0; n];
    mass[mdp.start] = 1.0;
    for t in 0..mdp.max_steps as usize {
        let mut next = vec![0.0; n];
        for s in (0..n).filter(|&s| !mdp.terminal[s] && mass[s] > 0.0) {
            for a in 0..mdp.num_actions() {
                let p = policy.prob(t, s, a);
                for o in &mdp.transitions[s][a] {
                    next[o.next] += mass[s] * p * o.prob;
                }
            }
        }
        mass = next;
    }
    (0..n).filter(|&s| !mdp.terminal[s]).map(|s| mass[s]).sum()
}

/// The β in `[lo, hi]` at which the optimal action of `objective` in `state` at step `t`
/// changes, each to within `tol`: the grid of `steps` points is scanned for changes and each
/// change bisected.
#[allow(clippy::too_many_arguments)]
pub fn switching_points_horizon(
    mdp: &TabularMdp,
    (state, t): (usize, usize),
    gamma: f64,
    objective: Objective,
    lo: f64,
    hi: f64,
    steps: usize,
    tol: f64,
) -> Vec<f64> {
    let action = |beta: f64| solve_horizon(mdp, beta, gamma, objective).policy[t][state];
    super::solve::switches(action, lo, hi, steps, tol)
}

/// The optimum of `objective` on a layered MDP ([`TabularMdp::layers`]) as the stationary
/// policy it is: each state's value (`u`: u, or w for [`Objective::Return`]), action and
/// action values at the one step it occurs; `None` where the MDP is not layered. Backward
/// induction runs over the MDP's depth only (every episode has ended by then, so the steps up
/// to the cap would add nothing).
pub fn solve_layered(
    mdp: &TabularMdp,
    beta: f64,
    gamma: f64,
    objective: Objective,
) -> Option<Solution> {
    let layers = mdp.layers()?;
    let depth = layers.iter().max().map_or(0, |d| d + 1);
    let sol = solve_to(mdp, beta, gamma, objective, depth);
    let n = mdp.num_states();
    let q = (0..n)
        .map(|s| {
            if mdp.terminal[s] {
                return Vec::new();
            }
            let t = layers[s];
            (0..mdp.num_actions())
                .map(|a| action_value(mdp, (s, a, t), beta, gamma, objective, &sol.value[t + 1]))
                .collect()
        })
        .collect();
    Some(Solution {
        u: (0..n).map(|s| sol.value[layers[s]][s]).collect(),
        policy: (0..n).map(|s| sol.policy[layers[s]][s]).collect(),
        q,
    })
}

/// Every state's switching points of `objective` on a layered MDP: per state, the β in
/// `[lo, hi]` at which its optimal action changes, each to within `tol` (one scan of `steps`
/// points for all states, then a bisection per change); empty for terminal states; `None`
/// where the MDP is not layered.
pub fn state_switches(
    mdp: &TabularMdp,
    gamma: f64,
    objective: Objective,
    (lo, hi): (f64, f64),
    steps: usize,
    tol: f64,
) -> Option<Vec<Vec<f64>>> {
    let policy = |beta: f64| solve_layered(mdp, beta, gamma, objective).map(|o| o.policy);
    let grid: Vec<f64> = (0..=steps)
        .map(|i| lo + (hi - lo) * i as f64 / steps as f64)
        .collect();
    let scanned: Vec<Vec<usize>> = grid.iter().map(|&b| policy(b)).collect::<Option<_>>()?;
    let mut out = vec![Vec::new(); mdp.num_states()];
    for (s, found) in out.iter_mut().enumerate() {
        for (w, acts) in grid.windows(2).zip(scanned.windows(2)) {
            if acts[0][s] == acts[1][s] {
                continue;
            }
            let action = |beta: f64| policy(beta).map_or(usize::MAX, |p| p[s]);
            found.extend(super::solve::switches(action, w[0], w[1], 1, tol));
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests;
