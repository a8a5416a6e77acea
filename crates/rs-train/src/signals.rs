//! SIGINT (Ctrl-C), SIGTERM (Slurm preemption, `kill`) and SIGHUP (a closed terminal) all ask a
//! run to stop cleanly: the training loop sees the request at its next step, writes a
//! checkpoint, prints how to continue and exits with 128 + the signal's number (130, 143, 129).
//! A second signal while the first is being handled changes nothing: the checkpoint is
//! written once, atomically, and `kill -9` stays the way to stop at once.

use rs_agent::CancelToken;
use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The number of the stop signal received, 0 while none has come.
static RECEIVED: AtomicUsize = AtomicUsize::new(0);

/// A signal that asks a run to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopSignal {
    /// SIGINT (Ctrl-C).
    Interrupt,
    /// SIGTERM.
    Terminate,
    /// SIGHUP.
    Hangup,
}

impl StopSignal {
    /// The conventional exit status of a program stopped by this signal: 128 + its number.
    pub fn exit_code(self) -> i32 {
        128 + self.number()
    }

    /// The signal's number.
    pub fn number(self) -> i32 {
        match self {
            StopSignal::Interrupt => SIGINT,
            StopSignal::Terminate => SIGTERM,
            StopSignal::Hangup => SIGHUP,
        }
    }

    /// Its name, for messages.
    pub fn name(self) -> &'static str {
        match self {
            StopSignal::Interrupt => "SIGINT",
            StopSignal::Terminate => "SIGTERM",
            StopSignal::Hangup => "SIGHUP",
        }
    }
}

/// The process's cancellation token, which the stop signals cancel once [`install`]ed: every
/// run of the process trains with it (`rs_agent::Trainer::with_cancel_token`).
pub fn token() -> CancelToken {
    static TOKEN: OnceLock<CancelToken> = OnceLock::new();
    TOKEN.get_or_init(CancelToken::new).clone()
}

/// Route SIGINT, SIGTERM and SIGHUP to the stop request and the process's [`token`]
/// (idempotent).
pub fn install() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        for sig in [SIGINT, SIGTERM, SIGHUP] {
            // Registering can only fail for signals a program may not catch; these three it
            // may. The signal's number first, so the token never fires without it.
            let _ = signal_hook::flag::register_usize(sig, &RECEIVED, sig as usize);
            let _ = signal_hook::flag::register(sig, token().flag().clone());
        }
    });
}

/// The stop signal received so far, if any.
pub fn received() -> Option<StopSignal> {
    match RECEIVED.load(Ordering::SeqCst) as i32 {
        0 => None,
        s if s == SIGTERM => Some(StopSignal::Terminate),
        s if s == SIGHUP => Some(StopSignal::Hangup),
        _ => Some(StopSignal::Interrupt),
    }
}
