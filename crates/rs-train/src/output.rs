//! Printing that survives a closed pipe.
//!
//! `rs-train eval RUN | head -3` closes standard output while the program still writes to it.
//! Rust's `println!` panics on that ("failed printing to stdout: Broken pipe"), which in
//! `experiment` would stop a worker thread in the middle of training. Everything this crate
//! prints goes through [`outln!`](crate::outln) and [`errln!`](crate::errln) instead: once a
//! stream's reader has gone, what would have been printed on it is dropped and the command
//! carries on — its files (checkpoints, `eval.json`, the report) are its real product — and
//! exits as it would have.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);
static STDERR_CLOSED: AtomicBool = AtomicBool::new(false);

/// Write formatted text to standard output, dropping it once the reader has gone.
pub fn write_stdout(args: std::fmt::Arguments<'_>) {
    write_to(&mut std::io::stdout().lock(), &STDOUT_CLOSED, args);
}

/// Write formatted text to standard error, dropping it once the reader has gone.
pub fn write_stderr(args: std::fmt::Arguments<'_>) {
    write_to(&mut std::io::stderr().lock(), &STDERR_CLOSED, args);
}

fn write_to(w: &mut impl Write, closed: &AtomicBool, args: std::fmt::Arguments<'_>) {
    if closed.load(Ordering::Relaxed) {
        return;
    }
    // Any write error (a broken pipe, a full disk behind a redirection) means the text cannot
    // be delivered; there is nobody to tell, so stop writing to that stream.
    if w.write_fmt(args).and_then(|()| w.flush()).is_err() {
        closed.store(true, Ordering::Relaxed);
    }
}

/// `println!` that never panics: see the [module documentation](crate::output).
#[macro_export]
macro_rules! outln {
    () => { $crate::output::write_stdout(format_args!("\n")) };
    ($($arg:tt)*) => {
        $crate::output::write_stdout(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `eprintln!` that never panics: see the [module documentation](crate::output).
#[macro_export]
macro_rules! errln {
    ($($arg:tt)*) => {
        $crate::output::write_stderr(format_args!("{}\n", format_args!($($arg)*)))
    };
}
