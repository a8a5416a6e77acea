//! rs-train
