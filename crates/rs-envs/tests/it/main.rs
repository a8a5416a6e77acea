//! rs-envs' integration tests, one binary: Gymnasium parity and property tests.

mod golden;
mod properties;
