//! # exptd
//!
//! Risk-sensitive reinforcement learning with the exponential criterion: the umbrella crate.
//! It re-exports the workspace's three crates and owns the top-level `examples/` and `tests/`.
//!
//! - [`envs`] (`rs-envs`): Cart-Pole and Acrobot, bit-exact with Gymnasium 1.4;
//! - [`agent`] (`rs-agent`): the learners as Burn modules, trained as populations;
//! - [`train`] (`rs-train`): the command line's library half.

pub use rs_agent as agent;
pub use rs_envs as envs;
pub use rs_train as train;
