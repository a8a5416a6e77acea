//! The learners against the exact risk-sensitive optimum (the `truth` preset): small MDPs of
//! [`rs_envs::tabular`], solved by dynamic programming, and each learner trained on a grid of
//! β values spanning the MDP's switching point β*.
//!
//! For an MDP with transition table p(s′|s,a), r(s,a,s′) the exponential critic learns the
//! nested entropic value
//!
//! ```text
//! u*(s) = ext_a ln Σ_{s′} p(s′|s,a) · exp(β·r + γ·u*(s′))     (ext = max for β > 0, min for β < 0)
//! ```
//!
//! ([`rs_envs::tabular::solve`]); β = 0 is Bellman's optimality equation. An agent *finds the
//! β-optimal policy* when it puts at least [`FOUND`] on the DP-optimal actions (any of them
//! where they tie) in every state the optimal policy reaches from the start. Its *value gap* is
//! CE*(start) − CE^π(start) ≥ 0, certainty equivalents u/β (V for β = 0) in reward units, with
//! u^π the exact evaluation of the learned policy under the same recursion
//! ([`rs_envs::tabular::evaluate`]).
//!
//! The grid is β = c·β* for the [`MULTIPLES`] c; the *clear* points (|c − 1| ≥ ½) are those
//! far enough from the switch that the two actions' values differ clearly, and the registered
//! claims are judged on them only. The seeds ([`SEEDS`]) are disjoint from the seeds 0–9 the
//! learning rates and budgets were chosen on (the rs-train tests').

pub use crate::run_files::{TruthAgent, TruthCase, TruthCell, TruthFile, TruthLearner, TruthPoint};
use anyhow::Context;
use rs_agent::{
    ActorCriticConfig, AgentError, AgentSpec, AnyLearner, MlpConfig, PopulationDriver,
    PopulationLearner, ReinforceConfig, Variant, float_tensor,
};
use rs_envs::Env;
use rs_envs::onehot::OneHot;
use rs_envs::tabular::{TabularMdp, evaluate, solve, switching_points};

mod tasks;
pub use tasks::TruthTasks;

/// The probability an agent must put on the optimal actions in every reached state.
pub const FOUND: f64 = 0.9;

/// The grid's β values as multiples of β*, from most risk-averse to risk-seeking.
pub const MULTIPLES: [f64; 11] = [3.0, 2.0, 1.5, 1.25, 0.75, 0.5, 0.25, 0.0, -0.5, -1.0, -2.0];

/// The preset's seeds: 30 agents per (MDP, learner, β), disjoint from the tuning seeds 0–9.
pub const SEEDS: std::ops::Range<u64> = 1000..1030;

/// Hidden units of the actor and critic (one layer each).
pub const HIDDEN: usize = 16;

/// Whether the grid point c·β* is clear of the switch (|c − 1| ≥ ½).
pub fn is_clear(multiple: f64) -> bool {
    (multiple - 1.0).abs() >= 0.5
}

/// One MDP of the preset with the settings it is learned under.
#[derive(Debug, Clone)]
pub struct TruthMdp {
    /// The MDP.
    pub mdp: TabularMdp,
    /// Discount γ (the learners' and the solver's).
    pub gamma: f64,
    /// Training episodes per agent.
    pub episodes: u64,
    /// Learning rate (actor and critic, every learner).
    pub lr: f64,
    /// The switching point β* in the decision state (the one in the searched range).
    pub beta_star: f64,
}

impl TruthMdp {
    fn new(mdp: TabularMdp, gamma: f64, episodes: u64, lr: f64, range: (f64, f64)) -> Self {
        let points = switching_points(&mdp, mdp.decision_state, gamma, range.0, range.1, 60, 1e-6);
        let beta_star = points[0];
        TruthMdp {
            mdp,
            gamma,
            episodes,
            lr,
            beta_star,
        }
    }

    /// The grid's β values (c·β* for every c of [`MULTIPLES`]).
    pub fn grid(&self) -> Vec<f64> {
        // c = 0 gives +0, not −0
        MULTIPLES.iter().map(|c| c * self.beta_star + 0.0).collect()
    }
}

/// The preset's MDPs: the gamble, the gamble in costs, the risky shortcut and the slippery
/// cliff, each with its rate and budget.
pub fn mdps() -> Vec<TruthMdp> {
    vec![
        TruthMdp::new(TabularMdp::gamble_default(), 0.99, 2000, 1e-2, (-2.0, 0.0)),
        TruthMdp::new(TabularMdp::gamble_costs(), 0.99, 2000, 1e-2, (-2.0, 0.0)),
        TruthMdp::new(
            TabularMdp::risky_shortcut_default(),
            0.99,
            3000,
            5e-3,
            (-1.0, 0.0),
        ),
        TruthMdp::new(
            TabularMdp::slippery_cliff_default(),
            0.99,
            3000,
            5e-3,
            (-2.0, 0.0),
        ),
    ]
}

/// A trained population on a tabular MDP.
#[derive(Debug, Clone)]
pub struct Trained {
    /// π(a|s), `[agent][state][action]`.
    pub pi: Vec<Vec<Vec<f64>>>,
    /// The critic's start-state output (u for β ≠ 0, V for β = 0), averaged every 10 steps
    /// over the last fifth of training: a constant-step learner on noisy targets jitters
    /// around its fixed point.
    pub critic_start: Vec<f64>,
}

/// Train `agents` (a TD learner of `variant`, or REINFORCE where `variant` is `None`) on
/// `mdp` with discount `gamma` for `episodes` each; `stop` is asked between steps.
pub fn train<B: rs_agent::PopulationBackend>(
    mdp: &TabularMdp,
    gamma: f64,
    variant: Option<Variant>,
    agents: &[AgentSpec],
    episodes: u64,
    stop: &dyn Fn() -> bool,
) -> Result<Option<Trained>, AgentError> {
    let (n, a) = (mdp.num_states(), mdp.num_actions());
    let device = B::Device::default();
    let net = MlpConfig::new().with_hidden(vec![HIDDEN]);
    // no positive reward (the costs gamble, the shortcut, the cliff): what the published
    // code's sign rule asks of the environment
    let negative = mdp
        .transitions
        .iter()
        .flatten()
        .flatten()
        .all(|o| o.reward <= 0.0);
    let learner: AnyLearner<B> = match variant {
        Some(v) => ActorCriticConfig::new()
            .with_actor(net.clone())
            .with_critic(net)
            .with_gamma(gamma)
            .with_variant(v)
            .init::<B>(agents, n, a, negative, &device)
            .into(),
        None => ReinforceConfig::new()
            .with_actor(net.clone())
            .with_critic(net)
            .with_gamma(gamma)
            .init::<B>(agents, n, a, &device)
            .into(),
    };
    let p = agents.len();
    let envs = (0..p)
        .map(|_| Box::new(OneHot::new(mdp.clone())) as Box<dyn Env + Send>)
        .collect();
    let mut driver = PopulationDriver::new(learner, envs, episodes)?;
    // every agent sees every state once: the identity, [P, n, n]
    let eye: Vec<f32> = (0..p)
        .flat_map(|_| (0..n * n).map(|i| f32::from(u8::from(i / n == i % n))))
        .collect();
    let x = float_tensor::<B, 3>(eye, [p, n, n], &device);
    let start_values = |d: &mut PopulationDriver<B, AnyLearner<B>>| -> Vec<f64> {
        let v: Vec<f64> = d
            .learner()
            .parts()
            .1
            .forward(x.clone())
            .into_data()
            .iter::<f64>()
            .collect();
        (0..p).map(|k| v[k * n + mdp.start]).collect()
    };
    let (mut sums, mut samples, mut steps) = (vec![0.0f64; p], 0.0f64, 0u64);
    while !driver.is_done() {
        if stop() {
            return Ok(None);
        }
        driver.step()?;
        steps += 1;
        let done = driver
            .progress()
            .iter()
            .map(|q| q.episodes_done)
            .min()
            .unwrap_or(0);
        if steps % 10 == 0 && done * 5 >= episodes * 4 {
            for (sum, v) in sums.iter_mut().zip(start_values(&mut driver)) {
                *sum += v;
            }
            samples += 1.0;
        }
    }
    let probs: Vec<f64> = driver
        .learner()
        .actor()
        .log_probs(x)
        .exp()
        .into_data()
        .iter::<f64>()
        .collect();
    Ok(Some(Trained {
        pi: (0..p)
            .map(|k| {
                (0..n)
                    .map(|s| probs[(k * n + s) * a..(k * n + s + 1) * a].to_vec())
                    .collect()
            })
            .collect(),
        critic_start: sums.iter().map(|v| v / samples.max(1.0)).collect(),
    }))
}

/// The states the deterministic policy `policy` reaches from the start with positive
/// probability (terminal states excluded).
pub fn reached(mdp: &TabularMdp, policy: &[usize]) -> Vec<usize> {
    let mut seen = vec![false; mdp.num_states()];
    let mut stack = vec![mdp.start];
    while let Some(s) = stack.pop() {
        if seen[s] || mdp.terminal[s] {
            continue;
        }
        seen[s] = true;
        stack.extend(mdp.transitions[s][policy[s]].iter().map(|o| o.next));
    }
    (0..seen.len()).filter(|&s| seen[s]).collect()
}

/// Judge one agent's policy `pi` (`[state][action]`) on `mdp` at `beta`.
pub fn judge(
    mdp: &TabularMdp,
    gamma: f64,
    beta: f64,
    pi: &[Vec<f64>],
    critic_start: Option<f64>,
    seed: u64,
) -> TruthAgent {
    let opt = solve(mdp, beta, gamma, 1e-13);
    let on_optimal = |s: usize| -> f64 {
        let best = opt.q[s][opt.policy[s]];
        (0..opt.q[s].len())
            .filter(|&a| (opt.q[s][a] - best).abs() <= 1e-9 * best.abs().max(1.0))
            .map(|a| pi[s][a])
            .sum()
    };
    let p_optimal = reached(mdp, &opt.policy)
        .into_iter()
        .map(on_optimal)
        .fold(1.0f64, f64::min);
    let mut policy = pi.to_vec();
    for (row, &end) in policy.iter_mut().zip(&mdp.terminal) {
        if end {
            row.clear();
        }
    }
    let u = evaluate(mdp, &policy, beta, gamma, 1e-12)[mdp.start];
    let ce = if beta == 0.0 { u } else { u / beta };
    TruthAgent {
        seed,
        p_risky: pi[mdp.decision_state][mdp.risky_action],
        p_optimal,
        optimal: p_optimal >= FOUND,
        value_gap: opt.certainty_equivalent(mdp.start, beta) - ce,
        critic_gap: critic_start.map(|c| (c - u).abs() / u.abs().max(1.0)),
    }
}

/// What [`learner_cells`] returns for one (MDP, learner) pair.
type PairCells = anyhow::Result<Option<Vec<TruthCell>>>;

/// One learner on `m` at every point of its grid, `seeds` agents each: one cell per grid
/// point, in the grid's order; `None` when `stop` fired.
fn learner_cells<B: rs_agent::PopulationBackend>(
    m: &TruthMdp,
    learner: TruthLearner,
    seeds: &[u64],
    episodes: u64,
    stop: &dyn Fn() -> bool,
) -> PairCells {
    let grid = m.grid();
    // Agents are independent, so a grid point whose agent diverges is dropped and the
    // rest trained again: the others' results are the same bits either way.
    let mut live: Vec<usize> = (0..grid.len()).collect();
    let mut diverged: Vec<(usize, String)> = Vec::new();
    let t = loop {
        let agents: Vec<AgentSpec> = live
            .iter()
            .flat_map(|&i| {
                let (beta, lr) = (grid[i], m.lr);
                seeds.iter().map(move |&s| AgentSpec::new(s, beta, lr))
            })
            .collect();
        if agents.is_empty() {
            break None;
        }
        match train::<B>(&m.mdp, m.gamma, learner.variant(), &agents, episodes, stop) {
            Ok(Some(t)) => break Some(t),
            Ok(None) => return Ok(None),
            Err(AgentError::NonFinite { agent, episode, .. }) => {
                let point = live.remove(agent / seeds.len());
                diverged.push((
                    point,
                    format!(
                        "non-finite loss (seed {}, episode {episode})",
                        seeds[agent % seeds.len()]
                    ),
                ));
            }
            Err(e) => {
                return Err(anyhow::Error::new(e).context(format!(
                    "the truth preset: {} on {}",
                    learner.name(),
                    m.mdp.name
                )));
            }
        }
    };
    let cells =
        grid.iter()
            .enumerate()
            .map(|(i, &beta)| match (live.iter().position(|&l| l == i), &t) {
                (Some(slot), Some(t)) => TruthCell {
                    learner,
                    agents: (0..seeds.len())
                        .map(|j| {
                            let k = slot * seeds.len() + j;
                            judge(
                                &m.mdp,
                                m.gamma,
                                beta,
                                &t.pi[k],
                                (learner == TruthLearner::Default).then_some(t.critic_start[k]),
                                seeds[j],
                            )
                        })
                        .collect(),
                    diverged: None,
                },
                _ => TruthCell {
                    learner,
                    agents: Vec::new(),
                    diverged: diverged.iter().find(|d| d.0 == i).map(|d| d.1.clone()),
                },
            });
    Ok(Some(cells.collect()))
}
