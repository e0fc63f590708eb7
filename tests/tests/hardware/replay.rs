//! Replay of a recorded run folder into the controller: a lockstep run
//! replays with no difference, a changed gain shows its differences.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use test_support::{
    assert_nothing_left, bin, completed_run, json, read_csv, run, scenario_with, TestEnv,
};

use crate::{check_success, one_second, RUN_TIMEOUT};

/// On [`one_second`]`(name)`: records a lockstep run with `fnnpid run` into
/// the folder `recorded`; returns the env, the ticks and the folder.
fn recorded(name: &str) -> (TestEnv, u64, PathBuf) {
    let (env, scenario, ticks) = one_second(name);
    let rec = env.path("recorded");
    completed_run("lockstep", &scenario, &rec, &env.prefix);
    (env, ticks, rec)
}

fn replay(env: &TestEnv, run_dir: &Path, out: &Path, scenario: Option<&PathBuf>) -> Output {
    let mut cmd = Command::new(bin("replay"));
    cmd.arg("--run")
        .arg(run_dir)
        .arg("--out")
        .arg(out)
        .arg("--prefix")
        .arg(format!("{}r", env.prefix));
    if let Some(s) = scenario {
        cmd.arg("--scenario").arg(s);
    }
    run("replay", &mut cmd, RUN_TIMEOUT)
}

#[test]
fn replay_of_a_lockstep_run_reports_no_difference() {
    let (env, ticks, rec) = recorded("replaysame");
    let out_dir = env.path("replay");
    let out = replay(&env, &rec, &out_dir, None);
    let stdout = check_success("replay", &out);
    assert!(stdout.contains("no difference"), "{stdout}");
    let summary = json(&out_dir.join("replay.json"));
    assert_eq!(summary["ticks"].as_u64(), Some(ticks), "{summary}");
    assert_eq!(summary["compared"].as_u64(), Some(2 * ticks), "{summary}");
    assert_eq!(summary["differences"].as_u64(), Some(0), "{summary}");
    let (header, rows) = read_csv(&out_dir.join("replay.csv"));
    assert_eq!(
        header,
        ["tick", "joint", "recorded", "replayed", "difference"]
    );
    assert!(rows.is_empty());
    assert_nothing_left(&env.prefix);
    assert_nothing_left(&format!("{}r", env.prefix));
}

#[test]
fn replay_after_changing_a_gain_reports_the_differences() {
    let (env, ticks, rec) = recorded("replaygain");
    let edited = env.path("edited.toml");
    scenario_with(&edited, |s| {
        s.timing.duration_s = 1.0;
        s.controller.position.kp *= 1.5;
    });
    let out_dir = env.path("replay");
    let out = replay(&env, &rec, &out_dir, Some(&edited));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "differences exit 1: {stdout}");
    let summary = json(&out_dir.join("replay.json"));
    let n = summary["differences"].as_u64().expect("differences");
    assert!(n > 0 && n <= 2 * ticks, "{summary}");
    let (_, rows) = read_csv(&out_dir.join("replay.csv"));
    assert_eq!(rows.len() as u64, n, "one replay.csv line per difference");
    let first: u64 = rows[0][0].parse().unwrap();
    assert_eq!(summary["first_difference_tick"].as_u64(), Some(first));
    for r in &rows {
        let (a, b): (f64, f64) = (r[2].parse().unwrap(), r[3].parse().unwrap());
        assert_ne!(a.to_bits(), b.to_bits(), "{r:?}");
        assert!(r[1] == "1" || r[1] == "2", "{r:?}");
    }
    assert_nothing_left(&env.prefix);
    assert_nothing_left(&format!("{}r", env.prefix));
}
