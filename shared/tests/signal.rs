//! The stop flag in a process of its own (it is global: a unit test beside
//! the clock's would end their waits early).

use shared::signal::{exit_code, install, stop_requested, stop_signal};

#[test]
fn a_stop_signal_is_recorded_and_the_process_lives_on() {
    install(&[libc::SIGUSR1]);
    assert_eq!(stop_signal(), None);
    // SAFETY: raising a signal whose handler was just installed.
    unsafe { libc::raise(libc::SIGUSR1) };
    assert_eq!(stop_signal(), Some(libc::SIGUSR1));
    assert!(stop_requested());
    assert_eq!(exit_code(libc::SIGTERM), 143);
}
