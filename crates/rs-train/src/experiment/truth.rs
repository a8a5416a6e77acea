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

/// The truth preset as independent tasks, one per (MDP, learner) pair, each a population of
/// its own: every learner trained and judged on every MDP at every β of its grid. Workers take
/// the tasks by [`TruthTasks::take`], the longest budgets first, and [`TruthTasks::finish`]
/// puts their results together in the order of the MDPs and of [`TruthLearner::ALL`], so the
/// file's bits do not depend on who ran which. With a directory ([`TruthTasks::keep_in`]),
/// each finished task's cells are kept there as a file of their own, so that a task can run in
/// another process and a preset stopped part way trains only the tasks it had not finished.
pub struct TruthTasks {
    mdps: Vec<TruthMdp>,
    seeds: Vec<u64>,
    episodes: Option<u64>,
    /// (MDP, learner) in the file's order.
    pairs: Vec<(usize, TruthLearner)>,
    /// Indices into `pairs` still to run, the longest budgets first.
    order: Vec<usize>,
    /// The next position in `order` to take.
    next: std::sync::atomic::AtomicUsize,
    /// Each pair's result, once run (or read back from `dir`).
    slots: Vec<std::sync::Mutex<Option<PairCells>>>,
    /// Where finished tasks' cells are kept (none: nowhere).
    dir: Option<std::path::PathBuf>,
}

/// One finished task's cells as [`TruthTasks::keep_in`]'s directory keeps them, with what it
/// was trained under, so that a file from other settings is not taken for it.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct TaskFile {
    mdp: String,
    learner: TruthLearner,
    episodes: u64,
    seeds: Vec<u64>,
    /// The grid's β values, one cell each.
    betas: Vec<f64>,
    cells: Vec<TruthCell>,
}

impl TruthTasks {
    /// The tasks on `mdps` (the preset's are [`mdps`]), `seeds` agents per cell, with
    /// `episodes` overriding each MDP's budget.
    pub fn new(mdps: Vec<TruthMdp>, seeds: &[u64], episodes: Option<u64>) -> Self {
        let pairs: Vec<(usize, TruthLearner)> = (0..mdps.len())
            .flat_map(|i| TruthLearner::ALL.into_iter().map(move |l| (i, l)))
            .collect();
        let mut order: Vec<usize> = (0..pairs.len()).collect();
        order.sort_by_key(|&t| std::cmp::Reverse(episodes.unwrap_or(mdps[pairs[t].0].episodes)));
        let slots = pairs.iter().map(|_| Default::default()).collect();
        Self {
            mdps,
            seeds: seeds.to_vec(),
            episodes,
            pairs,
            order,
            next: Default::default(),
            slots,
            dir: None,
        }
    }

    /// Keep each finished task's cells in `dir` (created when the first is written), and take
    /// those already there as finished: only the others are left to [`Self::take`]. A file
    /// that does not parse, or was trained under other settings, counts as not there.
    pub fn keep_in(mut self, dir: std::path::PathBuf) -> Self {
        self.dir = Some(dir);
        let done: Vec<usize> = (0..self.pairs.len())
            .filter(|&t| {
                let Some(cells) = self.read_task(t) else {
                    return false;
                };
                *self.slots[t].get_mut().expect("not shared yet") = Some(Ok(Some(cells)));
                true
            })
            .collect();
        self.order.retain(|t| !done.contains(t));
        self
    }

    /// The number of tasks.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Whether there are no tasks (no MDPs).
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The number of tasks not finished before (by an earlier run, in [`Self::keep_in`]'s
    /// directory).
    pub fn pending(&self) -> usize {
        self.order.len()
    }

    /// The number of tasks finished (here or earlier), failed ones included.
    pub fn finished(&self) -> usize {
        let done = |s: &std::sync::Mutex<Option<PairCells>>| {
            matches!(
                *s.lock().expect("a worker panicked"),
                Some(Ok(Some(_)) | Err(_))
            )
        };
        self.slots.iter().filter(|s| done(s)).count()
    }

    /// The MDPs.
    pub fn mdps(&self) -> &[TruthMdp] {
        &self.mdps
    }

    /// The agents of all the tasks.
    pub fn agents(&self) -> usize {
        let per_mdp: usize = self
            .mdps
            .iter()
            .map(|m| m.grid().len() * self.seeds.len())
            .sum();
        per_mdp * TruthLearner::ALL.len()
    }

    /// The task `t`, in words ("reinforce on gamble").
    pub fn describe(&self, t: usize) -> String {
        let (i, learner) = self.pairs[t];
        format!("{} on {}", learner.name(), self.mdps[i].mdp.name)
    }

    /// Take the next task neither taken nor finished before: its index, `None` when none is
    /// left.
    pub fn take(&self) -> Option<usize> {
        let k = self.next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        self.order.get(k).copied()
    }

    /// Train task `t` (an index [`Self::take`] gave, or any below [`Self::len`]) in this
    /// thread, checking `stop` between steps: its cells, `None` if stopped.
    pub fn train_task<B: rs_agent::PopulationBackend>(
        &self,
        t: usize,
        stop: &dyn Fn() -> bool,
    ) -> anyhow::Result<Option<Vec<TruthCell>>> {
        let (i, learner) = self.pairs[t];
        let budget = self.episodes.unwrap_or(self.mdps[i].episodes);
        learner_cells::<B>(&self.mdps[i], learner, &self.seeds, budget, stop)
    }

    /// Record task `t`'s result for [`Self::finish`], its cells also in the directory of
    /// [`Self::keep_in`] (atomically); returns whether it succeeded (its error is
    /// [`Self::finish`]'s, as is a failure to write the file).
    pub fn record(&self, t: usize, result: anyhow::Result<Option<Vec<TruthCell>>>) -> bool {
        let result = match result {
            Ok(Some(cells)) => self.keep(t, &cells).map(|()| Some(cells)),
            other => other,
        };
        let ok = result.is_ok();
        *self.slots[t].lock().expect("a worker panicked") = Some(result);
        ok
    }

    /// Record task `t` as another process finished it: its cells read back from the directory
    /// of [`Self::keep_in`]; returns whether they were there.
    pub fn record_from_file(&self, t: usize) -> bool {
        let result = self.read_task(t).map(Some).ok_or_else(|| {
            anyhow::anyhow!(
                "the truth preset: {}: its worker process left no result",
                self.describe(t)
            )
        });
        let ok = result.is_ok();
        *self.slots[t].lock().expect("a worker panicked") = Some(result);
        ok
    }

    /// Take the next task not yet taken and train it in this thread, checking `stop` between
    /// steps: `None` when every task is taken, else whether it succeeded (its error is
    /// [`Self::finish`]'s).
    pub fn run_next<B: rs_agent::PopulationBackend>(
        &self,
        stop: &dyn Fn() -> bool,
    ) -> Option<bool> {
        let t = self.take()?;
        Some(self.record(t, self.train_task::<B>(t, stop)))
    }

    /// The file of task `t` in the directory of [`Self::keep_in`].
    pub fn task_path(&self, t: usize) -> Option<std::path::PathBuf> {
        let (i, learner) = self.pairs[t];
        let mdp: String = (self.mdps[i].mdp.name.chars())
            .map(|c| match c {
                'a'..='z' | 'A'..='Z' | '0'..='9' | '-' | '_' => c,
                _ => '_',
            })
            .collect();
        let name = format!("{t:02}-{mdp}-{}.json", learner.name());
        self.dir.as_ref().map(|d| d.join(name))
    }

    fn task_file(&self, t: usize, cells: Vec<TruthCell>) -> TaskFile {
        let (i, learner) = self.pairs[t];
        TaskFile {
            mdp: self.mdps[i].mdp.name.clone(),
            learner,
            episodes: self.episodes.unwrap_or(self.mdps[i].episodes),
            seeds: self.seeds.clone(),
            betas: self.mdps[i].grid(),
            cells,
        }
    }

    /// Whether task `t` was finished earlier (its file read back by [`Self::keep_in`]).
    pub fn finished_earlier(&self, t: usize) -> bool {
        self.dir.is_some() && !self.order.contains(&t)
    }

    /// Write task `t`'s cells to its file in the directory of [`Self::keep_in`] (atomically;
    /// nothing without one).
    pub fn keep(&self, t: usize, cells: &[TruthCell]) -> anyhow::Result<()> {
        let Some(path) = self.task_path(t) else {
            return Ok(());
        };
        let dir = path.parent().expect("a file in a directory");
        // a real directory inside the experiment, never a link to somewhere else
        crate::files::check_run_subdir(dir)?;
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let file = self.task_file(t, cells.to_vec());
        crate::files::write_atomic(&path, &serde_json::to_vec(&file)?)?;
        crate::fault::point(&format!("truth-task-{t}"));
        Ok(())
    }

    /// Task `t`'s cells from its file, if it is there and was trained under these settings.
    fn read_task(&self, t: usize) -> Option<Vec<TruthCell>> {
        let path = self.task_path(t)?;
        let text = crate::files::read_input_text(&path, crate::files::Input::Truth).ok()?;
        let file: TaskFile = serde_json::from_str(&text).ok()?;
        let want = self.task_file(t, Vec::new());
        let bits = |b: &[f64]| b.iter().map(|b| b.to_bits()).collect::<Vec<u64>>();
        let same = (&file.mdp, file.learner, file.episodes, &file.seeds)
            == (&want.mdp, want.learner, want.episodes, &want.seeds)
            && bits(&file.betas) == bits(&want.betas);
        let sound = file
            .cells
            .iter()
            .all(|c| c.check(&self.seeds, FOUND).is_ok());
        (same && sound && file.cells.len() == want.betas.len()).then_some(file.cells)
    }

    /// The file from the tasks' results: the first error in the file's order, else `None` if
    /// a task was stopped or not run.
    pub fn finish(self) -> anyhow::Result<Option<TruthFile>> {
        let mut cells = Vec::with_capacity(self.pairs.len());
        let mut stopped = false;
        for slot in self.slots {
            match slot.into_inner().expect("a worker panicked") {
                Some(Ok(Some(c))) => cells.push(c),
                Some(Err(e)) => return Err(e),
                Some(Ok(None)) | None => stopped = true,
            }
        }
        if stopped {
            return Ok(None);
        }
        let (mdps, seeds, episodes) = (&self.mdps, &self.seeds, self.episodes);
        let budget = |i: usize| episodes.unwrap_or(mdps[i].episodes);
        let mut cells = cells.into_iter();
        let mut cases = Vec::new();
        for (i, m) in mdps.iter().enumerate() {
            let mut points: Vec<TruthPoint> = m
                .grid()
                .iter()
                .zip(MULTIPLES)
                .map(|(&beta, multiple)| {
                    let opt = solve(&m.mdp, beta, m.gamma, 1e-13);
                    TruthPoint {
                        beta,
                        multiple,
                        clear: is_clear(multiple),
                        optimal_risky: opt.policy[m.mdp.decision_state] == m.mdp.risky_action,
                        optimal_value: opt.certainty_equivalent(m.mdp.start, beta),
                        cells: Vec::new(),
                    }
                })
                .collect();
            // one cell per grid point from each learner, in TruthLearner::ALL's order
            for learner_cells in cells.by_ref().take(TruthLearner::ALL.len()) {
                for (point, cell) in points.iter_mut().zip(learner_cells) {
                    point.cells.push(cell);
                }
            }
            let safe = (0..m.mdp.num_actions())
                .find(|&a| a != m.mdp.risky_action)
                .unwrap_or(0);
            cases.push(TruthCase {
                mdp: m.mdp.name.clone(),
                actions: (
                    m.mdp.action_names[safe].clone(),
                    m.mdp.action_names[m.mdp.risky_action].clone(),
                ),
                gamma: m.gamma,
                episodes: budget(i),
                lr: m.lr,
                beta_star: m.beta_star,
                points,
            });
        }
        Ok(Some(TruthFile {
            found: FOUND,
            seeds: seeds.to_vec(),
            cases,
        }))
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
