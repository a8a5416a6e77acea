use super::super::{Outcome, evaluate, solve, switching_points};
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

/// The cliff edge's every switching point, per state and objective (the values docs/learners.md
/// lists): each edge column switches once from `along` to `away` as β decreases, the nested
/// recursion's at −0.25565 (the start) … −0.45259 (the last column), REINFORCE's objective's at
/// −0.26386 … −0.47115; row 1 never switches (both actions walk on). At β = 0 the edge route's
/// value is its recursion by hand, V_c = 0.95·(−1 + γ·V_{c+1}) + 0.05·(−10), and the safe
/// route's the sure −4 − γ − γ² − γ³ − γ⁴; far below β* the optimum steps away at once and
/// reaches only row 1 (the safe route, never the cliff).
#[test]
fn the_cliff_edges_switches_per_state_and_objective() {
    let mdp = TabularMdp::cliff_edge_default();
    let gamma = 0.99f64;
    assert_eq!(mdp.layers(), Some(vec![0, 1, 2, 3, 4, 0, 1, 2, 3, 4, 0, 0]));
    let nested = [
        -0.255_647_295,
        -0.272_580_322,
        -0.303_073_514,
        -0.354_516_818,
        -0.452_587_232,
    ];
    let ret = [
        -0.263_862_845,
        -0.281_650_063,
        -0.313_732_670,
        -0.367_913_183,
        -0.471_152_522,
    ];
    for (objective, want) in [(Objective::Nested, nested), (Objective::Return, ret)] {
        let found = state_switches(&mdp, gamma, objective, (-3.0, 1.0), 400, 1e-11).unwrap();
        for (c, w) in want.iter().enumerate() {
            assert_eq!(
                found[c].len(),
                1,
                "{objective:?} column {c}: {:?}",
                found[c]
            );
            assert!(
                (found[c][0] - w).abs() < 1e-8,
                "{objective:?} {c}: {:?}",
                found[c]
            );
            let (above, below) = (found[c][0] + 1e-6, found[c][0] - 1e-6);
            let action = |b: f64| solve_layered(&mdp, b, gamma, objective).unwrap().policy[c];
            assert_eq!(
                (action(above), action(below)),
                (0, 1),
                "along above, away below"
            );
        }
        assert!(found[5..].iter().all(Vec::is_empty), "{found:?}");
    }
    let neutral = solve_layered(&mdp, 0.0, gamma, Objective::Nested).unwrap();
    let mut edge = 0.0;
    for _ in 0..5 {
        edge = 0.95 * (-1.0 + gamma * edge) + 0.05 * -10.0;
    }
    let safe = -4.0 - (1..5).map(|k| gamma.powi(k)).sum::<f64>();
    assert!((neutral.q[0][0] - edge).abs() < 1e-12 && (neutral.q[0][1] - safe).abs() < 1e-12);
    assert!(
        edge > safe && (safe - -7.900_995_01).abs() < 1e-12,
        "{edge} {safe}"
    );
    for objective in [Objective::Nested, Objective::Return] {
        let averse = solve_layered(&mdp, 3.0 * nested[0], gamma, objective).unwrap();
        let reach = reach_probability(&mdp, Policy::Stationary(&averse.pi(&mdp)));
        let reached: Vec<usize> = (0..10).filter(|&s| reach[s] > 0.0).collect();
        assert_eq!(reached, [0, 6, 7, 8, 9], "{objective:?}");
        assert_eq!(reach[11], 0.0, "never the cliff");
        let ce = certainty_equivalent(averse.u[0], 3.0 * nested[0]);
        assert!((ce - safe).abs() < 1e-9, "{objective:?}: {ce}");
    }
}

/// The published code's objective by hand. On a gamble u(a) = ln E e^{βR(a)} + γ·ln ε (the
/// end's V̄ = 0 under the floor ε = 1e-15), maximised for β < 0 on positive rewards (its |β|
/// sign rule): at β = −1 the lottery, whose certainty equivalent 0.73 is below the sure 1, at
/// β = −0.2 the sure 1; on the costs version (the rule negates the sign) minimised, the nested
/// optimum's choice. On a two-step chain (r = 1, then r = 2) u(s1) = 2β + γ·ln ε and
/// u(s0) = β + γ·ln(ε + e^{u(s1)}); at β = 0 it is the nested (Bellman) value.
#[test]
fn the_authors_objective_by_hand() {
    let (gamma, floor) = (0.99f64, AUTHORS_FLOOR.ln());
    let authors = |negative_rewards| Objective::Authors { negative_rewards };
    let g = TabularMdp::gamble_default();
    let o = solve_layered(&g, -1.0, gamma, authors(false)).unwrap();
    let sure = -1.0 + gamma * floor;
    let lottery = (0.6 * (-2.0f64).exp() + 0.4).ln() + gamma * floor;
    assert!((o.q[0][0] - sure).abs() < 1e-12 && (o.q[0][1] - lottery).abs() < 1e-12);
    assert_eq!(o.policy[0], 1, "u maximised: the lottery");
    assert_eq!(
        solve_layered(&g, -0.2, gamma, authors(false))
            .unwrap()
            .policy[0],
        0
    );
    let costs = TabularMdp::gamble_costs();
    assert_eq!(
        solve_layered(&costs, -1.0, gamma, authors(true))
            .unwrap()
            .policy[0],
        0
    );
    let t = vec![
        vec![vec![Outcome {
            prob: 1.0,
            next: 1,
            reward: 1.0,
        }]],
        vec![vec![Outcome {
            prob: 1.0,
            next: 2,
            reward: 2.0,
        }]],
        vec![],
    ];
    let chain = TabularMdp::new("chain", t, vec![false, false, true], 0, 10).unwrap();
    for beta in [-0.7f64, 0.3] {
        let u1 = 2.0 * beta + gamma * floor;
        let u0 = beta + gamma * (AUTHORS_FLOOR + u1.exp()).ln();
        let o = solve_layered(&chain, beta, gamma, authors(true)).unwrap();
        assert!(
            (o.u[1] - u1).abs() < 1e-12 && (o.u[0] - u0).abs() < 1e-12,
            "{o:?}"
        );
    }
    let zero = solve_layered(&chain, 0.0, gamma, authors(true)).unwrap();
    assert!((zero.u[0] - (1.0 + gamma * 2.0)).abs() < 1e-12);
    // not layered: a state reached at two steps
    let mut looped = TabularMdp::slippery_cliff_default();
    assert!(
        looped.layers().is_none() && solve_layered(&looped, 0.0, gamma, authors(true)).is_none()
    );
    looped.max_steps = 1;
    assert!(looped.layers().is_none());
}
