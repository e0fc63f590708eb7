//! Lockstep over three processes equals the in-process simulation bit for bit.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use test_support::{assert_nothing_left, bin, fnnpid_run, json, read_csv, run, succeeded, TestEnv};

use crate::check_accounting;

#[test]
fn lockstep_run_equals_in_process_sim_bit_for_bit() {
    lockstep_equals_sim("lockstep", &[]);
}

/// The split placement (a CPU each, spin then block on the doorbell) changes
/// the hand-over only: the run is the same bit for bit.
#[test]
fn split_lockstep_run_equals_in_process_sim_bit_for_bit() {
    // A short spin, so the blocking wait and its doorbell run too.
    let extra = ["--lockstep-placement", "split", "--spin-us", "2"];
    lockstep_equals_sim("lockstep-split", &extra);
}

/// `fnnpid run --mode lockstep` with `extra` equals `fnnpid sim` bit for bit.
fn lockstep_equals_sim(name: &str, extra: &[&str]) {
    let (env, scenario, ticks) = TestEnv::with_short_scenario(name, 1.0);

    let sim_dir = sim(&env, &scenario);

    let run_dir = env.path("run");
    let out = run(
        "fnnpid run --mode lockstep",
        fnnpid_run("lockstep", &scenario, &run_dir, &env.prefix).args(extra),
        Duration::from_secs(120),
    );
    succeeded("fnnpid run --mode lockstep", &out);

    let (logged, lost) = check_accounting(&run_dir, ticks);
    assert_eq!((logged, lost), (ticks, 0), "a lockstep run loses nothing");
    same_ticks_as_sim(&sim_dir, &run_dir, ticks);

    let summary = json(&run_dir.join("summary.json"));
    assert_eq!(summary["mode"], "lockstep");
    assert_eq!(summary["ticks"].as_u64(), Some(ticks));
    assert_eq!(summary["log"]["ticks_lost"].as_u64(), Some(0));
    assert!(summary["timing"].is_object(), "timing merged: {summary}");
    assert_nothing_left(&env.prefix);
}

/// Runs `fnnpid sim` on `scenario` into `env`'s folder `sim`, which it returns.
pub(crate) fn sim(env: &TestEnv, scenario: &Path) -> PathBuf {
    let dir = env.path("sim");
    let out = run(
        "fnnpid sim",
        Command::new(bin("fnnpid"))
            .args(["sim", "--scenario"])
            .arg(scenario)
            .arg("--out")
            .arg(&dir),
        Duration::from_secs(60),
    );
    succeeded("fnnpid sim", &out);
    dir
}

/// Asserts that the lockstep run folder `run_dir` has the same `ticks.csv`
/// as the sim folder `sim_dir`, `ticks` rows of the same bits; returns the
/// run's header and rows.
pub(crate) fn same_ticks_as_sim(
    sim_dir: &Path,
    run_dir: &Path,
    ticks: u64,
) -> (Vec<String>, Vec<Vec<String>>) {
    let (h_sim, rows_sim) = read_csv(&sim_dir.join("ticks.csv"));
    let (h_run, rows_run) = read_csv(&run_dir.join("ticks.csv"));
    assert_eq!(h_sim, h_run, "same columns");
    assert_eq!(rows_sim.len() as u64, ticks);
    assert_eq!(rows_run.len(), rows_sim.len(), "same number of rows");
    for (i, (a, b)) in rows_sim.iter().zip(&rows_run).enumerate() {
        for (c, (x, y)) in a.iter().zip(b).enumerate() {
            let (fx, fy): (f64, f64) = (x.parse().unwrap(), y.parse().unwrap());
            assert!(
                fx.to_bits() == fy.to_bits(),
                "row {i} column `{}`: sim {x} vs lockstep {y}",
                h_sim[c]
            );
        }
    }
    (h_run, rows_run)
}
