//! The umbrella crate's integration tests, one binary: Burn's RL interface, reproducibility
//! across the three crates, and the command line and the library reading each other's
//! checkpoints (every in-process use of the learners beside the command line's, so that
//! rs-train's own test binary instantiates none of the generic learner code itself).

mod burn_rl;
mod interop;
mod reproducible;
