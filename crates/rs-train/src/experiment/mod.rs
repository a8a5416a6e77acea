//! The paper's experiments: their plan (presets, jobs, shards, manifests, the merge of shards,
//! the choice of learning rates: rs-report's `experiment`, re-exported here) and the engine
//! that trains them ([`stages`]: worker processes, population stages, the perturbation tests;
//! [`truth`]: the exact-optimum preset).

pub use rs_report::experiment::*;

use crate::config::BackendKind;
use std::path::PathBuf;

/// What the engine is asked to do, resolved from the command line in one place
/// (`commands::experiment`), as the report's `ReportOptions` is: the engine never reads the
/// clap struct.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentOptions {
    /// The experiment directory (`--out`).
    pub out: PathBuf,
    /// This directory's shard of the plan (`--shard I/N`), or the whole plan.
    pub shard: Option<Shard>,
    /// The backend every population trains on.
    pub backend: BackendKind,
    /// `--episodes`: every preset's training episodes overridden (quick trials).
    pub episodes: Option<u64>,
    /// Test episodes per agent after training.
    pub eval_episodes: usize,
    /// Test episodes per agent and perturbed value in the evaluation stage's perturbation tests.
    pub perturb_episodes: usize,
    /// Populations trained at once (`None`: the machine's CPUs), each in a worker process of
    /// its own when more than one.
    pub workers: Option<usize>,
    /// No progress output.
    pub quiet: bool,
}

pub mod stages;
pub mod truth;
