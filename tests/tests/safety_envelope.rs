//! The safety envelope across processes: a lockstep run that loses control
//! is stopped by the controller (`SAFE_STOP`, exit code 3) at the tick and
//! with the words of `fnnpid sim`, which says the same; `summary.json`,
//! `timing.json` and the logger's `log.json` carry the outcome; and a bad
//! `[safety]` value is refused before anything starts.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use shared::safety::envelope::{is_envelope_outcome, ENVELOPE_EXIT_CODE};
use test_support::{
    assert_nothing_left, bin, exited_with, json, read_csv, run, run_fnnpid, TestEnv,
};

/// `fnnpid sim` of `scenario` into `out`.
fn sim(scenario: &Path, out: &Path) -> std::process::Output {
    run(
        "fnnpid sim",
        Command::new(bin("fnnpid"))
            .args(["sim", "--scenario"])
            .arg(scenario)
            .arg("--out")
            .arg(out),
        Duration::from_secs(60),
    )
}

/// The first row, once the force-error limit armed (its error first within
/// it), whose force error is beyond `limit`; its tick.
fn first_force_error_beyond(dir: &Path, limit: f64) -> Option<u64> {
    let (h, rows) = read_csv(&dir.join("ticks.csv"));
    let col = |name: &str| h.iter().position(|c| c == name).expect("column");
    let (tick, f_n, f_ref) = (col("tick"), col("f_n"), col("f_ref"));
    let mut armed = false;
    rows.iter().find_map(|r| {
        let e = (r[f_ref].parse::<f64>().ok()? - r[f_n].parse::<f64>().ok()?).abs();
        armed |= e <= limit;
        (armed && e > limit).then(|| r[tick].parse().ok()).flatten()
    })
}

/// The tick an outcome names: `… (tick N)`.
fn named_tick(outcome: &str) -> u64 {
    outcome
        .rsplit_once("(tick ")
        .and_then(|(_, t)| t.strip_suffix(')'))
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no tick in `{outcome}`"))
}

#[test]
fn a_lockstep_run_that_loses_control_stops_by_the_envelope_as_the_simulation_does() {
    let defaults = shared::scenario::SafetySpec::default();
    // The paper's scenario with a command delay its laws do not schedule
    // for: 3 periods (a saturated chatter, stopped by the saturation limit
    // before the force error passes its limit), 6 (the force error passes
    // the limit 33 ms into the run).
    for (delay, name) in [(3u32, "envd3"), (6, "envd6")] {
        let (env, scenario, ticks) = TestEnv::with_scenario(name, |spec| {
            spec.timing.duration_s = 3.0;
            spec.device.command_delay_periods = delay;
            spec.controller.delay.schedule = false;
            spec.runtime.max_consecutive_misses = Some(0);
        });
        let sim_dir = env.path("sim");
        let out = sim(&scenario, &sim_dir);
        let err = exited_with("fnnpid sim", &out, i32::from(ENVELOPE_EXIT_CODE));
        let sim_summary = json(&sim_dir.join("summary.json"));
        let outcome = sim_summary["outcome"]
            .as_str()
            .expect("outcome")
            .to_string();
        assert!(is_envelope_outcome(&outcome), "{outcome}");
        assert!(err.contains(&format!("fnnpid sim: {outcome}")), "{err}");
        assert!(
            String::from_utf8_lossy(&out.stdout).contains(&outcome),
            "the table shows the outcome"
        );
        let tick = named_tick(&outcome);
        assert!(
            outcome.contains(" beyond safety."),
            "the limit's key: {outcome}"
        );

        let run_dir = env.path("run");
        let out = run_fnnpid("lockstep", &scenario, &run_dir, &env.prefix);
        let err = exited_with("fnnpid run", &out, i32::from(ENVELOPE_EXIT_CODE));
        assert!(err.contains(&format!("fnnpid run: {outcome}")), "{err}");
        assert!(
            err.contains(&format!("controller: {outcome}; safe stop sent")),
            "{err}"
        );
        // The same outcome everywhere, at the same tick.
        let summary = json(&run_dir.join("summary.json"));
        assert_eq!(summary["outcome"], outcome.as_str(), "{summary}");
        let timing = json(&run_dir.join("timing.json"));
        assert_eq!(timing["outcome"], outcome.as_str());
        let log = json(&run_dir.join("log.json"));
        assert_eq!(log["end"], "safe-stop", "{log}");
        assert_eq!(log["envelope"], outcome.as_str(), "{log}");
        assert_eq!(log["safe_stop_tick"].as_u64(), Some(tick), "{log}");
        assert_eq!(log["ticks_logged"].as_u64(), Some(tick + 1), "{log}");
        assert_eq!(log["ticks_lost"].as_u64(), Some(ticks - tick - 1), "{log}");
        assert!(
            String::from_utf8_lossy(&out.stdout).contains(&format!("outcome        {outcome}")),
            "the run's table shows the outcome"
        );
        // The rows the run has are the simulation's, bit for bit, and end at
        // the stop.
        let (h_sim, rows_sim) = read_csv(&sim_dir.join("ticks.csv"));
        let (h_run, rows_run) = read_csv(&run_dir.join("ticks.csv"));
        assert_eq!(h_sim, h_run);
        assert_eq!(rows_sim.len() as u64, tick + 1);
        assert_eq!(rows_run.len(), rows_sim.len(), "delay {delay}: rows");
        for (i, (a, b)) in rows_sim.iter().zip(&rows_run).enumerate() {
            for (c, (x, y)) in a.iter().zip(b).enumerate() {
                assert_eq!(
                    x, y,
                    "delay {delay}: row {i} column `{}`: sim vs lockstep",
                    h_sim[c]
                );
            }
        }
        // Stopped within 50 ms of simulated time of the force error passing
        // its limit (when it did before the stop).
        let passed = first_force_error_beyond(&run_dir, defaults.force_error_max_n);
        assert_eq!(passed.is_some(), delay == 6, "delay {delay}: {outcome}");
        if let Some(p) = passed {
            assert!(
                tick <= p + 50,
                "delay {delay}: stopped {} ticks after {p}",
                tick - p
            );
            assert!(outcome.contains("safety.force_error_max_n"), "{outcome}");
        }
        assert_nothing_left(&env.prefix);
    }
}

#[test]
fn a_bad_safety_value_is_refused_before_anything_starts() {
    let env = TestEnv::new("envbad");
    let paper = std::fs::read_to_string(test_support::repo_file("scenarios/paper.toml"))
        .expect("paper.toml");
    let scenario = env.path("bad.toml");
    std::fs::write(&scenario, format!("{paper}\n[safety]\nhold_s = -1.0\n")).expect("write");
    let scenario_arg = scenario.to_str().expect("utf-8 path");
    let out_dir = env.path("out");
    let out = run_fnnpid("lockstep", &scenario, &out_dir, &env.prefix);
    let err = exited_with("fnnpid run", &out, 2);
    assert!(
        err.contains("`safety.hold_s`") && err.contains("must be between"),
        "{err}"
    );
    let out = sim(&scenario, &out_dir);
    let err = exited_with("fnnpid sim", &out, 2);
    assert!(err.contains("`safety.hold_s`"), "{err}");
    assert!(!out_dir.exists(), "nothing is written");
    let here = env.path("");
    let here = here.to_str().expect("utf-8 path");
    for name in ["controller", "logger", "plant_sim"] {
        let mut cmd = Command::new(bin(name));
        cmd.args([
            "--scenario",
            scenario_arg,
            "--prefix",
            &env.prefix,
            "--mode",
            "lockstep",
        ]);
        if name != "plant_sim" {
            cmd.args(["--out", here]);
        }
        let out = run(name, &mut cmd, Duration::from_secs(30));
        let err = exited_with(name, &out, 2);
        assert!(err.contains("`safety.hold_s`"), "{name}: {err}");
    }
    assert_nothing_left(&env.prefix);
}
