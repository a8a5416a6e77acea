//! # rs-train — the exptd command line's library half
//!
//! `rs-train` trains the paper's learners with its settings (`train`, the default command),
//! evaluates checkpoints (`eval`, with changed physics via `--set` and sweeps via
//! `--perturb`), continues runs bit-identically (`resume`) and describes checkpoints
//! (`info`), runs the paper's experiments as presets and shards (`experiment`) and reports on
//! them with tables, claims and plots (`report`). The binary in `src/main.rs` parses flags into these modules' calls.

pub mod args;
pub mod checkpoint;
pub mod checkpoint_eval;
pub mod commands;
pub mod config;
pub mod error;
pub mod experiment;
pub mod fault;
pub mod files;
pub mod limits;
pub mod lock;
pub mod logger;
pub mod output;
pub mod report;
pub mod run_dir;
pub mod run_files;
pub mod shell;
pub mod signals;
pub mod stats;

pub use config::{Algo, BackendKind, RunConfig};
pub use error::CliError;
