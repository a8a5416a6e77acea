//! rs-train's integration tests, one binary: the command line end to end, under abuse, and the
//! experiment → report pipeline.

mod abuse;
mod agents;
mod cli;
mod common;
mod golden_runs;
mod guards;
mod layers;
mod render;
mod report;
mod truth;
