//! `rs-train` under abuse: every probe that once crashed, stranded a run or lost a file, kept
//! as a test. Crashes and exit codes (no input may panic: one line and exit 2), stops by
//! signal, kills at every point of a checkpoint save, concurrent writers, retention and
//! never deleting or overwriting what the program did not write. One module per theme; the
//! helpers are in `common.rs`.

mod concurrency;
mod experiments;
mod files;
mod inputs;
mod paths;
mod signals;
