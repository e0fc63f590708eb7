//! Checks on a finished child that several test binaries make the same way.

use std::process::Output;

/// Asserts that `what` (a finished child's `out`) exited with success, showing
/// its stdout and stderr if not; returns its stdout.
pub fn succeeded(what: &str, out: &Output) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{what} failed ({}):\n--- stdout\n{stdout}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}
