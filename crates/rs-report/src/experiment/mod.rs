//! The paper's experiments as job lists (`docs/algorithm.md` §5): presets, the
//! deterministic sharding of a preset's jobs, and their grouping into populations.
//!
//! A job is one agent of a preset: (preset, configuration, learning rate, seed). Presets
//! overlap (Fig. 1's configurations are part of Fig. 3's, the ablation's default-mathematics
//! rows are Fig. 1's and Fig. 4's), so an experiment trains each distinct agent once: the
//! *training jobs* are the jobs with duplicates removed (same environment, learner, variant,
//! reward scale, episodes, β, learning rate and seed), numbered in order of first appearance.
//! Training jobs that share an environment and learner (so a network architecture) train as
//! one population, whatever their variant, reward scale and episodes. `--shard I/N` keeps the training
//! jobs whose index is ≡ I−1 (mod N), so the N shards partition the list and each is
//! reproducible; the report maps every preset's jobs back to the agents that trained them.

use crate::config::{Algo, BackendKind};
use rs_envs::EnvKind;
use rs_settings::Variant;
use serde::{Deserialize, Serialize};

pub mod merge;
pub mod perturb;
pub mod rates;

/// The presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// Fig. 1: Cart-Pole, β ∈ {0, +0.001, −0.001}, 2,000 episodes.
    Fig1,
    /// Fig. 2: Cart-Pole, neutral, 5,000 episodes, and the same agents' first 2,000.
    Fig2,
    /// Fig. 3: Cart-Pole, β ∈ {0, ±0.001, ±0.005, ±0.01} (CVaR10 against β).
    Fig3,
    /// Fig. 4: Acrobot, β ∈ {0, +0.1, −0.01} and the scripts' ±0.05, ±0.1.
    Fig4,
    /// The three learners (`default`, `linear`, `authors`) at every β of Figs 3 and 4, each
    /// single departure at the paper's β, the value-scale control (neutral learner, rewards
    /// × |β|) at every |β| and the failure-penalty control (neutral, V(terminal) = −K).
    Ablation,
    /// The learners against the exact risk-sensitive optimum (rs-train's `experiment::truth`): small MDPs
    /// solved by dynamic programming, every learner on a grid of β around each switching
    /// point. It has no configurations of its own; it writes `truth.json`.
    Truth,
}

impl Preset {
    /// Every preset, in order (`all`).
    pub const ALL: [Preset; 6] = [
        Preset::Fig1,
        Preset::Fig2,
        Preset::Fig3,
        Preset::Fig4,
        Preset::Ablation,
        Preset::Truth,
    ];

    /// The preset's name.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Fig1 => "fig1",
            Preset::Fig2 => "fig2",
            Preset::Fig3 => "fig3",
            Preset::Fig4 => "fig4",
            Preset::Ablation => "ablation",
            Preset::Truth => "truth",
        }
    }
}

/// One configuration of a preset (everything but learning rate and seed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Setup {
    /// Preset it belongs to.
    pub preset: Preset,
    /// Short label, unique within the preset (e.g. `b-0.001`, `cartpole-authors-b0.1`).
    pub label: String,
    /// Environment.
    pub env: EnvKind,
    /// Learner.
    pub algo: Algo,
    /// Risk parameter.
    pub beta: f64,
    /// Departures from the mathematics.
    pub variant: Variant,
    /// Reward scale before learning.
    pub reward_scale: f64,
    /// Training episodes.
    pub episodes: u64,
    /// V(terminal) of the neutral learner (0, or −K for the failure-penalty control).
    #[serde(default)]
    pub terminal_value: f64,
    /// The setup of the same preset whose chosen learning rate this one trains at, instead of
    /// being tuned itself (Fig. 2's 2,000-episode agents take the 5,000-episode rate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tuned_by: Option<String>,
}

/// Which stage of the protocol a job belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    /// Tuning seeds × the rate grid: each configuration's rate is chosen on these.
    Tune,
    /// Evaluation seeds at each configuration's chosen rate: every reported number.
    Eval,
}

/// One agent of an experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Position in the stage's job list.
    pub index: usize,
    /// The configuration.
    pub setup: Setup,
    /// Learning rate (actor and critic).
    pub lr: f64,
    /// Seed.
    pub seed: u64,
}

fn setup(preset: Preset, label: String, env: EnvKind, beta: f64) -> Setup {
    Setup {
        preset,
        label,
        env,
        algo: Algo::Ac,
        beta,
        variant: Variant::default(),
        reward_scale: 1.0,
        episodes: 2000,
        terminal_value: 0.0,
        tuned_by: None,
    }
}

fn beta_setups(preset: Preset, env: EnvKind, betas: &[f64], episodes: u64) -> Vec<Setup> {
    betas
        .iter()
        .map(|&b| Setup {
            episodes,
            ..setup(preset, format!("b{b}"), env, b)
        })
        .collect()
}

/// Fig. 3's β values (Cart-Pole).
pub const CARTPOLE_BETAS: [f64; 7] = [0.0, 0.001, -0.001, 0.005, -0.005, 0.01, -0.01];
/// Fig. 4's β values (Acrobot).
pub const ACROBOT_BETAS: [f64; 7] = [0.0, 0.1, -0.01, 0.05, -0.05, -0.1, 0.01];
/// The failure penalties K of the control V(terminal) = −K (Cart-Pole).
pub const PENALTIES: [f64; 2] = [100.0, 1000.0];

/// The learners every claim is judged under: (name, variant).
pub fn learners() -> [(&'static str, Variant); 3] {
    [
        ("default", Variant::default()),
        (
            "linear",
            Variant {
                critic_space: Variant::authors().critic_space,
                ..Variant::default()
            },
        ),
        ("authors", Variant::authors()),
    ]
}

/// The ablation's single departures, each alone on the mathematics.
fn departures() -> [(&'static str, Variant); 4] {
    let authors = Variant::authors();
    let d = Variant::default();
    [
        (
            "terminal",
            Variant {
                terminal: authors.terminal,
                ..d
            },
        ),
        (
            "sign",
            Variant {
                sign: authors.sign,
                ..d
            },
        ),
        (
            "discount",
            Variant {
                discount_weighting: true,
                ..d
            },
        ),
        (
            "stop",
            Variant {
                stop_rule: authors.stop_rule,
                ..d
            },
        ),
    ]
}

/// The configurations of a preset.
pub fn setups(preset: Preset) -> Vec<Setup> {
    use EnvKind::{Acrobot, Cartpole};
    match preset {
        Preset::Fig1 => beta_setups(preset, Cartpole, &[0.0, 0.001, -0.001], 2000),
        Preset::Fig2 => vec![
            Setup {
                episodes: 5000,
                ..setup(preset, "b0".into(), Cartpole, 0.0)
            },
            Setup {
                tuned_by: Some("b0".into()),
                ..setup(preset, "b0-at2000".into(), Cartpole, 0.0)
            },
        ],
        Preset::Fig3 => beta_setups(preset, Cartpole, &CARTPOLE_BETAS, 2000),
        Preset::Fig4 => beta_setups(preset, Acrobot, &ACROBOT_BETAS, 2000),
        Preset::Ablation => {
            let mut out = Vec::new();
            for (env, env_name, betas, paper_betas) in [
                (Cartpole, "cartpole", CARTPOLE_BETAS, [0.001, -0.001]),
                (Acrobot, "acrobot", ACROBOT_BETAS, [0.1, -0.01]),
            ] {
                // Every learner at every β; β = 0 of `default` and `linear` is the same
                // neutral learner, `authors` β = 0 is the published code's own neutral one
                // (γ^t weights and its stopping rule).
                for (name, variant) in learners() {
                    for beta in betas {
                        if beta == 0.0 && name == "linear" {
                            continue;
                        }
                        out.push(Setup {
                            variant,
                            ..setup(preset, format!("{env_name}-{name}-b{beta}"), env, beta)
                        });
                    }
                }
                for (name, variant) in departures() {
                    for beta in paper_betas {
                        out.push(Setup {
                            variant,
                            ..setup(preset, format!("{env_name}-{name}-b{beta}"), env, beta)
                        });
                    }
                }
                // Value-scale control: the neutral learner with rewards × |β|, whose targets
                // have the size of the exponential critic's (≈ β·V); one per distinct |β|.
                let mut scales: Vec<f64> = betas
                    .iter()
                    .filter(|b| **b != 0.0)
                    .map(|b| b.abs())
                    .collect();
                scales.sort_by(f64::total_cmp);
                scales.dedup();
                for scale in scales {
                    out.push(Setup {
                        reward_scale: scale,
                        ..setup(preset, format!("{env_name}-scale{scale}"), env, 0.0)
                    });
                }
            }
            // Failure-penalty control: is `terminal` an implicit penalty for falling?
            for k in PENALTIES {
                out.push(Setup {
                    terminal_value: -k,
                    ..setup(preset, format!("cartpole-penalty{k}"), Cartpole, 0.0)
                });
            }
            out
        }
        // trained apart, on its own seeds (`rs_train::truth`)
        Preset::Truth => Vec::new(),
    }
}

/// The tuning job list of `presets` for `seeds` × learning rates `lrs`, in a fixed order
/// (setups that take another's rate are not tuned).
pub fn jobs(presets: &[Preset], seeds: &[u64], lrs: &[f64]) -> Vec<Job> {
    let mut out = Vec::new();
    for &p in presets {
        for s in setups(p).into_iter().filter(|s| s.tuned_by.is_none()) {
            for &lr in lrs {
                for &seed in seeds {
                    out.push(Job {
                        index: out.len(),
                        setup: s.clone(),
                        lr,
                        seed,
                    });
                }
            }
        }
    }
    out
}

impl Job {
    /// The job as a person reads it: `fig3 b0.001 lr 7e-4 seed 3`.
    pub fn describe(&self) -> String {
        format!(
            "{} {} lr {:e} seed {}",
            self.setup.preset.name(),
            self.setup.label,
            self.lr,
            self.seed
        )
    }

    /// What identifies the agent this job trains: two jobs with the same key train the same
    /// agent, bit for bit.
    pub fn agent_key(&self) -> String {
        let s = &self.setup;
        format!(
            "{:?}|{:?}|{:?}|{:e}|{}|{:e}|{:e}|{}|{:e}",
            s.env,
            s.algo,
            s.variant,
            s.reward_scale,
            s.episodes,
            s.beta,
            self.lr,
            self.seed,
            s.terminal_value
        )
    }
}

/// The jobs with duplicate agents removed (first occurrence kept), renumbered 0, 1, ….
pub fn training_jobs(jobs: &[Job]) -> Vec<Job> {
    let mut seen = std::collections::HashSet::new();
    let mut out: Vec<Job> = Vec::new();
    for j in jobs {
        if seen.insert(j.agent_key()) {
            out.push(Job {
                index: out.len(),
                ..j.clone()
            });
        }
    }
    out
}

/// Everything an experiment directory was made with. Shards merge only when their plans are
/// equal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The presets.
    pub presets: Vec<Preset>,
    /// The tuning seeds (each configuration's rate is chosen on them).
    pub seeds: Vec<u64>,
    /// The evaluation seeds (disjoint from the tuning seeds; every reported number), of every
    /// environment not in `eval_seeds_by_env`.
    #[serde(default)]
    pub eval_seeds: Vec<u64>,
    /// The environments whose evaluation seeds differ from `eval_seeds` (`--eval-seeds
    /// 30,cartpole=120`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub eval_seeds_by_env: Vec<EnvSeeds>,
    /// The learning-rate grid.
    pub lrs: Vec<f64>,
    /// `--episodes`: every preset's training episodes overridden (quick trials).
    pub episodes: Option<u64>,
    /// Test episodes per agent after training.
    pub eval_episodes: usize,
    /// The backend.
    pub backend: BackendKind,
    /// The exptd version.
    pub exptd_version: String,
}

impl Plan {
    /// The evaluation seeds of `env`'s configurations.
    pub fn eval_seeds_of(&self, env: EnvKind) -> &[u64] {
        self.eval_seeds_by_env
            .iter()
            .find(|e| e.env == env)
            .map_or(&self.eval_seeds, |e| &e.seeds)
    }

    /// Every preset's jobs, with their setups' episodes overridden by `--episodes`.
    pub fn jobs(&self) -> Vec<Job> {
        let mut all = jobs(&self.presets, &self.seeds, &self.lrs);
        if let Some(e) = self.episodes {
            for j in &mut all {
                j.setup.episodes = e;
            }
        }
        all
    }

    /// The distinct agents to train, numbered.
    pub fn training_jobs(&self) -> Vec<Job> {
        training_jobs(&self.jobs())
    }

    /// The evaluation stage's distinct agents, numbered: every setup of the presets × the
    /// evaluation seeds at the rate `chosen` gives its setup (or the setup it is tuned by).
    pub fn eval_jobs(&self, chosen: &[ChosenRate]) -> Result<Vec<Job>, String> {
        let mut all = Vec::new();
        for &p in &self.presets {
            for mut s in setups(p) {
                if let Some(e) = self.episodes {
                    s.episodes = e;
                }
                let by = s.tuned_by.clone().unwrap_or_else(|| s.label.clone());
                let lr = chosen
                    .iter()
                    .find(|c| c.preset == p && c.label == by)
                    .map(|c| c.lr)
                    .ok_or_else(|| format!("no chosen rate for {} {by}", p.name()))?;
                for &seed in self.eval_seeds_of(s.env) {
                    all.push(Job {
                        index: all.len(),
                        setup: s.clone(),
                        lr,
                        seed,
                    });
                }
            }
        }
        Ok(training_jobs(&all))
    }
}

/// A configuration's learning rate, chosen on the tuning seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChosenRate {
    /// Preset.
    pub preset: Preset,
    /// Label.
    pub label: String,
    /// The rate.
    pub lr: f64,
}

/// One population of an experiment directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PopulationEntry {
    /// Its run directory, relative to the experiment directory.
    pub dir: String,
    /// Its agents' training-job indices, in population order.
    pub jobs: Vec<usize>,
}

/// `jobs.json` (tuning stage) and `jobs-eval.json` (evaluation stage): what one experiment
/// directory (one shard, or the whole plan) trains in a stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The plan.
    pub plan: Plan,
    /// The stage.
    #[serde(default = "tune_stage")]
    pub stage: Stage,
    /// The evaluation stage's rates, chosen on every shard's tuning agents.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub chosen: Vec<ChosenRate>,
    /// The shard, if any.
    pub shard: Option<Shard>,
    /// Number of training jobs in the whole plan.
    pub total_jobs: usize,
    /// This directory's training jobs.
    pub jobs: Vec<Job>,
    /// Its populations.
    pub populations: Vec<PopulationEntry>,
}

fn tune_stage() -> Stage {
    Stage::Tune
}

impl Manifest {
    /// What a manifest read from `stage`'s file must be to be this program's: of that stage,
    /// of this exptd's version, a shard `I/N` with 1 ≤ I ≤ N, at least one job, every job of
    /// the plan's range and every population's job among the directory's, each population's
    /// directory a plain name inside the experiment (no `/`, no `..`). `Err` says which.
    pub fn check(&self, stage: Stage) -> Result<(), String> {
        if self.stage != stage {
            return Err(format!(
                "records the {:?} stage; {} is the {stage:?} stage's manifest",
                self.stage,
                stage.manifest()
            ));
        }
        crate::config::check_version(&self.plan.exptd_version).map_err(|e| format!("plan: {e}"))?;
        if let Some(s) = &self.shard
            && (s.count == 0 || s.index == 0 || s.index > s.count)
        {
            return Err(format!("shard {}/{} does not exist", s.index, s.count));
        }
        if self.jobs.is_empty() && self.total_jobs > 0 {
            return Err(format!("holds none of the plan's {} jobs", self.total_jobs));
        }
        if let Some(j) = self.jobs.iter().find(|j| j.index >= self.total_jobs) {
            return Err(format!(
                "job {} is beyond the plan's {} jobs",
                j.index, self.total_jobs
            ));
        }
        let mut seen = std::collections::HashSet::new();
        for p in &self.populations {
            if !is_plain_name(&p.dir) {
                return Err(format!(
                    "population directory {:?} is not a name inside the experiment",
                    p.dir
                ));
            }
            if p.jobs.is_empty() {
                return Err(format!("population {} holds no jobs", p.dir));
            }
            for &j in &p.jobs {
                if !self.jobs.iter().any(|x| x.index == j) || !seen.insert(j) {
                    return Err(format!(
                        "population {} names job {j}, which is not one of this directory's \
                         (or is named twice)",
                        p.dir
                    ));
                }
            }
        }
        if seen.len() != self.jobs.len() {
            return Err(format!(
                "its populations hold {} of its {} jobs",
                seen.len(),
                self.jobs.len()
            ));
        }
        Ok(())
    }
}

/// A single path component that stays where it is put: not empty, not `.` or `..`, no
/// separator.
pub fn is_plain_name(name: &str) -> bool {
    !name.is_empty() && name != "." && name != ".." && !name.contains(['/', '\\', '\0'])
}

impl Stage {
    /// The manifest's file name.
    pub fn manifest(self) -> &'static str {
        match self {
            Stage::Tune => "jobs.json",
            Stage::Eval => "jobs-eval.json",
        }
    }
}

/// A short name for a population (its directory): `pop-<first job>-<env>`, followed, when
/// all its agents share one training setup, by that setup: `cartpole-default`,
/// `acrobot-authors`, `cartpole-default-scale0.001`, with `-eNNNN` when the episodes differ
/// from 2000.
pub fn population_name(jobs: &[Job]) -> String {
    let first = &jobs[0];
    let s = &first.setup;
    let env = match s.env {
        EnvKind::Cartpole => "cartpole",
        EnvKind::Acrobot => "acrobot",
    };
    let one_setup = jobs.iter().all(|j| {
        let t = &j.setup;
        t.variant == s.variant
            && t.reward_scale == s.reward_scale
            && t.episodes == s.episodes
            && t.terminal_value == s.terminal_value
    });
    if !one_setup {
        return format!("pop-{:05}-{env}", first.index);
    }
    let authors = Variant::authors();
    let variant = if s.variant == Variant::default() {
        "default".to_string()
    } else if s.variant == authors {
        "authors".to_string()
    } else {
        let v = &s.variant;
        let mut parts = Vec::new();
        if v.terminal != Variant::default().terminal {
            parts.push("terminal");
        }
        if v.sign != Variant::default().sign {
            parts.push("sign");
        }
        if v.discount_weighting {
            parts.push("discount");
        }
        if v.critic_space != Variant::default().critic_space {
            parts.push("linear");
        }
        if v.stop_rule != Variant::default().stop_rule {
            parts.push("stop");
        }
        parts.join("+")
    };
    let mut name = format!("pop-{:05}-{env}-{variant}", first.index);
    if s.reward_scale != 1.0 {
        name.push_str(&format!("-scale{}", s.reward_scale));
    }
    if s.terminal_value != 0.0 {
        name.push_str(&format!("-terminal{}", s.terminal_value));
    }
    if s.episodes != 2000 {
        name.push_str(&format!("-e{}", s.episodes));
    }
    name
}

/// `--eval-seeds`: how many evaluation seeds each environment's configurations are trained
/// on, as `N` (every environment) and `ENV=N` overrides, comma-separated (`30,cartpole=120`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EvalSeeds {
    /// Every environment's count, where not overridden.
    pub all: u64,
    /// Per-environment counts.
    pub per_env: Vec<(EnvKind, u64)>,
}

impl EvalSeeds {
    /// The protocol's: 30 for every environment, 120 for Cart-Pole
    /// ([`crate::config::paper::EVAL_SEEDS_CARTPOLE`] says why).
    pub fn paper() -> Self {
        EvalSeeds {
            all: crate::config::paper::EVAL_SEEDS,
            per_env: vec![(EnvKind::Cartpole, crate::config::paper::EVAL_SEEDS_CARTPOLE)],
        }
    }

    /// The count for `env`.
    pub fn of(&self, env: EnvKind) -> u64 {
        self.per_env
            .iter()
            .find(|(e, _)| *e == env)
            .map_or(self.all, |&(_, n)| n)
    }
}

impl std::str::FromStr for EvalSeeds {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = |why: &str| format!("--eval-seeds '{s}': {why} (e.g. 30 or 30,cartpole=120)");
        let count = |n: &str| -> Result<u64, String> {
            match n.trim().parse::<u64>() {
                Ok(0) => Err(bad("a count must be at least 1")),
                Ok(n) => Ok(n),
                Err(_) => Err(bad(&format!("'{}' is not a count", n.trim()))),
            }
        };
        let mut all = None;
        let mut per_env: Vec<(EnvKind, u64)> = Vec::new();
        for item in s.split(',') {
            match item.split_once('=') {
                None if all.is_some() => return Err(bad("two counts for every environment")),
                None => all = Some(count(item)?),
                Some((env, n)) => {
                    let env = match env.trim() {
                        "cartpole" => EnvKind::Cartpole,
                        "acrobot" => EnvKind::Acrobot,
                        other => {
                            return Err(bad(&format!(
                                "unknown environment '{other}' (cartpole or acrobot)"
                            )));
                        }
                    };
                    if per_env.iter().any(|(e, _)| *e == env) {
                        return Err(bad(&format!("{} given twice", env.name())));
                    }
                    per_env.push((env, count(n)?));
                }
            }
        }
        Ok(EvalSeeds {
            all: all.unwrap_or(crate::config::paper::EVAL_SEEDS),
            per_env,
        })
    }
}

impl std::fmt::Display for EvalSeeds {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.all)?;
        for (env, n) in &self.per_env {
            write!(f, ",{}={n}", env.name())?;
        }
        Ok(())
    }
}

/// One environment's evaluation seeds where they differ from the plan's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSeeds {
    /// The environment.
    pub env: EnvKind,
    /// Its evaluation seeds.
    pub seeds: Vec<u64>,
}

/// `--shard I/N`: shard I (1-based) of N.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1-based index.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard: expected I/N with 1 <= I <= N, got '{s}'");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// The jobs of this shard: every job whose index ≡ I−1 (mod N).
    pub fn select(&self, jobs: &[Job]) -> Vec<Job> {
        jobs.iter()
            .filter(|j| j.index % self.count == self.index - 1)
            .cloned()
            .collect()
    }
}

/// How many populations an environment's agents are dealt into (alternately, in job order),
/// or a multiple of it where [`max_population`] needs more, so that two workers (`experiment
/// --workers 2`, this machine's two vCPUs) each train the same share of every environment: the
/// evaluation stage's 930 Acrobot agents as three populations of 310 had left one worker
/// training the third while the other finished Cart-Pole and then idled (55–68 s). A fixed
/// number, not the worker count: the populations, and so a run directory's layout, do not
/// depend on the machine.
pub const POPULATIONS_PER_ENV: usize = 2;

/// The most agents a population of `env` holds: the size past which a population step costs
/// more per agent, measured by `cargo bench -p exptd --bench update -- psweep` (flex, this
/// project's 2-vCPU Xeon; `docs/performance.md`). Cart-Pole's h = 16 agents keep getting
/// cheaper up to the largest size measured (1.37 M agent-updates/s at P = 850 against 0.70 M at
/// 100: the per-step overhead is shared); Acrobot's h = 64 agents are cheapest at P = 200–350
/// (345 k/s at 350, 263 k/s at 850: the population's parameters and optimizer state, 74 kB an
/// agent, leave the L2 cache).
pub fn max_population(env: EnvKind) -> usize {
    match env {
        EnvKind::Cartpole => 1000,
        EnvKind::Acrobot => 350,
    }
}

/// Jobs grouped into populations: per environment and learner (one network architecture),
/// [`POPULATIONS_PER_ENV`] populations, or the next multiple of it where that many would
/// exceed [`max_population`]; variant, reward scale, episodes, β, learning rate and seed vary within
/// them (each agent carries its own). Every population step costs a fixed overhead besides
/// its per-agent work, and a population runs as long as its slowest agent, so few large
/// populations beat many small ones until a population's state leaves the cache. Jobs are
/// dealt alternately, in job order; groups keep the order of their first job. Agents are
/// independent, so the grouping changes no agent's bits.
pub fn populations(jobs: &[Job]) -> Vec<Vec<Job>> {
    architectures(jobs)
        .into_iter()
        .flat_map(|g| {
            let cap = max_population(g[0].setup.env);
            let parts = g
                .len()
                .div_ceil(cap)
                .next_multiple_of(POPULATIONS_PER_ENV)
                .clamp(1, g.len());
            (0..parts)
                .map(|i| g.iter().skip(i).step_by(parts).cloned().collect::<Vec<_>>())
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Jobs grouped by environment and learner, in the order of their first job.
fn architectures(jobs: &[Job]) -> Vec<Vec<Job>> {
    let mut groups: Vec<Vec<Job>> = Vec::new();
    for j in jobs {
        let s = &j.setup;
        let same = |g: &Vec<Job>| {
            let t = &g[0].setup;
            t.env == s.env && t.algo == s.algo
        };
        match groups.iter_mut().find(|g| same(g)) {
            Some(g) => g.push(j.clone()),
            None => groups.push(vec![j.clone()]),
        }
    }
    groups
}

#[cfg(test)]
mod tests {
    use super::*;

    const LRS: [f64; 5] = [1e-4, 3e-4, 5e-4, 7e-4, 1e-3];

    #[test]
    fn preset_sizes() {
        let seeds: Vec<u64> = (0..10).collect();
        assert_eq!(jobs(&[Preset::Fig1], &seeds, &LRS).len(), 3 * 5 * 10);
        assert_eq!(jobs(&[Preset::Fig2], &seeds, &LRS).len(), 5 * 10);
        assert_eq!(jobs(&[Preset::Fig3], &seeds, &LRS).len(), 7 * 5 * 10);
        assert_eq!(jobs(&[Preset::Fig4], &seeds, &LRS).len(), 7 * 5 * 10);
        // Per environment: `default` and `authors` at all 7 β, `linear` at the 6 non-zero
        // ones, 4 single departures at the paper's 2 β, a scale control per |β| (3); plus
        // 2 failure penalties (Cart-Pole).
        let ablation = setups(Preset::Ablation);
        assert_eq!(ablation.len(), 2 * (7 + 6 + 7 + 4 * 2 + 3) + 2);
        let mut labels: Vec<String> = ablation.iter().map(|s| s.label.clone()).collect();
        labels.sort();
        labels.dedup();
        assert_eq!(labels.len(), 64, "labels are unique");
        // `authors` β = 0 is the published code's neutral learner, with its stopping rule.
        let authors0 = ablation
            .iter()
            .find(|s| s.label == "cartpole-authors-b0")
            .unwrap();
        assert_eq!(authors0.variant, Variant::authors());
        assert_eq!(authors0.beta, 0.0);
        let penalty = ablation
            .iter()
            .find(|s| s.label == "cartpole-penalty1000")
            .unwrap();
        assert_eq!((penalty.beta, penalty.terminal_value), (0.0, -1000.0));
    }

    #[test]
    fn overlapping_presets_train_each_agent_once() {
        let all = jobs(&Preset::ALL, &[0], &[7e-4]);
        let unique = training_jobs(&all);
        // Fig. 1 ⊂ Fig. 3; the ablation's 14 default-mathematics rows are Figs 3 and 4; Fig.
        // 2's 2,000-episode setup is not tuned (it takes the 5,000-episode rate).
        assert_eq!(unique.len(), 7 + 1 + 7 + (64 - 14));
        assert!(unique.iter().enumerate().all(|(i, j)| j.index == i));
        let keys: std::collections::HashSet<String> = unique.iter().map(Job::agent_key).collect();
        assert_eq!(keys.len(), unique.len());
        assert!(all.iter().all(|j| keys.contains(&j.agent_key())));
        // Fig. 2 (5000 episodes) is not Fig. 1's neutral agent.
        let fig2 = &jobs(&[Preset::Fig2], &[0], &[7e-4])[0];
        let fig1 = &jobs(&[Preset::Fig1], &[0], &[7e-4])[0];
        assert_ne!(fig2.agent_key(), fig1.agent_key());
    }

    #[test]
    fn evaluation_jobs_take_the_chosen_rates_on_disjoint_seeds() {
        let plan = Plan {
            presets: vec![Preset::Fig1, Preset::Fig2],
            seeds: (0..3).collect(),
            eval_seeds: (3..5).collect(),
            eval_seeds_by_env: Vec::new(),
            lrs: LRS.to_vec(),
            episodes: None,
            eval_episodes: 10,
            backend: BackendKind::Flex,
            exptd_version: "0.1.0".into(),
        };
        let chosen: Vec<ChosenRate> = [
            (Preset::Fig1, "b0", 1e-4),
            (Preset::Fig1, "b0.001", 3e-4),
            (Preset::Fig1, "b-0.001", 5e-4),
            (Preset::Fig2, "b0", 1e-3),
        ]
        .iter()
        .map(|&(preset, label, lr)| ChosenRate {
            preset,
            label: label.into(),
            lr,
        })
        .collect();
        let jobs = plan.eval_jobs(&chosen).unwrap();
        // 3 + 2 setups × 2 seeds, none shared (Fig. 2's 2,000-episode agents train at Fig.
        // 2's rate, not Fig. 1's neutral rate)
        assert_eq!(jobs.len(), 5 * 2);
        assert!(jobs.iter().all(|j| j.seed >= 3));
        let at2000: Vec<&Job> = jobs
            .iter()
            .filter(|j| j.setup.label == "b0-at2000")
            .collect();
        assert!(
            at2000
                .iter()
                .all(|j| j.lr == 1e-3 && j.setup.episodes == 2000)
        );
        assert!(jobs.iter().any(|j| j.setup.label == "b0-at2000"));
        // Had Fig. 2's rate been Fig. 1's, its 2,000-episode agents would be Fig. 1's.
        let mut same = chosen.clone();
        same[3].lr = 1e-4;
        assert_eq!(plan.eval_jobs(&same).unwrap().len(), 4 * 2);
        // A missing rate is an error, not a guess.
        assert!(plan.eval_jobs(&chosen[..3]).is_err());
        // Per-environment seeds: Fig. 4's Acrobot configurations on their own seeds, Cart-Pole's
        // on the plan's.
        let mut both = plan.clone();
        both.presets.push(Preset::Fig4);
        both.eval_seeds_by_env = vec![EnvSeeds {
            env: EnvKind::Acrobot,
            seeds: (3..8).collect(),
        }];
        let fig4 = setups(Preset::Fig4);
        let mut rates = chosen.clone();
        rates.extend(fig4.iter().map(|s| ChosenRate {
            preset: Preset::Fig4,
            label: s.label.clone(),
            lr: 7e-4,
        }));
        let jobs = both.eval_jobs(&rates).unwrap();
        assert_eq!(jobs.len(), 5 * 2 + fig4.len() * 5);
        for j in &jobs {
            let seeds = both.eval_seeds_of(j.setup.env);
            assert!(seeds.contains(&j.seed), "{j:?}");
        }
        assert_eq!(both.eval_seeds_of(EnvKind::Cartpole), &[3, 4]);
    }

    #[test]
    fn eval_seeds_parse_per_environment() {
        let p = |s: &str| s.parse::<EvalSeeds>();
        let e = p("30,cartpole=120").unwrap();
        assert_eq!((e.of(EnvKind::Cartpole), e.of(EnvKind::Acrobot)), (120, 30));
        assert_eq!(e.to_string(), "30,cartpole=120");
        assert_eq!(p(&e.to_string()).unwrap(), e);
        let e = p("acrobot=5").unwrap();
        assert_eq!((e.of(EnvKind::Cartpole), e.of(EnvKind::Acrobot)), (30, 5));
        assert_eq!(p("7").unwrap().per_env, vec![]);
        for bad in [
            "0",
            "cartpole=0",
            "x",
            "30,40",
            "pong=3",
            "cartpole=3,cartpole=4",
            "",
        ] {
            let err = p(bad).unwrap_err();
            assert!(err.starts_with(&format!("--eval-seeds '{bad}'")), "{err}");
        }
    }

    #[test]
    fn shards_partition_the_job_list() {
        let all = jobs(&Preset::ALL, &[0, 1], &[3e-4, 7e-4]);
        let mut seen = Vec::new();
        for i in 1..=3 {
            let shard: Shard = format!("{i}/3").parse().unwrap();
            seen.extend(shard.select(&all).into_iter().map(|j| j.index));
        }
        seen.sort();
        assert_eq!(seen, (0..all.len()).collect::<Vec<_>>());
        assert!("0/3".parse::<Shard>().is_err());
        assert!("4/3".parse::<Shard>().is_err());
        assert!("a/3".parse::<Shard>().is_err());
    }

    #[test]
    fn populations_group_by_architecture() {
        let all = jobs(
            &[Preset::Fig1, Preset::Fig2, Preset::Fig4],
            &[0, 1],
            &[7e-4],
        );
        let groups = populations(&all);
        // Cart-Pole (Fig. 1's 2000 episodes and Fig. 2's 5000 together), Acrobot (Fig. 4),
        // each dealt into two populations alternately
        assert_eq!(groups.len(), 4);
        assert_eq!(groups[0].len() + groups[1].len(), 3 * 2 + 2);
        assert_eq!(groups[1][0].index, 1);
        assert_eq!(groups[2].len() + groups[3].len(), 7 * 2);
        assert_eq!(population_name(&groups[0]), "pop-00000-cartpole");
        // One setup keeps its setup in the name.
        let acrobot = format!("pop-{:05}-acrobot-default", groups[2][0].index);
        assert_eq!(population_name(&groups[2]), acrobot);
        assert_eq!(
            population_name(&groups[0][..2]),
            "pop-00000-cartpole-default"
        );
        let ablation = populations(&jobs(&[Preset::Ablation], &[0], &[7e-4]));
        // every variant and the controls of an environment in two populations
        assert_eq!(ablation.len(), 4);
        assert_eq!(ablation.iter().map(Vec::len).sum::<usize>(), 64);
        assert!(
            ablation
                .iter()
                .all(|g| g.iter().all(|j| j.setup.env == g[0].setup.env))
        );
    }

    #[test]
    fn populations_are_split_at_the_cache_size() {
        // the tuning stage of Fig. 4: 7 configurations × 5 rates × 10 seeds = 350 Acrobot jobs,
        // and with 30 seeds 1,050: more than three populations of 350, so four (an even
        // number, for two workers)
        let seeds: Vec<u64> = (0..10).collect();
        let groups = populations(&jobs(&[Preset::Fig4], &seeds, &LRS));
        assert_eq!(groups.iter().map(Vec::len).collect::<Vec<_>>(), [175, 175]);
        let seeds: Vec<u64> = (0..30).collect();
        let groups = populations(&jobs(&[Preset::Fig4], &seeds, &LRS));
        assert_eq!(
            groups.iter().map(Vec::len).collect::<Vec<_>>(),
            [263, 263, 262, 262]
        );
        // dealt alternately: every fourth job
        assert!(groups[1].iter().all(|j| j.index % 4 == 1));
        // one agent: one population
        let one = &jobs(&[Preset::Fig4], &seeds, &LRS)[..1];
        assert_eq!(populations(one).len(), 1);
        // Cart-Pole keeps two populations up to 2 × 1000 agents
        let groups = populations(&jobs(&[Preset::Fig3], &seeds, &LRS));
        assert_eq!(groups.len(), 2);
    }
}
