//! Every file of a run directory and of an experiment's population directories, as the typed
//! struct it is written and read as: `summary.json` ([`TrainSummary`]), `metrics.csv`
//! ([`MetricsRow`]), `eval.json` ([`EvalReport`]), a tuning population's `diverged.json`
//! ([`DivergedFile`]), an evaluation population's `perturb.json` ([`PerturbFile`]) and the
//! truth preset's `truth.json` ([`TruthFile`]). The
//! run's `config.json` is [`RunConfig`](crate::config::RunConfig), an experiment's
//! `jobs.json` and `jobs-eval.json` are [`Manifest`](crate::experiment::Manifest), and
//! `report.json` is [`ReportFile`](crate::report::ReportFile).
//!
//! `report` reads an experiment through these alone: it trains, tests and loads nothing.

use crate::error::CliError;
use crate::stats::Summary;
use rs_envs::EnvSpec;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What `summary.json` holds (written and read as this struct).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct TrainSummary {
    /// The run directory.
    pub run_dir: String,
    /// Environment steps, all agents together.
    pub env_steps: u64,
    /// Wall-clock seconds of this invocation's training.
    pub train_seconds: f64,
    /// Wall-clock seconds of the final evaluation.
    pub eval_seconds: f64,
    /// Evaluation of the final policies (none for a run without a final test).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evaluation: Option<EvalReport>,
}

/// One row of `metrics.csv`: one agent's finished training episode (written and read as
/// this struct, through the `csv` crate).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MetricsRow {
    /// Index of the agent in its population.
    pub agent: usize,
    /// Its seed.
    pub seed: u64,
    /// Its β.
    pub beta: f64,
    /// Its actor learning rate.
    pub lr_actor: f64,
    /// Its critic learning rate.
    pub lr_critic: f64,
    /// 0-based episode.
    pub episode: u64,
    /// Undiscounted return (unscaled rewards).
    #[serde(rename = "return")]
    pub episode_return: f64,
    /// Steps.
    pub length: u64,
    /// Mean certainty equivalent (1/β)·u(s) over the episode, reward units.
    pub mean_certainty_equivalent: f64,
    /// Mean critic loss.
    pub critic_loss: f64,
    /// Mean actor loss.
    pub actor_loss: f64,
}

/// One agent's test statistics.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AgentEval {
    /// Index in the population.
    pub agent: usize,
    /// Seed.
    pub seed: u64,
    /// β.
    pub beta: f64,
    /// Actor learning rate.
    pub lr_actor: f64,
    /// Critic learning rate.
    pub lr_critic: f64,
    /// Statistics of its test returns.
    pub summary: Summary,
    /// The test returns, in episode order (for pooled estimators across agents).
    #[serde(default)]
    pub returns: Vec<f64>,
}

/// What `eval.json` holds (written and read as this struct).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EvalReport {
    /// The checkpoint evaluated.
    pub checkpoint: String,
    /// Test episodes per agent.
    pub episodes: usize,
    /// Seed of the test episodes' resets and action streams.
    pub seed: u64,
    /// The environment, with the constants used for testing.
    pub env: EnvSpec,
    /// How the confidence interval is computed.
    pub ci_method: String,
    /// How CVaR and VaR are computed.
    pub risk_method: String,
    /// Per agent.
    pub agents: Vec<AgentEval>,
    /// All agents' returns pooled.
    pub pooled: Summary,
}

/// `diverged.json` in a tuning population's directory: its agents whose loss became
/// non-finite. Each stopped the population, which was then trained again without it (agents
/// are independent, so the others' bits are the same either way); the rate rule does not
/// choose a rate at which a tuning seed diverged.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DivergedFile {
    /// The diverged agents, in the order they diverged.
    pub agents: Vec<DivergedAgent>,
}

/// One diverged tuning agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DivergedAgent {
    /// Its training job's index.
    pub job: usize,
    /// Where it diverged, and the likely cause.
    pub message: String,
}

impl DivergedFile {
    /// The file's name in a population directory.
    pub const NAME: &'static str = "diverged.json";

    /// The population directory's diverged agents (none when it has no such file).
    pub fn read(dir: &Path) -> Result<Self, CliError> {
        let path = dir.join(Self::NAME);
        match crate::files::read_input_if_any(&path, crate::files::Input::Summary)? {
            None => Ok(Self::default()),
            Some(bytes) => serde_json::from_slice(&bytes)
                .map_err(|e| CliError::bad_run(&path, format!("not a diverged.json: {e}"))),
        }
    }

    /// Whether job `index` diverged.
    pub fn holds(&self, index: usize) -> bool {
        self.agents.iter().any(|a| a.job == index)
    }
}

/// `perturb.json` in an evaluation population's directory: its agents of Figs 1 and 4 tested
/// under every perturbed physical constant (written by the evaluation stage, read by
/// `report`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PerturbFile {
    /// Test episodes per agent and perturbation.
    pub episodes: usize,
    /// One entry per agent, perturbation and value, in the order they were tested.
    pub tests: Vec<PerturbTest>,
}

/// One agent tested under one perturbed constant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PerturbTest {
    /// The agent's index in its population.
    pub agent: usize,
    /// What is changed: `length` (consistent: `polemass_length` follows), `length-only` (the
    /// authors' way: `polemass_length` stays 0.05) or `link_length_1`.
    pub kind: String,
    /// The constant's value.
    pub value: f64,
    /// Mean test return.
    pub mean: f64,
    /// CVaR10 of the test returns.
    pub cvar10: f64,
}

impl PerturbFile {
    /// The file's name in a population directory.
    pub const NAME: &'static str = "perturb.json";

    /// The population directory's perturbation tests (`None` when it has none, or a file that
    /// is not one: the evaluation stage then tests it again).
    pub fn read(dir: &Path) -> Option<Self> {
        let bytes =
            crate::files::read_input(&dir.join(Self::NAME), crate::files::Input::Summary).ok()?;
        serde_json::from_slice(&bytes).ok()
    }

    /// Written into `dir` atomically.
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        crate::files::write_atomic(&dir.join(Self::NAME), &serde_json::to_vec_pretty(self)?)
    }
}

mod truth;
pub use truth::{
    TruthAgent, TruthCase, TruthCell, TruthFile, TruthLearner, TruthSwitches, TruthTrack,
};
