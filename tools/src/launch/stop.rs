//! A stop request from SIGTERM, SIGINT or SIGHUP, as a flag the loops poll.
//!
//! The handler only stores to an atomic (async-signal-safe); whoever polls the
//! flag drains, flushes and exits in its own time.

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_sig: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// Installs the handler for SIGTERM, SIGINT and SIGHUP.
pub fn install() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    for sig in [libc::SIGTERM, libc::SIGINT, libc::SIGHUP] {
        // SAFETY: the handler only stores to an atomic.
        unsafe {
            libc::signal(sig, handler);
        }
    }
}

/// True once a stop signal arrived.
pub fn requested() -> bool {
    STOP.load(Ordering::SeqCst)
}
