//! # rs-train — the exptd command line's library half
//!
//! `rs-train` trains the paper's learners with its settings (`train`, the default command),
//! evaluates checkpoints (`eval`, with changed physics via `--set` and sweeps via
//! `--perturb`), continues runs bit-identically (`resume`) and describes checkpoints
//! (`info`), runs the paper's experiments as presets and shards (`experiment`) and reports on
//! them with tables, claims and plots (`report`). The binary in `src/main.rs` parses flags into
//! these modules' calls.
//!
//! What reads and judges files — the run's configuration, run files, the experiment's plan,
//! statistics, the report — is the crate rs-report, which has no Burn dependency; its modules
//! are re-exported here at the paths they have always had. This crate adds what trains: run
//! directories, checkpoints, the experiment engine, the commands.

pub mod args;
pub mod checkpoint;
pub mod checkpoint_eval;
pub mod commands;
pub mod config;
pub mod experiment;
pub mod lock;
pub mod logger;
pub mod policy;
pub mod progress;
pub mod render;
pub mod run_dir;
pub mod shell;

pub use rs_report::{errln, outln};
pub use rs_report::{error, fault, files, limits, output, report, run_files, signals, stats};

pub use config::{Algo, BackendKind, RunConfig};
pub use error::CliError;
