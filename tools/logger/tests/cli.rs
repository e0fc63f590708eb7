//! The `logger` binary's command line, run as a user runs it.
//!
//! Also what makes `cargo test --workspace` build the `logger` binary: cargo
//! builds a package's binaries only for its own integration tests, and the
//! `tests` crate's cross-process tests spawn `target/<profile>/logger`.

use std::process::Command;

fn logger() -> Command {
    Command::new(env!("CARGO_BIN_EXE_logger"))
}

#[test]
fn help_names_the_run_folder_and_the_mcap_switch() {
    let out = logger().arg("--help").output().expect("run logger --help");
    assert!(out.status.success(), "logger --help failed: {out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--scenario",
        "--prefix",
        "--out",
        "--mode",
        "--zenoh",
        "--no-mcap",
    ] {
        assert!(text.contains(flag), "--help lacks {flag}:\n{text}");
    }
}

#[test]
fn a_missing_scenario_is_refused_with_exit_2_naming_the_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    let missing = dir.path().join("no-such-scenario.toml");
    let out = logger()
        .args(["--prefix", "fnnpid-t-loggercli", "--out"])
        .arg(dir.path())
        .arg("--scenario")
        .arg(&missing)
        .output()
        .expect("run logger");
    assert_eq!(out.status.code(), Some(2), "exit code: {out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no-such-scenario.toml"),
        "the error does not name the file:\n{err}"
    );
}
