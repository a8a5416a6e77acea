//! What each learner is judged against: its objective's exact optimum at a grid point
//! ([`Target`]), and per MDP its grid and every state's switching points ([`Plan`]).

use super::{
    CLEAR_DISTANCE, DELTA_FRACTION, FOUND, MULTIPLES, Objective, REACHED, TruthAgent, TruthLearner,
    TruthMdp, TruthSwitches, objective,
};
use rs_envs::tabular::horizon::{
    Policy, certainty_equivalent, evaluate_horizon, reach_probability, solve_layered,
    state_switches,
};
use rs_envs::tabular::{Solution, TabularMdp};

/// Scan points of the switching-point searches.
const SCAN: usize = 400;

/// The bisection's tolerance in β.
const TOL: f64 = 1e-10;

/// One learner's plan on one MDP: its objective, the β* its grid is built on and every state's
/// switching points of its objective over the grid's range [4β*, −3β*] (wide enough that a
/// switch outside it is at least [`CLEAR_DISTANCE`] from every grid point).
#[derive(Debug, Clone)]
pub struct Plan {
    /// The learner.
    pub learner: TruthLearner,
    /// What it is judged against.
    pub objective: Objective,
    /// The decision state's switch of the grid's objective (REINFORCE's own objective; the
    /// nested one for the TD learners).
    pub beta_star: f64,
    /// Per state, its objective's switching points (ascending).
    pub switches: Vec<Vec<f64>>,
    mdp: TabularMdp,
    gamma: f64,
}

impl Plan {
    pub(super) fn new(m: &TruthMdp, learner: TruthLearner) -> Self {
        let grid_objective = match learner {
            TruthLearner::Reinforce => Objective::Return,
            _ => Objective::Nested,
        };
        let layered = "the truth preset's MDPs are layered";
        let decision = state_switches(&m.mdp, m.gamma, grid_objective, m.range, SCAN, TOL)
            .expect(layered)
            .swap_remove(m.mdp.decision_state);
        let beta_star = *decision.first().unwrap_or_else(|| {
            panic!("{}: no switch in {:?}", m.mdp.name, m.range);
        });
        let range = (-4.0 * beta_star.abs(), 3.0 * beta_star.abs());
        let objective = objective(learner, &m.mdp);
        let switches = state_switches(&m.mdp, m.gamma, objective, range, SCAN, TOL).expect(layered);
        Plan {
            learner,
            objective,
            beta_star,
            switches,
            mdp: m.mdp.clone(),
            gamma: m.gamma,
        }
    }

    /// The grid's β values (c·β* for every c of [`MULTIPLES`]).
    pub fn grid(&self) -> Vec<f64> {
        // c = 0 gives +0, not −0
        MULTIPLES.iter().map(|c| c * self.beta_star + 0.0).collect()
    }

    /// The exact optimum at `beta`.
    pub fn target(&self, beta: f64) -> Target {
        Target::new(&self.mdp, self.gamma, beta, self.objective)
    }

    /// Whether `target`'s β is at least [`CLEAR_DISTANCE`] (relative) from every switch of
    /// every state its optimum reaches (a relative slack of 1e-6 for the bisections' error).
    pub fn is_clear(&self, target: &Target) -> bool {
        target.reached.iter().all(|&s| {
            self.switches[s]
                .iter()
                .all(|&b| (target.beta - b).abs() >= CLEAR_DISTANCE * b.abs() * (1.0 - 1e-6))
        })
    }

    /// The states with switching points, by name, for the report.
    pub fn named_switches(&self) -> Vec<TruthSwitches> {
        (self.switches.iter().enumerate())
            .filter(|(_, b)| !b.is_empty())
            .map(|(s, b)| TruthSwitches {
                state: self.mdp.state_name(s),
                betas: b.clone(),
            })
            .collect()
    }
}

/// The exact optimum of an objective at one β, with what judging an agent against it needs.
#[derive(Debug, Clone)]
pub struct Target {
    /// The objective.
    pub objective: Objective,
    /// β.
    pub beta: f64,
    /// γ.
    pub gamma: f64,
    /// The optimum (a stationary policy: the MDP is layered).
    pub optimum: Solution,
    /// The non-terminal states the optimum reaches with probability ≥ [`REACHED`].
    pub reached: Vec<usize>,
    /// The optimum's certainty equivalent at the start.
    pub optimal_value: f64,
    /// The best certainty equivalent at the start of a policy of the other class (the other
    /// choice in the decision state, the start).
    pub other_value: f64,
    /// δ: [`DELTA_FRACTION`] of the shortfall of the other class.
    pub delta: f64,
}

impl Target {
    /// The optimum of `objective` on the layered `mdp` at `beta`.
    pub fn new(mdp: &TabularMdp, gamma: f64, beta: f64, objective: Objective) -> Self {
        let optimum = solve_layered(mdp, beta, gamma, objective).expect("a layered MDP");
        let reach = reach_probability(mdp, Policy::Stationary(&optimum.pi(mdp)));
        let reached = (0..mdp.num_states())
            .filter(|&s| !mdp.terminal[s] && reach[s] >= REACHED)
            .collect();
        let d = mdp.decision_state;
        let risky = |a: usize| a == mdp.risky_action;
        let best_class = risky(optimum.policy[d]);
        let minimise = objective.minimises(beta);
        let other = (0..optimum.q[d].len())
            .filter(|&a| risky(a) != best_class)
            .map(|a| optimum.q[d][a])
            .reduce(|x, y| if minimise { x.min(y) } else { x.max(y) })
            .expect("two classes of action in the decision state");
        let best = optimum.u[mdp.start];
        Target {
            objective,
            beta,
            gamma,
            reached,
            optimal_value: certainty_equivalent(best, beta),
            other_value: certainty_equivalent(other, beta),
            delta: DELTA_FRACTION * objective.shortfall(best, other, beta),
            optimum,
        }
    }

    /// Judge one agent's policy `pi` (`[state][action]`): its least probability on the
    /// optimal actions (ties within 1e-9 relative) over the reached states, and its exact
    /// value gap at the start; `critic_start` is its critic's start value (u, or V at β = 0).
    pub fn judge(
        &self,
        mdp: &TabularMdp,
        pi: &[Vec<f64>],
        critic_start: Option<f64>,
        seed: u64,
    ) -> TruthAgent {
        let on_optimal = |s: usize| -> f64 {
            let q = &self.optimum.q[s];
            let best = q[self.optimum.policy[s]];
            (0..q.len())
                .filter(|&a| (q[a] - best).abs() <= 1e-9 * best.abs().max(1.0))
                .map(|a| pi[s][a])
                .sum::<f64>()
                .min(1.0)
        };
        let p_optimal = self
            .reached
            .iter()
            .map(|&s| on_optimal(s))
            .fold(1.0f64, f64::min);
        let (beta, gamma) = (self.beta, self.gamma);
        let u =
            evaluate_horizon(mdp, Policy::Stationary(pi), beta, gamma, self.objective)[mdp.start];
        let value_gap = (self.objective).shortfall(self.optimum.u[mdp.start], u, beta);
        let acts_optimally = p_optimal >= FOUND;
        let within_delta = value_gap <= self.delta;
        TruthAgent {
            seed,
            p_risky: pi[mdp.decision_state][mdp.risky_action],
            p_optimal,
            acts_optimally,
            within_delta,
            optimal: acts_optimally && within_delta,
            value_gap,
            critic_gap: critic_start.map(|c| (c - u).abs() / u.abs().max(1.0)),
        }
    }
}
