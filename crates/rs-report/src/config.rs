//! The whole resolved configuration of a run, saved as `config.json` beside its checkpoints and
//! reloaded from there by `eval`, `resume` and `info`.

use crate::error::CliError;
use crate::limits;
use rs_envs::{EnvKind, EnvSpec, short_number};
use rs_settings::{AgentSpec, CriticLoss, Variant};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Which learner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// TD actor-critic: exponential (eq. 19) for β ≠ 0, neutral (eq. 9) for β = 0.
    Ac,
    /// Risk-sensitive REINFORCE (eq. 14).
    Reinforce,
}

/// Which Burn backend, by name (the features compile in; rs-agent's `backends` owns the list).
pub use rs_settings::BackendKind;

#[cfg(not(any(feature = "ndarray", feature = "flex", feature = "wgpu")))]
compile_error!("rs-report needs a backend's name: enable the feature ndarray, flex or wgpu");

/// Everything that defines a run. A key it does not know is refused (a misspelt field would
/// otherwise be ignored and its default trained).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Version of exptd that wrote it.
    pub exptd_version: String,
    /// The environment with all its constants.
    pub env: EnvSpec,
    /// The learner.
    pub algo: Algo,
    /// The population: one agent per (seed, β, learning rate).
    pub agents: Vec<AgentSpec>,
    /// Hidden layer sizes of actor and critic.
    pub hidden: Vec<usize>,
    /// Discount factor.
    pub gamma: f64,
    /// Training episodes per agent (an agent's own `episodes` overrides it).
    pub episodes: u64,
    /// Reward scale applied before learning (an agent's own overrides it).
    pub reward_scale: f64,
    /// Exponential critic loss form.
    pub critic_loss: CriticLoss,
    /// Departures from the mathematics (the `authors` variant and its single switches; an
    /// agent's own overrides it).
    pub variant: Variant,
    /// REINFORCE baseline.
    pub baseline: bool,
    /// Backend the run trains on.
    pub backend: BackendKind,
    /// Checkpoint every this many episodes (of the slowest agent); 0 = only at the end.
    pub checkpoint_every: u64,
    /// Test episodes after training.
    pub eval_episodes: usize,
    /// Seed of the test episodes.
    pub eval_seed: u64,
    /// Keep the newest this many checkpoints (0: keep all); `resume --keep-checkpoints`
    /// changes it. Absent in the first runs' configs, which kept all.
    #[serde(default = "default_keep")]
    pub keep_checkpoints: usize,
    /// Also keep every checkpoint whose episode count is a multiple of this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub keep_every: Option<u64>,
    /// V(terminal) of the neutral learner (β = 0; an agent's own overrides it): 0 in the
    /// mathematics, a negative constant for the failure-penalty control.
    #[serde(default)]
    pub terminal_value: f64,
    /// Test the final policies after training (false for an experiment's tuning agents,
    /// whose rate rule reads training returns only).
    #[serde(default = "yes")]
    pub final_test: bool,
}

fn yes() -> bool {
    true
}

/// How a validation message names a value: by its command-line flag, or by its field in a
/// file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Names {
    /// `--gamma`.
    Flags,
    /// `field gamma`.
    File,
}

impl Names {
    fn name(self, flag: &str, field: &str) -> String {
        match self {
            Names::Flags => flag.to_string(),
            Names::File => format!("field {field}"),
        }
    }
}

/// The most bytes a `config.json` may hold (a population of the most agents allowed, each
/// with every override, is far below it).
pub const CONFIG_LIMIT: u64 = 1 << 28;

/// The default of `--keep-checkpoints`: the newest three checkpoints of a run.
pub const DEFAULT_KEEP_CHECKPOINTS: usize = 3;

/// The paper's settings (§IV) and this program's defaults: the one place every default of a
/// run is written. The command line's defaults and the experiment presets both come from here
/// (through [`RunConfig::paper`]).
pub mod paper {
    use rs_envs::EnvKind;

    /// Discount factor γ.
    pub const GAMMA: f64 = 0.99;
    /// Training episodes per agent.
    pub const EPISODES: u64 = 2000;
    /// Episode time limit in steps.
    pub const MAX_STEPS: u32 = 200;
    /// Learning rate of actor and critic.
    pub const LR: f64 = 7e-4;
    /// Test episodes per agent after training.
    pub const EVAL_EPISODES: usize = 1000;
    /// Seed of the test episodes.
    pub const EVAL_SEED: u64 = 12_345;
    /// A checkpoint every this many episodes.
    pub const CHECKPOINT_EVERY: u64 = 500;
    /// The learning-rate grid of the experiments (each configuration's rate is chosen on it):
    /// the paper's range 1e-4 … 1e-3, one step below and one above it. On 1e-4 … 1e-3 alone,
    /// 34 of 82 configurations chose an edge, their best possibly beyond it. The step above
    /// stops at 2e-3: at 3e-3 an Acrobot agent's loss diverges (β = −0.05, seed 3), and each
    /// diverged tuning agent costs its population a second training.
    pub const LR_GRID: [f64; 7] = [5e-5, 1e-4, 3e-4, 5e-4, 7e-4, 1e-3, 2e-3];
    /// Tuning seeds per configuration in the experiments.
    pub const SEEDS: u64 = 10;
    /// Evaluation seeds per configuration in the experiments (Acrobot's).
    pub const EVAL_SEEDS: u64 = 30;
    /// Evaluation seeds per Cart-Pole configuration: the paired standard deviation of the
    /// training mean between Cart-Pole learners is about 36–43, so a minimum detectable effect
    /// of 10 (80% power, one-sided 5%) needs 80–115 seeds; Acrobot's learning-speed claims
    /// resolve 10 at 30 seeds except β = +0.1's (sd about 35), which stays underpowered.
    pub const EVAL_SEEDS_CARTPOLE: u64 = 120;

    /// The hidden layer of actor and critic: 16 units for Cart-Pole, 64 for Acrobot.
    pub fn hidden(env: EnvKind) -> Vec<usize> {
        match env {
            EnvKind::Cartpole => vec![16],
            EnvKind::Acrobot => vec![64],
        }
    }
}

fn default_keep() -> usize {
    0
}

/// Refuse a run or checkpoint written by an exptd of another minor version (its files may
/// mean something else); `0.1.x` are all read by this build.
pub fn check_version(version: &str) -> Result<(), String> {
    let ours = env!("CARGO_PKG_VERSION");
    let minor = |v: &str| -> Option<(u64, u64)> {
        let mut it = v.split('.');
        Some((it.next()?.parse().ok()?, it.next()?.parse().ok()?))
    };
    match (minor(version), minor(ours)) {
        (Some(a), Some(b)) if a == b => Ok(()),
        _ => Err(format!(
            "written by exptd {version:?}; this rs-train is exptd {ours} and reads {}.{}.x",
            minor(ours).map_or(0, |m| m.0),
            minor(ours).map_or(0, |m| m.1)
        )),
    }
}

impl RunConfig {
    /// The paper's run of `agents` on `env` (every setting from [`paper`]), on ndarray.
    pub fn paper(env: EnvKind, agents: Vec<AgentSpec>) -> Self {
        RunConfig {
            exptd_version: env!("CARGO_PKG_VERSION").to_string(),
            env: EnvSpec::paper(env),
            algo: Algo::Ac,
            agents,
            hidden: paper::hidden(env),
            gamma: paper::GAMMA,
            episodes: paper::EPISODES,
            reward_scale: 1.0,
            critic_loss: CriticLoss::Paper,
            variant: Variant::default(),
            baseline: false,
            backend: BackendKind::cpu_default(),
            checkpoint_every: paper::CHECKPOINT_EVERY,
            eval_episodes: paper::EVAL_EPISODES,
            eval_seed: paper::EVAL_SEED,
            keep_checkpoints: DEFAULT_KEEP_CHECKPOINTS,
            keep_every: None,
            terminal_value: 0.0,
            final_test: true,
        }
    }

    /// Check every value; the message names the offending flag.
    pub fn validate(&self) -> Result<(), CliError> {
        self.check(Names::Flags).map_err(CliError::Usage)
    }

    /// Check every value, naming the offending flag or, for a value read from a file, its
    /// field: the same checks and limits either way, before anything is allocated.
    pub fn check(&self, names: Names) -> Result<(), String> {
        self.check_run(names)?;
        self.check_agents(names)?;
        self.check_options(names)?;
        self.check_sizes(names)
    }

    /// The run's own settings: episodes, γ, layers, reward scale, terminal values, physics.
    fn check_run(&self, names: Names) -> Result<(), String> {
        let n = |flag: &str, field: &str| names.name(flag, field);
        if self.episodes == 0 {
            return Err(format!(
                "{} must be at least 1",
                n("--episodes", "episodes")
            ));
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(format!(
                "{} must be in (0, 1], got {}",
                n("--gamma", "gamma"),
                short_number(self.gamma)
            ));
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(format!(
                "{} sizes must be positive, got {:?}",
                n("--hidden", "hidden"),
                self.hidden
            ));
        }
        if !(self.reward_scale.is_finite() && self.reward_scale != 0.0) {
            return Err(format!(
                "{} must be finite and non-zero, got {}",
                n("--reward-scale", "reward_scale"),
                short_number(self.reward_scale)
            ));
        }
        for t in std::iter::once(self.terminal_value)
            .chain(self.agents.iter().filter_map(|a| a.terminal_value))
        {
            if !(t.is_finite() && t.abs() <= 1e6) {
                return Err(format!(
                    "{} must be finite and at most 1e6 in size, got {}",
                    n("--terminal-value", "terminal_value"),
                    short_number(t)
                ));
            }
        }
        self.env
            .validate()
            .map_err(|e| format!("{}: {e}", n("--set", "env")))?;
        Ok(())
    }

    /// The agents: at least one, each with a finite β, scale and rates, no two the same.
    fn check_agents(&self, names: Names) -> Result<(), String> {
        let n = |flag: &str, field: &str| names.name(flag, field);
        if self.agents.is_empty() {
            return Err(format!(
                "the population is empty ({})",
                n("no seeds, betas or learning rates", "agents: []")
            ));
        }
        for a in &self.agents {
            if !a.beta.is_finite() {
                return Err(format!(
                    "{} must be finite, got {}",
                    n("--beta", "agents[].beta"),
                    a.beta
                ));
            }
            if a.reward_scale.is_some_and(|s| !(s.is_finite() && s != 0.0)) || a.episodes == Some(0)
            {
                return Err(format!(
                    "agent (seed {}, beta {}): its reward scale must be finite and non-zero and \
                     its episodes at least 1",
                    a.seed, a.beta
                ));
            }
            for (flag, field, lr) in [
                ("--lr-actor (or --lr)", "agents[].lr_actor", a.lr_actor),
                ("--lr-critic (or --lr)", "agents[].lr_critic", a.lr_critic),
            ] {
                if !(lr.is_finite() && lr > 0.0) {
                    return Err(format!(
                        "{} must be positive and finite, got {}",
                        n(flag, field),
                        short_number(lr)
                    ));
                }
            }
        }
        // Identical agents would train identically and count as independent samples.
        let mut seen = std::collections::HashSet::new();
        for a in &self.agents {
            let key = serde_json::to_string(a).unwrap_or_default();
            if !seen.insert(key) {
                return Err(format!(
                    "the agent seed {}, beta {}, lr {} appears more than once ({}): identical \
                     agents are not independent samples",
                    a.seed,
                    a.beta,
                    short_number(a.lr_actor),
                    n("repeated values in --seeds, --beta or --lr", "in agents")
                ));
            }
        }
        Ok(())
    }

    /// Options that apply to one algorithm or must be positive.
    fn check_options(&self, names: Names) -> Result<(), String> {
        let n = |flag: &str, field: &str| names.name(flag, field);
        if self.baseline && self.algo != Algo::Reinforce {
            return Err(format!(
                "{} applies to --algo reinforce only",
                n("--baseline", "baseline: true")
            ));
        }
        if self.eval_episodes == 0 {
            return Err(format!(
                "{} must be at least 1",
                n("--eval-episodes", "eval_episodes")
            ));
        }
        if self.keep_every == Some(0) {
            return Err(format!(
                "{} must be at least 1",
                n("--keep-every", "keep_every")
            ));
        }
        Ok(())
    }

    /// Sizes within [`limits`], checked before anything is allocated.
    fn check_sizes(&self, names: Names) -> Result<(), String> {
        let n = |flag: &str, field: &str| names.name(flag, field);
        let err = |e: CliError| e.to_string();
        limits::check_episodes(&n("--episodes", "episodes"), self.episodes).map_err(err)?;
        for a in &self.agents {
            if let Some(e) = a.episodes {
                limits::check_episodes(&n("an agent's episodes", "agents[].episodes"), e)
                    .map_err(err)?;
            }
        }
        limits::check_population(
            self.agents.len(),
            self.env.observation_size(),
            &self.hidden,
            self.env.num_actions(),
        )
        .map_err(err)?;
        limits::check_eval(
            &n("--eval-episodes", "eval_episodes"),
            self.agents.len(),
            self.eval_episodes,
        )
        .map_err(err)?;
        Ok(())
    }

    /// Each agent's training episodes: its own, else the run's.
    pub fn budgets(&self) -> Vec<u64> {
        self.agents
            .iter()
            .map(|a| a.episodes.unwrap_or(self.episodes))
            .collect()
    }

    /// Agent k's variant: its own, else the run's.
    pub fn variant_of(&self, k: usize) -> Variant {
        self.agents[k].variant.unwrap_or(self.variant)
    }

    /// Agent k's reward scale: its own, else the run's.
    pub fn reward_scale_of(&self, k: usize) -> f64 {
        self.agents[k].reward_scale.unwrap_or(self.reward_scale)
    }

    /// Read `config.json` from a run directory.
    pub fn load(run_dir: &Path) -> Result<Self, CliError> {
        let path = run_dir.join("config.json");
        // never through a link, never blocking on a FIFO
        let text = crate::files::read_input_text(&path, crate::files::Input::Config)?;
        let config: RunConfig = serde_json::from_str(&text).map_err(|e| CliError::BadRun {
            path: path.clone(),
            reason: format!("not a valid config.json: {e}"),
        })?;
        check_version(&config.exptd_version).map_err(|r| CliError::bad_run(path.clone(), r))?;
        config
            .check(Names::File)
            .map_err(|r| CliError::bad_run(path, r))?;
        Ok(config)
    }
}
