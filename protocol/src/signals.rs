//! Termination requests as a set, not a last value, and the default actions of the
//! job-control signals.
//!
//! iceoryx2's signal handler keeps only the *last* signal received, and reading it clears
//! it: a SIGCONT after a SIGTERM (what `timeout`, systemd and job schedulers send) overwrote
//! the request, and iceoryx2 also caught SIGTSTP, SIGQUIT and SIGUSR1 without acting on them.
//! [`install`] replaces that: SIGTERM, SIGINT and SIGHUP each set a flag that stays set until
//! the process exits ([`termination_requested`]), whatever signal follows; a second SIGINT
//! (Ctrl-C twice) exits at once with status 130 (journals and grid rows are synced as they
//! are written, so nothing completed is lost). SIGTSTP, SIGTTIN and SIGTTOU stop the
//! process and SIGCONT continues it; SIGQUIT, SIGUSR1, SIGUSR2, SIGPROF and SIGVTALRM
//! terminate it: their default actions, as for any Unix program.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

use signal_hook::consts::signal::{
    SIGHUP, SIGINT, SIGPROF, SIGQUIT, SIGTERM, SIGTSTP, SIGTTIN, SIGTTOU, SIGUSR1, SIGUSR2,
    SIGVTALRM,
};

/// The termination signals, in the order [`termination_requested`] reports them.
const TERMINATION: [i32; 3] = [SIGINT, SIGTERM, SIGHUP];

/// One sticky flag per termination signal, set by its handler.
static FLAGS: OnceLock<Result<[Arc<AtomicBool>; 3], String>> = OnceLock::new();

/// Installs the handlers (idempotent; call before creating any iceoryx2 node or service).
///
/// iceoryx2 installs its own handlers the first time it touches its signal handler (a node's
/// wait, a shared-memory allocation); that is forced here first, so that ours, installed
/// after it, are the ones in place.
pub fn install() -> Result<(), std::io::Error> {
    let flags = FLAGS.get_or_init(|| {
        let _ = iceoryx2_bb_posix::signal::SignalHandler::last_signal();
        register().map_err(|e| e.to_string())
    });
    match flags {
        Ok(_) => Ok(()),
        Err(e) => Err(std::io::Error::other(format!(
            "installing the signal handlers: {e}"
        ))),
    }
}

fn register() -> Result<[Arc<AtomicBool>; 3], std::io::Error> {
    let flags = TERMINATION.map(|_| Arc::new(AtomicBool::new(false)));
    // Registered before the SIGINT flag is set by the handler below, so that the first
    // SIGINT only sets it and the second finds it set.
    signal_hook::flag::register_conditional_shutdown(SIGINT, 130, Arc::clone(&flags[0]))?;
    for (sig, flag) in TERMINATION.iter().zip(&flags) {
        signal_hook::flag::register(*sig, Arc::clone(flag))?;
    }
    let always = Arc::new(AtomicBool::new(true));
    for sig in [
        SIGTSTP, SIGTTIN, SIGTTOU, SIGQUIT, SIGUSR1, SIGUSR2, SIGPROF, SIGVTALRM,
    ] {
        signal_hook::flag::register_conditional_default(sig, Arc::clone(&always))?;
    }
    Ok(flags)
}

/// The termination signal received (SIGINT, SIGTERM or SIGHUP; the first of these that is
/// set), if any; stays set once set. `None` before [`install`].
pub fn termination_requested() -> Option<i32> {
    let Some(Ok(flags)) = FLAGS.get() else {
        return None;
    };
    TERMINATION
        .iter()
        .zip(flags)
        .find(|(_, f)| f.load(Ordering::SeqCst))
        .map(|(s, _)| *s)
}

/// The conventional exit status of a process ended by `signal` (128 + its number).
pub fn exit_status(signal: i32) -> i32 {
    128 + signal
}

/// The signal's name, for messages.
pub fn name(signal: i32) -> &'static str {
    match signal {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}
