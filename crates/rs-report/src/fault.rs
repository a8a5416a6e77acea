//! Crash points for fault-injection tests.
//!
//! With `EXPTD_CRASH_AT=<point>` in its environment, `rs-train` stops at that point as abruptly
//! as `kill -9` would (exit status 137, no destructors, so buffered `metrics.csv` rows are
//! lost and nothing is cleaned up; no core dump either), so tests can check that every
//! point of a checkpoint save leaves a run that `resume` continues bit-identically. The points:
//!
//! - `checkpoint-files`: the new checkpoint's files are written and synced in their temporary
//!   directory, which is not yet renamed into place;
//! - `checkpoint-renamed`: the directory is in place, `checkpoints/latest` still names the
//!   previous one;
//! - `checkpoint-latest`: `latest` is switched, old checkpoints are not yet pruned;
//! - `episode-N`: the slowest agent has just completed N episodes, whose `metrics.csv` rows
//!   may or may not have reached the file;
//! - `truth-task-T`: the truth preset's task T is kept in `truth-tasks/`, `truth.json` not yet
//!   written (in the process that trained it: an experiment's worker child with several
//!   workers, whose status the experiment passes on).
//!
//! Without the variable (every ordinary run) each point is one comparison with `None`.

use std::sync::OnceLock;

fn target() -> Option<&'static str> {
    static TARGET: OnceLock<Option<String>> = OnceLock::new();
    TARGET
        .get_or_init(|| std::env::var("EXPTD_CRASH_AT").ok())
        .as_deref()
}

/// Stop the process here, at once, as `kill -9` would.
fn crash() -> ! {
    // `exit` runs no destructors: buffered writers are not flushed, temporary files stay.
    std::process::exit(137)
}

/// Crash here if `EXPTD_CRASH_AT` names this point.
pub fn point(name: &str) {
    if target() == Some(name) {
        crash();
    }
}

/// Crash if `EXPTD_CRASH_AT` is `episode-N` for this `episodes`.
pub fn episode(episodes: u64) {
    if let Some(n) = target().and_then(|t| t.strip_prefix("episode-"))
        && n.parse() == Ok(episodes)
    {
        crash();
    }
}

/// Send this process SIGINT here if `EXPTD_SIGNAL_AT` names this point, and return once the
/// signal has been recorded (see `signals`): tests of what a stop leaves behind stop a command
/// at a chosen moment instead of racing it with `kill`. `report-figures`: `report` has drawn
/// its figures into its staging directory, report.json and report.md are not written.
pub fn signal_point(name: &str) {
    static AT: OnceLock<Option<String>> = OnceLock::new();
    let at = AT.get_or_init(|| std::env::var("EXPTD_SIGNAL_AT").ok());
    if at.as_deref() != Some(name) {
        return;
    }
    let _ = signal_hook::low_level::raise(signal_hook::consts::SIGINT);
    let t0 = std::time::Instant::now();
    while crate::signals::received().is_none() && t0.elapsed().as_secs() < 5 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}
