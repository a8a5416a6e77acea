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
use super::solve::log_sum_exp;

/// What a learner maximises, under the episode cap.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// The nested entropic value of the exponential critic (the TD learners).
    Nested,
    /// The certainty equivalent of the episode's discounted return (REINFORCE).
    Return,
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
        Objective::Nested => (1.0, gamma),
        Objective::Return => (gamma.powi(t as i32), 1.0),
    };
    if beta == 0.0 {
        outs.iter()
            .map(|o| o.prob * (weight * o.reward + carry * next[o.next]))
            .sum()
    } else {
        log_sum_exp(
            outs.iter()
                .map(|o| (o.prob, beta * weight * o.reward + carry * next[o.next])),
        )
    }
}

/// The optimum of `objective` under the cap, by backward induction over t = T−1..0.
pub fn solve_horizon(
    mdp: &TabularMdp,
    beta: f64,
    gamma: f64,
    objective: Objective,
) -> HorizonSolution {
    let (n, horizon) = (mdp.num_states(), mdp.max_steps as usize);
    let better = |x: f64, y: f64| if beta < 0.0 { x < y } else { x > y };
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

#[cfg(test)]
mod tests {
    use super::super::{evaluate, solve, switching_points};
    use super::*;
    use crate::NumpyRng;
    use crate::onehot::DiscreteEnv;

    fn uniform(mdp: &TabularMdp) -> Vec<Vec<f64>> {
        let k = mdp.num_actions();
        vec![vec![1.0 / k as f64; k]; mdp.num_states()]
    }

    /// The shortcut's switching point from its explicit formulas: the safe path's u is
    /// β·Σ_{k<8} −γ^k; the short path's u_k = ln(0.95·e^{−β + γu_{k+1}} + 0.05·e^{−20β}),
    /// u_3 = 0, from step 3 back to the start; bisected on their difference.
    #[test]
    fn the_shortcut_switches_where_its_formulas_say() {
        let gamma = 0.99f64;
        let diff = |beta: f64| {
            let safe = beta * -(0..8).map(|k| gamma.powi(k)).sum::<f64>();
            let mut u = 0.0;
            for _ in 0..3 {
                u = (0.95 * (-beta + gamma * u).exp() + 0.05 * (-20.0 * beta).exp()).ln();
            }
            // the certainty equivalents' difference (short − safe)
            (u - safe) / beta
        };
        let (mut lo, mut hi) = (-0.2, -0.01);
        for _ in 0..200 {
            let m = 0.5 * (lo + hi);
            if (diff(m) > 0.0) == (diff(lo) > 0.0) {
                lo = m;
            } else {
                hi = m;
            }
        }
        assert!((lo - -0.082_192_683_3).abs() < 1e-9, "{lo}");
        let mdp = TabularMdp::risky_shortcut_default();
        for found in [
            switching_points(&mdp, 0, gamma, -0.2, -0.01, 19, 1e-11),
            switching_points_horizon(
                &mdp,
                (0, 0),
                gamma,
                Objective::Nested,
                -0.2,
                -0.01,
                19,
                1e-11,
            ),
        ] {
            assert_eq!(found.len(), 1, "{found:?}");
            assert!((found[0] - lo).abs() < 1e-9, "{found:?} {lo}");
        }
    }

    /// REINFORCE's objective switches elsewhere: −0.083179 at γ = 0.99 (−0.088087 at γ = 1),
    /// by the certainty equivalent of the short path's return distribution (a crash at step t
    /// pays −Σ_{k<t} γ^k − 20γ^t) against the safe path's −Σ_{k<8} γ^k.
    #[test]
    fn reinforces_objective_has_its_own_switching_point() {
        let mdp = TabularMdp::risky_shortcut_default();
        for (gamma, want) in [(0.99, -0.083_179), (1.0, -0.088_087)] {
            let found = switching_points_horizon(
                &mdp,
                (0, 0),
                gamma,
                Objective::Return,
                -0.2,
                -0.01,
                19,
                1e-11,
            );
            assert_eq!(found.len(), 1, "{found:?}");
            assert!((found[0] - want).abs() < 1e-5, "γ {gamma}: {found:?}");
        }
        // a gamble is one step: both objectives and the unbounded solve agree
        let g = TabularMdp::gamble_default();
        let want = (0.4f64 / 0.6).ln();
        for objective in [Objective::Nested, Objective::Return] {
            let found = switching_points_horizon(&g, (0, 0), 0.99, objective, -2.0, 2.0, 40, 1e-12);
            assert!(
                found.len() == 1 && (found[0] - want).abs() < 1e-9,
                "{found:?}"
            );
        }
    }

    /// Where every policy ends before the cap (the gambles and the shortcut), the capped nested
    /// values are the unbounded ones, for the optimum and for uniform play, at every sign of β;
    /// on the cliff uniform play reaches the cap, so there they differ.
    #[test]
    fn the_cap_binds_on_the_cliff_only() {
        let gamma = 0.99;
        for mdp in [
            TabularMdp::gamble_default(),
            TabularMdp::gamble_costs(),
            TabularMdp::risky_shortcut_default(),
        ] {
            let pi = uniform(&mdp);
            assert_eq!(
                cap_probability(&mdp, Policy::Stationary(&pi)),
                0.0,
                "{}",
                mdp.name
            );
            for beta in [-1.0, -0.1, 0.0, 0.3] {
                let capped = solve_horizon(&mdp, beta, gamma, Objective::Nested);
                let free = solve(&mdp, beta, gamma, 1e-14);
                let s = mdp.start;
                assert!(
                    (capped.value[0][s] - free.u[s]).abs() < 1e-12,
                    "{} {beta}",
                    mdp.name
                );
                let e = evaluate_horizon(
                    &mdp,
                    Policy::Stationary(&pi),
                    beta,
                    gamma,
                    Objective::Nested,
                );
                let f = evaluate(&mdp, &pi, beta, gamma, 1e-14);
                assert!((e[s] - f[s]).abs() < 1e-12, "{} {beta}", mdp.name);
            }
        }
        let cliff = TabularMdp::slippery_cliff_default();
        let pi = uniform(&cliff);
        let p_cap = cap_probability(&cliff, Policy::Stationary(&pi));
        assert!(p_cap > 1e-9 && p_cap < 0.1, "{p_cap}");
    }

    /// The finite-horizon evaluation against Monte Carlo of the environment itself: uniform
    /// play on the slippery cliff, 200,000 episodes, the certainty equivalent of the discounted
    /// return at β = 0.2 and the mean return at β = 0, each within 4 standard errors.
    #[test]
    fn the_finite_horizon_values_are_the_environments() {
        let mut env = TabularMdp::slippery_cliff_default();
        let gamma = 0.99f64;
        let pi = uniform(&env);
        let mut rng = NumpyRng::from_seed(7);
        let episodes = 200_000;
        let returns: Vec<f64> = (0..episodes)
            .map(|i| {
                env.reset(Some(i));
                let (mut g, mut t) = (0.0, 0);
                loop {
                    let a = ((rng.next_double() * 4.0) as usize).min(3);
                    let step = env.step(a).expect("a valid action");
                    g += gamma.powi(t) * step.reward;
                    t += 1;
                    if step.terminated || step.truncated {
                        break;
                    }
                }
                g
            })
            .collect();
        let n = episodes as f64;
        // β = 0: the mean discounted return
        let mean = returns.iter().sum::<f64>() / n;
        let sd = (returns.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let exact = evaluate_horizon(&env, Policy::Stationary(&pi), 0.0, gamma, Objective::Return);
        assert!(
            (mean - exact[env.start]).abs() < 4.0 * sd / n.sqrt(),
            "{mean} {}",
            exact[env.start]
        );
        // β = 0.2: E e^{βG}, by the delta method on its logarithm
        let beta = 0.2;
        let e: Vec<f64> = returns.iter().map(|g| (beta * g).exp()).collect();
        let m = e.iter().sum::<f64>() / n;
        let se = (e.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() / n.sqrt();
        let exact = evaluate_horizon(
            &env,
            Policy::Stationary(&pi),
            beta,
            gamma,
            Objective::Return,
        );
        assert!(
            (m.ln() - exact[env.start]).abs() < 4.0 * se / m,
            "{} {}",
            m.ln(),
            exact[env.start]
        );
    }

    /// What the default cliff's optimum does (its documentation): the decision state switches
    /// from "right" to "down" at β* ≈ −1.05, the start from "up" to jumping ("right", into the
    /// cliff) at β ≈ −0.5487, and no state of the top row is reached by the optimum at these β.
    #[test]
    fn the_default_cliffs_optimum_jumps_rather_than_detours() {
        let mdp = TabularMdp::slippery_cliff_default();
        let decision = switching_points(&mdp, mdp.decision_state, 0.99, -2.0, 1.0, 30, 1e-9);
        assert_eq!(decision.len(), 1, "{decision:?}");
        assert!((decision[0] - -1.05).abs() < 0.01, "{decision:?}");
        let below = solve(&mdp, decision[0] - 0.05, 0.99, 1e-13);
        let above = solve(&mdp, decision[0] + 0.05, 0.99, 1e-13);
        assert_eq!(
            (
                above.policy[mdp.decision_state],
                below.policy[mdp.decision_state]
            ),
            (1, 2)
        );
        let start = switching_points(&mdp, mdp.start, 0.99, -2.0, 1.0, 30, 1e-9);
        assert_eq!(start.len(), 1, "{start:?}");
        assert!((start[0] - -0.548_656).abs() < 1e-4, "{start:?}");
        assert_eq!(solve(&mdp, -0.6, 0.99, 1e-13).policy[mdp.start], 1);
        assert_eq!(solve(&mdp, -0.5, 0.99, 1e-13).policy[mdp.start], 0);
        for beta in [-2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0] {
            let sol = solve_horizon(&mdp, beta, 0.99, Objective::Nested);
            let reach = reach_probability(&mdp, Policy::ByStep(&sol.policy));
            // the top row (states 0..5) is never stepped into by the optimum's own moves from
            // the row below it ("up" is never optimal there), only reached by slips
            assert!(
                (5..10).all(|s| sol.policy[0][s] != 0),
                "β {beta}: {:?}",
                sol.policy[0]
            );
            let top: f64 = reach[..5].iter().copied().fold(0.0, f64::max);
            assert!(top < 0.2, "β {beta}: {reach:?}");
        }
    }
}
