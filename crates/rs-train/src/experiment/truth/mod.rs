//! The learners against the exact risk-sensitive optimum (the `truth` preset): small layered
//! MDPs of [`rs_envs::tabular`] solved exactly, each learner trained on a grid of β values
//! spanning its own objective's switching point β* and judged against the optimum of that
//! objective.
//!
//! Each learner maximises something of its own ([`objective`]):
//!
//! ```text
//! default, linear (nested):  u(s) = ext_a ln Σ_{s′} p(s′|s,a) · exp(β·r + γ·u(s′)),  u(end) = 0
//! reinforce (return):        ln E exp(β·G),  G = Σ_t γ^t·r_t the episode's discounted return
//! authors (its losses):      u(s) = ext′_a ln Σ p · exp(β·r + γ·ln(ε + e^{u(s′)})),  e^{u(end)} = 0
//! ```
//!
//! (ext = max for β > 0, min for β < 0; ext′ is min only for β < 0 on an MDP of costs, the
//! published code's sign rule, and ε = 1e-15: see [`Objective::Authors`]). Every MDP of the
//! preset is layered ([`TabularMdp::layers`]): each state occurs at one step only, every
//! episode ends before the cap, so each optimum is a stationary policy, the finite-horizon
//! solution ([`rs_envs::tabular::horizon`]) is exact and E e^{βR} is finite at every β without
//! relying on γ (a test asserts the cap is never reached, under the optimum and under uniform
//! play).
//!
//! An agent *finds* the optimum when (a) its exact start-state shortfall (the *value gap*,
//! certainty equivalents in reward units, the learned policy evaluated exactly) is at most
//! δ = [`DELTA_FRACTION`] of the difference between the optimum's certainty equivalent and
//! the best of the other class (the other choice in the decision state), and (b) it puts at
//! least [`FOUND`] on the optimal actions in every state the optimum reaches with probability
//! ≥ [`REACHED`]; both are recorded apart.
//!
//! The grid is β = c·β* for the [`MULTIPLES`] c, β* the decision state's switch of the
//! learner's grid objective (REINFORCE's own; the TD learners' nested one for `authors` too,
//! whose own objective switches at β = 0 where its sign rule turns). A grid point is *clear*
//! when it lies at least [`CLEAR_DISTANCE`] (relative, in β) from every switch of every state
//! the optimum reaches with probability ≥ [`REACHED`]; the claims are judged on clear points
//! only. The seeds ([`SEEDS`]) are disjoint from the seeds 0–9 the learning rates and budgets
//! were chosen on (the rs-train tests').

pub use crate::run_files::{
    TruthAgent, TruthCase, TruthCell, TruthFile, TruthLearner, TruthSwitches, TruthTrack,
};
use rs_agent::{
    ActorCriticConfig, AgentError, AgentSpec, AnyLearner, BackendKind, MlpConfig, PopulationDriver,
    PopulationLearner, ReinforceConfig, RunOn, Variant, WithBackend, float_tensor,
};
use rs_envs::Env;
use rs_envs::onehot::OneHot;
use rs_envs::tabular::TabularMdp;
use rs_envs::tabular::horizon::AUTHORS_FLOOR;
pub use rs_envs::tabular::horizon::Objective;

mod target;
mod tasks;
pub use target::{Plan, Target};
pub use tasks::TruthTasks;

/// The probability an agent must put on the optimal actions in every state the optimum
/// reaches (criterion (b)).
pub const FOUND: f64 = 0.9;

/// δ as a fraction of the certainty-equivalent difference between the optimum and the best
/// policy of the other class (criterion (a)).
pub const DELTA_FRACTION: f64 = 0.1;

/// The probability of reaching a state above which it counts as a state the optimum goes to.
pub const REACHED: f64 = 0.01;

/// How far (relative, in β) a clear grid point lies from every switch that matters.
pub const CLEAR_DISTANCE: f64 = 0.25;

/// The grid's β values as multiples of β*, from most risk-averse to risk-seeking.
pub const MULTIPLES: [f64; 11] = [3.0, 2.0, 1.5, 1.25, 0.75, 0.5, 0.25, 0.0, -0.5, -1.0, -2.0];

/// The preset's seeds: 30 agents per (MDP, learner, β), disjoint from the tuning seeds 0–9.
pub const SEEDS: std::ops::Range<u64> = 1000..1030;

/// Hidden units of the actor and critic (one layer each).
pub const HIDDEN: usize = 16;

/// The objective `learner` is judged against on `mdp`.
pub fn objective(learner: TruthLearner, mdp: &TabularMdp) -> Objective {
    match learner {
        TruthLearner::Default | TruthLearner::Linear => Objective::Nested,
        TruthLearner::Reinforce => Objective::Return,
        TruthLearner::Authors => Objective::Authors {
            negative_rewards: negative_rewards(mdp),
        },
    }
}

/// The objective in words, for the report.
pub fn describe(objective: Objective) -> String {
    match objective {
        Objective::Nested => "nested: u(s) = ext ln E exp(β·r + γ·u(s′)), u(end) = 0".into(),
        Objective::Return => "return: ln E exp(β·G), G the discounted return".into(),
        Objective::Authors { negative_rewards } => format!(
            "authors: u(s) = ext′ ln E exp(β·r + γ·ln({AUTHORS_FLOOR:e} + e^u(s′))), e^u(end) = 0; \
             ext′ {} for β < 0 (rewards {})",
            if negative_rewards { "min" } else { "max" },
            if negative_rewards {
                "all ≤ 0: the sign rule negates"
            } else {
                "not all ≤ 0: the sign rule keeps |β|"
            }
        ),
    }
}

/// Whether no reward of `mdp` is positive (the costs gamble, the shortcut, the cliff edge):
/// what the published code's sign rule asks of the environment.
pub fn negative_rewards(mdp: &TabularMdp) -> bool {
    mdp.transitions
        .iter()
        .flatten()
        .flatten()
        .all(|o| o.reward <= 0.0)
}

/// One MDP of the preset with the settings it is learned under.
#[derive(Debug, Clone)]
pub struct TruthMdp {
    /// The MDP (layered, its decision state the start).
    pub mdp: TabularMdp,
    /// Discount γ (the learners' and the solver's).
    pub gamma: f64,
    /// Training episodes per agent.
    pub episodes: u64,
    /// Learning rate (actor and critic, every learner).
    pub lr: f64,
    /// Where β* is looked for (the nested and return objectives' switch in the decision
    /// state).
    pub range: (f64, f64),
}

impl TruthMdp {
    /// `mdp` with its settings; panics unless it is layered with its decision state the
    /// start (every MDP of the preset is).
    pub fn new(mdp: TabularMdp, gamma: f64, episodes: u64, lr: f64, range: (f64, f64)) -> Self {
        assert!(
            mdp.layers().is_some() && mdp.decision_state == mdp.start,
            "{}: the truth preset takes layered MDPs deciding at the start",
            mdp.name
        );
        TruthMdp {
            mdp,
            gamma,
            episodes,
            lr,
            range,
        }
    }

    /// What `learner` is judged against here, with its grid and every state's switches.
    pub fn plan(&self, learner: TruthLearner) -> Plan {
        Plan::new(self, learner)
    }
}

/// The preset's MDPs: the gamble, the gamble in costs, the risky shortcut and the cliff edge,
/// each with its rate and budget.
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
            TabularMdp::cliff_edge_default(),
            0.99,
            20_000,
            1e-3,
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
/// `mdp` with discount `gamma` for `episodes` each, on `backend` (with autodiff); `stop` is
/// asked between steps.
pub fn train(
    backend: BackendKind,
    mdp: &TabularMdp,
    gamma: f64,
    variant: Option<Variant>,
    agents: &[AgentSpec],
    episodes: u64,
    stop: &dyn Fn() -> bool,
) -> Result<Option<Trained>, AgentError> {
    backend.run(TrainOn {
        mdp,
        gamma,
        variant,
        agents,
        episodes,
        stop,
    })
}

/// [`train`]'s arguments, for the backend a name picks.
struct TrainOn<'a> {
    mdp: &'a TabularMdp,
    gamma: f64,
    variant: Option<Variant>,
    agents: &'a [AgentSpec],
    episodes: u64,
    stop: &'a dyn Fn() -> bool,
}

impl WithBackend for TrainOn<'_> {
    type Output = Result<Option<Trained>, AgentError>;

    fn run<B: rs_agent::PopulationOps>(self) -> Self::Output {
        train_with::<burn::backend::Autodiff<B>>(self)
    }
}

/// [`train`] on the autodiff backend `B`.
fn train_with<B: rs_agent::PopulationBackend>(
    job: TrainOn<'_>,
) -> Result<Option<Trained>, AgentError> {
    let TrainOn {
        mdp,
        gamma,
        variant,
        agents,
        episodes,
        stop,
    } = job;
    let (n, a) = (mdp.num_states(), mdp.num_actions());
    let device = B::Device::default();
    let net = MlpConfig::new().with_hidden(vec![HIDDEN]);
    let negative = negative_rewards(mdp);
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
