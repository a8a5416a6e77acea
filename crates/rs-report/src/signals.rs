//! SIGINT (Ctrl-C), SIGTERM (Slurm preemption, `kill`) and SIGHUP (a closed terminal) all ask a
//! run to stop cleanly: the training loop sees the request at its next step, writes a
//! checkpoint, prints how to continue and exits with 128 + the signal's number (130, 143, 129).
//! A second signal while the first is being handled changes nothing (the first decides the
//! exit code and the message): the checkpoint is written once, atomically, and `kill -9` stays
//! the way to stop at once. The final test, `eval` and the experiment's test stages see the
//! same request between steps and stop promptly too.

use rs_settings::CancelToken;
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
/// (idempotent). The signals are read in order by a thread of their own, which records the
/// first one before it cancels the token, so the token never fires without its signal and a
/// later signal never replaces the first.
pub fn install() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // Registering can only fail for signals a program may not catch; these three it may.
        let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
            return;
        };
        let token = token();
        std::thread::spawn(move || {
            for sig in signals.forever() {
                let _ =
                    RECEIVED.compare_exchange(0, sig as usize, Ordering::SeqCst, Ordering::SeqCst);
                token.cancel();
            }
        });
    });
}

/// Stop as if `signal` had been received (a parent process's request, passed on).
pub fn request(signal: StopSignal) {
    let _ = RECEIVED.compare_exchange(
        0,
        signal.number() as usize,
        Ordering::SeqCst,
        Ordering::SeqCst,
    );
    token().cancel();
}

/// Forget a stop request that has been handled (the received signal and the cancelled
/// [`token`]), so that the process can start another run: for a host that stays alive after a
/// stop (the Python package raises `KeyboardInterrupt` and goes on), never for the command line,
/// which exits.
pub fn clear() {
    RECEIVED.store(0, Ordering::SeqCst);
    token().flag().store(false, Ordering::SeqCst);
}

/// The signal with this number, if it is one of the three.
pub fn from_number(number: i32) -> Option<StopSignal> {
    [
        StopSignal::Interrupt,
        StopSignal::Terminate,
        StopSignal::Hangup,
    ]
    .into_iter()
    .find(|s| s.number() == number)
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
