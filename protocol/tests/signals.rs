//! The termination flag of `protocol::signals`, in a test binary of its own: the handlers
//! are process-wide, and this test raises real signals in its process.

use protocol::signals::{exit_status, install, name, termination_requested};
use signal_hook::consts::signal::{SIGCONT, SIGTERM};

/// A SIGTERM followed by a SIGCONT (what `timeout` sends) stays a termination request, and
/// reading it does not clear it (iceoryx2's own flag kept the last signal and was cleared by
/// a read).
#[test]
fn a_termination_request_survives_later_signals_and_reads() {
    // iceoryx2's own flag, which this replaces: a SIGCONT after the SIGTERM erases it.
    use iceoryx2_bb_posix::signal::SignalHandler;
    let _ = SignalHandler::last_signal();
    signal_hook::low_level::raise(SIGTERM).unwrap();
    signal_hook::low_level::raise(SIGCONT).unwrap();
    assert!(
        !SignalHandler::termination_requested(),
        "iceoryx2 kept the SIGTERM"
    );
    install().unwrap();
    install().unwrap();
    assert_eq!(termination_requested(), None);
    signal_hook::low_level::raise(SIGCONT).unwrap();
    assert_eq!(termination_requested(), None);
    signal_hook::low_level::raise(SIGTERM).unwrap();
    signal_hook::low_level::raise(SIGCONT).unwrap();
    assert_eq!(termination_requested(), Some(SIGTERM));
    assert_eq!(termination_requested(), Some(SIGTERM));
    assert_eq!(exit_status(SIGTERM), 143);
    assert_eq!(name(SIGTERM), "SIGTERM");
}
