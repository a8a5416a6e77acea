//! The umbrella crate's integration tests, one binary: Burn's RL interface and reproducibility
//! across the three crates.

mod burn_rl;
mod reproducible;
