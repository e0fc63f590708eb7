//! How a process of the bench is asked to stop: SIGINT and SIGTERM (and, for
//! the launcher, SIGHUP) become a flag that the loops poll.
//!
//! The handler only stores the signal's number in an atomic
//! (async-signal-safe) and is installed without `SA_RESTART`, so a loop asleep
//! in [`crate::clock::sleep_until`] wakes with `EINTR` and looks. Whoever polls
//! the flag drains, flushes and exits in its own time (exit code 128 + the
//! signal, by convention).

use std::sync::atomic::{AtomicI32, Ordering};

static STOP: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    STOP.store(sig, Ordering::SeqCst);
}

/// The signals every process of the bench treats as a stop request.
pub const STOP_SIGNALS: [libc::c_int; 2] = [libc::SIGINT, libc::SIGTERM];

/// The stop signals of a process a person starts from a terminal (the
/// launcher, the logger, replay, soak): [`STOP_SIGNALS`] and SIGHUP (the
/// terminal closed).
pub const TERMINAL_STOP_SIGNALS: [libc::c_int; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];

/// Installs the recording handler for each of `signals`.
pub fn install(signals: &[libc::c_int]) {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe;
    // `sa` is fully initialised (zeroed, then set) before use.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
        libc::sigemptyset(&mut sa.sa_mask);
        sa.sa_flags = 0; // no SA_RESTART: sleeps return EINTR and the loop looks
        for &sig in signals {
            libc::sigaction(sig, &sa, std::ptr::null_mut());
        }
    }
}

/// Installs the handler for SIGINT and SIGTERM ([`STOP_SIGNALS`]).
pub fn install_stop_signals() {
    install(&STOP_SIGNALS);
}

/// The signal that asked this process to stop, if any.
pub fn stop_signal() -> Option<i32> {
    match STOP.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// True once a stop was requested.
pub fn stop_requested() -> bool {
    stop_signal().is_some()
}

/// The conventional exit code of a process stopped by `sig`: 128 + `sig`.
pub fn exit_code(sig: i32) -> u8 {
    (128 + sig).clamp(0, 255) as u8
}
