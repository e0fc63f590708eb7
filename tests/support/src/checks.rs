//! Checks on a finished child that several test binaries make the same way.

use std::process::Output;

/// A finished child's status, stdout and stderr, for a failure message.
pub fn shown(out: &Output) -> String {
    format!(
        "status {}\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Asserts that `what` (a finished child's `out`) exited with success, showing
/// its stdout and stderr if not; returns its stdout.
pub fn succeeded(what: &str, out: &Output) -> String {
    assert!(out.status.success(), "{what} failed:\n{}", shown(out));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Asserts that `what` exited with `code`, showing its output if not;
/// returns its stderr (where the processes say why).
pub fn exited_with(what: &str, out: &Output, code: i32) -> String {
    assert_eq!(
        out.status.code(),
        Some(code),
        "{what}: exit code {code} expected:\n{}",
        shown(out)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}
