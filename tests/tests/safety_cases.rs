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
        "constants: FUTURE_TOLERANCE_NS={FUTURE_TOLERANCE_NS} STAMP_RING={STAMP_RING} SAFE_STOP={} FINAL={} DEVICE_FORCE_LIMIT_N={}",
        cf::SAFE_STOP,
        cf::FINAL,
        shared::scenario::SafetySpec::default().device_force_limit_n
    );
    assert!(
        stdout.contains(&constants),
        "python/command_guard.py's constants have drifted from shared/: want `{constants}` in\n{stdout}"
    );
    // The force limit's line, worded as the Rust guard words it.
    let mut g = shared::safety::CommandGuard::new(20, 20.0, 2.0).with_force_limit(150.0);
    g.torque(1234, [0.0; 2], 163.25);
    let trip = format!("trip: {}", g.force_trip().expect("tripped"));
    assert!(stdout.contains(&trip), "want `{trip}` in\n{stdout}");
}
