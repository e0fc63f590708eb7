//! The Python plant's command guard (`python/command_guard.py`) replays the
//! same case table as `shared::safety` (`shared/cases/safety.toml`). Needs
//! `python3` (or `$FNNPID_PYTHON`) with the standard library only; without it
//! the test fails rather than passes.

use std::process::Command;

use shared::msg::{command_flags as cf, FUTURE_TOLERANCE_NS};
use shared::safety::STAMP_RING;
use tests::repo_file;

#[test]
fn the_python_guard_follows_the_shared_case_table() {
    let python = std::env::var("FNNPID_PYTHON").unwrap_or_else(|_| "python3".to_string());
    let out = Command::new(&python)
        .arg(repo_file("python/test_safety_cases.py"))
        .arg(repo_file("shared/cases/safety.toml"))
        .output()
        .unwrap_or_else(|e| panic!("cannot run `{python}` (needed for the Python plant): {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}{stderr}");
    // The count comes from the table: a table that lost its cases fails here.
    let guard_cases = std::fs::read_to_string(repo_file("shared/cases/safety.toml"))
        .expect("read the case table")
        .lines()
        .filter(|l| l.trim() == "[[guard]]")
        .count();
    assert!(guard_cases >= 5, "{guard_cases} guard cases");
    assert!(
        stdout.contains(&format!("{guard_cases} guard cases")) && stdout.contains("all passed"),
        "{stdout}"
    );
    let constants = format!(
        "constants: FUTURE_TOLERANCE_NS={FUTURE_TOLERANCE_NS} STAMP_RING={STAMP_RING} SAFE_STOP={} FINAL={}",
        cf::SAFE_STOP,
        cf::FINAL
    );
    assert!(
        stdout.contains(&constants),
        "python/command_guard.py's constants have drifted from shared/: want `{constants}` in\n{stdout}"
    );
}
