//! Ctrl-C and SIGTERM: one process-wide "stop requested" flag that every
//! long-running command polls, so a stop always ends in a clean shutdown
//! (flight software terminated, evidence finalised, summary printed). A second
//! signal while that shutdown runs exits at once with 128 + the signal: the
//! evidence is streamed, and the kernel (`PR_SET_PDEATHSIG`) and the FSW's
//! guardian end the flight software's processes.

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);
static SIGNAL: AtomicU32 = AtomicU32::new(0);

extern "C" fn on_signal(sig: nix::libc::c_int) {
    // Only atomics and _exit here: they are async-signal-safe.
    if STOP.swap(true, Ordering::SeqCst) && SIGNAL.load(Ordering::SeqCst) != 0 {
        // SAFETY: _exit is async-signal-safe; nothing else runs after it.
        unsafe { nix::libc::_exit(128 + sig) };
    }
    SIGNAL.store(sig as u32, Ordering::SeqCst);
}

/// Installs the SIGINT/SIGTERM handlers (idempotent).
pub fn install() -> std::io::Result<()> {
    use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, sigaction};
    let act = SigAction::new(
        SigHandler::Handler(on_signal),
        SaFlags::empty(),
        SigSet::empty(),
    );
    for sig in [Signal::SIGINT, Signal::SIGTERM] {
        // SAFETY: the handler only stores to atomics, which is async-signal-safe.
        unsafe { sigaction(sig, &act) }.map_err(std::io::Error::from)?;
    }
    Ok(())
}

/// A stop was requested (by a signal or [`request_stop`]).
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// The signal that requested the stop, if any (e.g. 2 for SIGINT).
pub fn stop_signal() -> Option<i32> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s as i32),
    }
}

/// Requests a stop from inside the program (tests, watchdogs).
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}
