//! A logger for the `log` records of the libraries underneath (`rs-envs` warns when an
//! environment is stepped after its episode ended, as Gymnasium does): off by default, since
//! the command line's own messages say what a run does; `-v` shows warnings, `-vv` also
//! information, `-vvv` debugging and `-vvvv` everything. Records go to standard error as
//! `warning: rs_envs::cartpole: …`, through [`errln!`](crate::errln), so a closed stream
//! never stops a run.

use log::{LevelFilter, Log, Metadata, Record};

/// Where a [`Logger`] writes its lines.
type Sink = fn(&str);

/// Writes every record `log`'s level filter lets through to its sink.
pub struct Logger {
    sink: Sink,
}

fn stderr(line: &str) {
    crate::errln!("{line}");
}

static STDERR: Logger = Logger { sink: stderr };

/// The level of `log` records shown for `verbose` repetitions of `-v`.
pub fn level(verbose: u8) -> LevelFilter {
    match verbose {
        0 => LevelFilter::Off,
        1 => LevelFilter::Warn,
        2 => LevelFilter::Info,
        3 => LevelFilter::Debug,
        _ => LevelFilter::Trace,
    }
}

/// One record as a line: `warning: target: message`.
pub fn format(record: &Record<'_>) -> String {
    let level = match record.level() {
        log::Level::Error => "error",
        log::Level::Warn => "warning",
        log::Level::Info => "info",
        log::Level::Debug => "debug",
        log::Level::Trace => "trace",
    };
    format!("{level}: {}: {}", record.target(), record.args())
}

impl Log for Logger {
    fn enabled(&self, metadata: &Metadata<'_>) -> bool {
        metadata.level() <= log::max_level()
    }

    fn log(&self, record: &Record<'_>) {
        if self.enabled(record.metadata()) {
            (self.sink)(&format(record));
        }
    }

    fn flush(&self) {}
}

/// Install `logger` at `verbose` (a logger set already, by an earlier call, stays: later
/// calls only change the level).
fn install(logger: &'static Logger, verbose: u8) {
    let _ = log::set_logger(logger);
    log::set_max_level(level(verbose));
}

/// Show the libraries' records on standard error at the level `verbose` (`-v` count) asks.
pub fn init(verbose: u8) {
    install(&STDERR, verbose);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rs_envs::Env;
    use std::sync::Mutex;

    static LINES: Mutex<Vec<String>> = Mutex::new(Vec::new());

    fn capture(line: &str) {
        LINES.lock().unwrap().push(line.to_string());
    }

    static CAPTURE: Logger = Logger { sink: capture };

    /// Steps a Cart-Pole past the end of its episode (what `rs-envs` warns about).
    fn step_past_the_end() {
        let mut env = rs_envs::CartPole::new(rs_envs::CartPoleConfig::default());
        env.reset(Some(0));
        while !env.step(1).unwrap().terminated {}
        env.step(1).unwrap();
    }

    #[test]
    fn rs_envs_warnings_show_with_v_only() {
        install(&CAPTURE, 0);
        step_past_the_end();
        assert!(LINES.lock().unwrap().is_empty(), "nothing without -v");
        install(&CAPTURE, 1);
        step_past_the_end();
        let lines = LINES.lock().unwrap().clone();
        assert_eq!(lines.len(), 1, "{lines:?}");
        assert!(
            lines[0].starts_with("warning: rs_envs::cartpole: You are calling 'step()'"),
            "{}",
            lines[0]
        );
        assert_eq!(level(2), LevelFilter::Info);
        assert_eq!(level(9), LevelFilter::Trace);
    }
}
