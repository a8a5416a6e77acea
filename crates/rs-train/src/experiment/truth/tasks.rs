//! The truth preset's tasks: one population per (MDP, learner) pair, taken by workers, kept as
//! files of their own, put together in a fixed order.

use super::*;
use anyhow::Context;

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
    /// Each pair's plan (its objective, grid and switches).
    plans: Vec<Plan>,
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
        let plans = pairs.iter().map(|&(i, l)| mdps[i].plan(l)).collect();
        Self {
            mdps,
            seeds: seeds.to_vec(),
            episodes,
            pairs,
            plans,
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
            .map(|_| MULTIPLES.len() * self.seeds.len())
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
    /// thread on `backend`, checking `stop` between steps: its cells, `None` if stopped.
    pub fn train_task(
        &self,
        backend: BackendKind,
        t: usize,
        stop: &dyn Fn() -> bool,
    ) -> anyhow::Result<Option<Vec<TruthCell>>> {
        let (i, learner) = self.pairs[t];
        let budget = self.episodes.unwrap_or(self.mdps[i].episodes);
        learner_cells(
            backend,
            &self.mdps[i],
            &self.plans[t],
            learner,
            &self.seeds,
            budget,
            stop,
        )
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
    pub fn run_next(&self, backend: BackendKind, stop: &dyn Fn() -> bool) -> Option<bool> {
        let t = self.take()?;
        Some(self.record(t, self.train_task(backend, t, stop)))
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
            betas: self.plans[t].grid(),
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
            .all(|c| c.check(file.learner, &self.seeds, FOUND).is_ok());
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
        let mut plans = self.plans.into_iter();
        let mut cases = Vec::new();
        for (i, m) in mdps.iter().enumerate() {
            // one track per learner, in TruthLearner::ALL's order (the pairs' order)
            let tracks = (cells.by_ref().take(TruthLearner::ALL.len()))
                .zip(plans.by_ref())
                .map(|(cells, plan)| TruthTrack {
                    learner: plan.learner,
                    objective: describe(plan.objective),
                    beta_star: plan.beta_star,
                    switches: plan.named_switches(),
                    cells,
                })
                .collect();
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
                tracks,
            });
        }
        Ok(Some(TruthFile {
            found: FOUND,
            delta_fraction: DELTA_FRACTION,
            reached: REACHED,
            seeds: seeds.to_vec(),
            cases,
        }))
    }
}

/// What [`learner_cells`] returns for one (MDP, learner) pair.
type PairCells = anyhow::Result<Option<Vec<TruthCell>>>;

/// One learner on `m` at every point of its grid (`plan`'s), `seeds` agents each: one cell per grid
/// point, in the grid's order; `None` when `stop` fired.
fn learner_cells(
    backend: BackendKind,
    m: &TruthMdp,
    plan: &Plan,
    learner: TruthLearner,
    seeds: &[u64],
    episodes: u64,
    stop: &dyn Fn() -> bool,
) -> PairCells {
    let grid = plan.grid();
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
        match train(
            backend,
            &m.mdp,
            m.gamma,
            learner.variant(),
            &agents,
            episodes,
            stop,
        ) {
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
    let d = m.mdp.decision_state;
    let cells = grid
        .iter()
        .zip(MULTIPLES)
        .enumerate()
        .map(|(i, (&beta, multiple))| {
            let target = plan.target(beta);
            let agents = match (live.iter().position(|&l| l == i), &t) {
                (Some(slot), Some(t)) => (0..seeds.len())
                    .map(|j| {
                        let k = slot * seeds.len() + j;
                        let critic =
                            (learner == TruthLearner::Default).then_some(t.critic_start[k]);
                        target.judge(&m.mdp, &t.pi[k], critic, seeds[j])
                    })
                    .collect(),
                _ => Vec::new(),
            };
            TruthCell {
                multiple,
                beta,
                clear: plan.is_clear(&target),
                optimal_risky: target.optimum.policy[d] == m.mdp.risky_action,
                optimal_value: target.optimal_value,
                other_value: target.other_value,
                delta: target.delta,
                reached: target
                    .reached
                    .iter()
                    .map(|&s| m.mdp.state_name(s))
                    .collect(),
                diverged: (agents.is_empty())
                    .then(|| diverged.iter().find(|d| d.0 == i).map(|d| d.1.clone()))
                    .flatten(),
                agents,
            }
        });
    Ok(Some(cells.collect()))
}
