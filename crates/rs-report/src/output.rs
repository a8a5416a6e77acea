//! Printing that survives a closed pipe.
//!
//! `rs-train eval RUN | head -3` closes standard output while the program still writes to it.
//! Rust's `println!` panics on that ("failed printing to stdout: Broken pipe"), which in
//! `experiment` would stop a worker thread in the middle of training. Everything this crate
//! prints goes through [`outln!`](crate::outln) and [`errln!`](crate::errln) instead: once a
//! stream's reader has gone, what would have been printed on it is dropped and the command
//! carries on — its files (checkpoints, `eval.json`, the report) are its real product — and
//! exits as it would have. Any other error on standard output (a full disk behind `> file`,
//! an I/O error) is kept, and the command then exits 1 saying so: output must never be lost
//! silently.

use std::io::Write;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);
static STDERR_CLOSED: AtomicBool = AtomicBool::new(false);

/// Write formatted text to standard output, dropping it once the reader has gone.
pub fn write_stdout(args: std::fmt::Arguments<'_>) {
    write_to(
        &mut std::io::stdout().lock(),
        &STDOUT_CLOSED,
        Some(&STDOUT_ERROR),
        args,
    );
}

/// Write formatted text to standard error, dropping it once the reader has gone.
pub fn write_stderr(args: std::fmt::Arguments<'_>) {
    write_to(&mut std::io::stderr().lock(), &STDERR_CLOSED, None, args);
}

/// The first error writing standard output other than a closed pipe (a full disk, an I/O
/// error behind a redirection): the command must not exit 0 after losing its output.
static STDOUT_ERROR: OnceLock<String> = OnceLock::new();

/// Why standard output lost text, if it did for a reason other than its reader leaving.
pub fn stdout_error() -> Option<&'static str> {
    STDOUT_ERROR.get().map(String::as_str)
}

fn write_to(
    w: &mut impl Write,
    closed: &AtomicBool,
    error: Option<&OnceLock<String>>,
    args: std::fmt::Arguments<'_>,
) {
    if closed.load(Ordering::Relaxed) {
        return;
    }
    // Any write error means the text cannot be delivered, so stop writing to that stream. A
    // broken pipe is a reader that has gone (`| head`), which is fine; anything else on
    // standard output (ENOSPC, EIO) is remembered so the command exits 1 and says so.
    if let Err(e) = w.write_fmt(args).and_then(|()| w.flush()) {
        closed.store(true, Ordering::Relaxed);
        if let Some(slot) = error
            && e.kind() != std::io::ErrorKind::BrokenPipe
        {
            let _ = slot.set(e.to_string());
        }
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
