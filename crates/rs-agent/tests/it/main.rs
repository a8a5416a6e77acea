//! rs-agent's integration tests, one binary (f32). The f64 gradient checks are the crate's only
//! other test binary (`tests/gradients.rs`): Burn 0.21 keeps default dtypes per device, shared by
//! `NdArray<f32>` and `NdArray<f64>`, so one process cannot hold both.

mod adam_matches_burn;
mod boundary;
mod common;
mod fused;
mod independence;
mod layers;
mod learners;
mod learning;
mod reference;
mod stopping;
mod trainer;
