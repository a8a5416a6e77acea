//! # rs-report — exptd's run and experiment files, read and judged, without Burn
//!
//! Everything that reads what a run or an experiment wrote and judges it: the run's
//! configuration ([`config`], `config.json`) and files ([`run_files`]: metrics, summaries,
//! evaluations, perturbation and truth results), the experiment's plan ([`experiment`]:
//! presets, jobs, shards, manifests, the merge of shards and the choice of learning rates),
//! the statistics ([`stats`]), and the report ([`report`]: registered claims and their
//! verdicts, markdown, plots, the published-code comparison). The guarded reader of every file
//! ([`files`]), the command line's error type ([`error`]), its printing ([`output`]) and
//! signals ([`signals`], [`fault`]) are here too, because the report uses them.
//!
//! It depends on rs-envs and rs-settings, never on Burn or rs-agent: Cargo enforces that the
//! report knows nothing of the learners. rs-train (the command line and the experiment engine)
//! depends on it and re-exports its modules at the paths they always had (`rs_train::report`,
//! `rs_train::stats`, …).

pub mod config;
pub mod error;
pub mod experiment;
pub mod fault;
pub mod files;
pub mod limits;
pub mod output;
pub mod report;
pub mod run_files;
pub mod signals;
pub mod stats;

pub use config::{Algo, BackendKind, RunConfig};
pub use error::CliError;
