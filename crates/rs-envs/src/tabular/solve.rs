//! The infinite-horizon solution of the nested recursion (see the module documentation of
//! [`super`]): value iteration to its fixed point, exact evaluation of a stochastic policy, and
//! the β at which an optimal action changes.

use super::TabularMdp;

/// A state's value and action: the solution of the optimality recursion ([`solve`]), or of an
/// objective on a layered MDP ([`super::horizon::solve_layered`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// u*(s) (for β = 0: V*(s)), or the objective's value at the state's step; 0 in terminal
    /// states.
    pub u: Vec<f64>,
    /// The optimal action in each non-terminal state (ties: the lowest index); 0 in terminal
    /// states.
    pub policy: Vec<usize>,
    /// Per state, the value of each action (the inner expression of the recursion).
    pub q: Vec<Vec<f64>>,
}

impl Solution {
    /// The policy as π(a|s) (one-hot rows), for [`super::horizon::reach_probability`] and
    /// [`super::horizon::evaluate_horizon`].
    pub fn pi(&self, mdp: &TabularMdp) -> Vec<Vec<f64>> {
        (0..mdp.num_states())
            .map(|s| {
                (0..mdp.num_actions())
                    .map(|a| f64::from(u8::from(self.policy[s] == a)))
                    .collect()
            })
            .collect()
    }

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
pub(crate) fn log_sum_exp(terms: impl Iterator<Item = (f64, f64)> + Clone) -> f64 {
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
    switches(action, lo, hi, steps, tol)
}

/// The β in `[lo, hi]` at which `action(β)` changes, each to within `tol`: the grid of `steps`
/// points is scanned for changes and each change bisected.
pub(crate) fn switches(
    action: impl Fn(f64) -> usize,
    lo: f64,
    hi: f64,
    steps: usize,
    tol: f64,
) -> Vec<f64> {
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

#[cfg(test)]
mod tests {
    use super::super::Outcome;
    use super::*;

    #[test]
    fn the_gambles_switching_point_is_the_closed_form() {
        // With d = win − sure = sure − lose: p·e^{βd} + (1 − p)·e^{−βd} = 1, so e^{βd} =
        // (1 − p)/p and β* = ln((1 − p)/p) / (win − sure), read off each table (the costs
        // version: sure −1, win 0, so the divisor is 1, not sure = −1; a gamble of d = 3).
        for mdp in [
            TabularMdp::gamble_default(),
            TabularMdp::gamble_costs(),
            TabularMdp::gamble(2.0, 5.0, -1.0, 0.6),
        ] {
            let sure = mdp.transitions[0][0][0].reward;
            let win = mdp.transitions[0][1][0].reward;
            let want = (0.4f64 / 0.6).ln() / (win - sure);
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
}
