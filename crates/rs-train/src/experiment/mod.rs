//! The paper's experiments: their plan (presets, jobs, shards, manifests, the merge of shards,
//! the choice of learning rates: rs-report's `experiment`, re-exported here) and the engine
//! that trains them ([`stages`]: worker processes, population stages, the perturbation tests;
//! [`truth`]: the exact-optimum preset).

pub use rs_report::experiment::*;

pub mod stages;
pub mod truth;
