//! The `hwio_template` binary's command line, run as a user runs it.
//!
//! Also what makes `cargo test --workspace` build the `hwio_template`
//! binary: cargo builds a package's binaries only for its own integration
//! tests, and the `tests` crate's hardware tests spawn
//! `target/<profile>/hwio_template`.

use std::process::Command;

fn template() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hwio_template"))
}

#[test]
fn help_names_the_clock_and_the_mode() {
    let out = template().arg("--help").output().expect("run --help");
    assert!(out.status.success(), "hwio_template --help failed: {out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--scenario",
        "--prefix",
        "--clock",
        "--mode",
        "--wait-subscribers",
    ] {
        assert!(text.contains(flag), "--help lacks {flag}:\n{text}");
    }
}

#[test]
fn clock_and_mode_together_are_refused_with_exit_2() {
    let out = template()
        .args(["--clock", "lockstep", "--mode", "triggered"])
        .args([
            "--prefix",
            "fnnpid-t-hwiocli",
            "--scenario",
            "scenarios/paper.toml",
        ])
        .output()
        .expect("run hwio_template");
    assert_eq!(out.status.code(), Some(2), "exit code: {out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--clock") && err.contains("--mode"),
        "the error does not name both flags:\n{err}"
    );
}
