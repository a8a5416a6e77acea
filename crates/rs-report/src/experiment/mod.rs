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
mod populations;
pub mod rates;
mod seeds;
pub use populations::{POPULATIONS_PER_ENV, max_population, population_name, populations};
pub use seeds::{EnvSeeds, EvalSeeds, Shard};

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

#[cfg(test)]
mod tests;
