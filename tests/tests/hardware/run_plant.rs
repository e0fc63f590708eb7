//! `fnnpid run --plant`: the template and the Python plant in the
//! simulator's place; a plant that dies early leaves partial metrics and the
//! safe stop; a bad `--plant` starts nothing.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use test_support::{assert_nothing_left, bin, exited_with, json, repo_file, run, which, TestEnv};

use crate::{
    assert_every_tick_logged, assert_force_settles, check_success, one_second, python,
    python_ready, RUN_TIMEOUT,
};

/// `fnnpid run --plant PROGRAM [--plant-arg A]… --mode MODE` into `dir`.
fn fnnpid_run_plant(
    env: &TestEnv,
    scenario: &Path,
    dir: &Path,
    mode: &str,
    plant: &Path,
    plant_args: &[&Path],
) -> Output {
    let mut cmd = Command::new(bin("fnnpid"));
    cmd.args(["run", "--verbose", "--mode", mode, "--scenario"])
        .arg(scenario)
        .arg("--out")
        .arg(dir)
        .arg("--prefix")
        .arg(&env.prefix)
        .arg("--plant")
        .arg(plant);
    for a in plant_args {
        cmd.arg("--plant-arg").arg(a);
    }
    run("fnnpid run --plant", &mut cmd, RUN_TIMEOUT)
}

/// `fnnpid run --plant hwio_template --mode MODE` of [`one_second`]`(name)`;
/// returns the env, the ticks, the run folder and the output.
fn template_run(name: &str, mode: &str) -> (TestEnv, u64, PathBuf, Output) {
    let (env, scenario, ticks) = one_second(name);
    let dir = env.path("run");
    let out = fnnpid_run_plant(&env, &scenario, &dir, mode, &bin("hwio_template"), &[]);
    (env, ticks, dir, out)
}

#[test]
fn fnnpid_run_with_the_template_as_plant_in_triggered_mode_completes_with_a_report() {
    let (env, ticks, dir, out) = template_run("runplanttrig", "triggered");
    let stdout = check_success("fnnpid run --plant hwio_template --mode triggered", &out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stdout.contains("report "), "{stdout}");
    assert!(
        stderr.contains("--mode triggered") && stderr.contains("hwio: ready: prefix"),
        "the template got the run's mode: {stderr}"
    );
    assert!(stderr.contains("hwio: stopping: run ended"), "{stderr}");
    assert!(dir.join("report/report.md").is_file(), "report rendered");
    assert_every_tick_logged(&dir, ticks);
    let summary = json(&dir.join("summary.json"));
    assert_eq!(summary["mode"], "triggered", "{summary}");
    assert_eq!(summary["ticks"].as_u64(), Some(ticks), "{summary}");
    assert!(
        summary["metrics"]["force_settling_s"].is_number(),
        "{summary}"
    );
    // Every tick is there; on a loaded machine a device cycle may be skipped,
    // and the rows that used its state say so.
    if let Some(why) = summary["metrics"].get("incomplete") {
        let why = why.as_str().unwrap_or_default();
        assert!(
            !why.contains("not recorded") && why.contains("without their state"),
            "{summary}"
        );
    }
    assert_eq!(summary["log"]["end"], "last-tick", "{summary}");
    let timing = json(&dir.join("timing.json"));
    assert_eq!(timing["mode"], "triggered", "{timing}");
    assert_nothing_left(&env.prefix);
}

#[test]
fn fnnpid_run_with_the_template_as_plant_in_lockstep_logs_every_tick() {
    let (env, ticks, dir, out) = template_run("runplantlock", "lockstep");
    check_success("fnnpid run --plant hwio_template --mode lockstep", &out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!(
            "{ticks} states published, {ticks} commands applied"
        )),
        "{stderr}"
    );
    assert_every_tick_logged(&dir, ticks);
    assert_force_settles(&dir);
    assert_eq!(json(&dir.join("summary.json"))["mode"], "lockstep");
    assert_nothing_left(&env.prefix);
}

#[test]
fn fnnpid_run_with_the_python_plant_through_plant_arg() {
    if !python_ready() {
        return;
    }
    let (env, scenario, ticks) = one_second("runplantpy");
    let dir = env.path("run");
    let python = which(&python());
    let script = repo_file("python/plant.py");
    let out = fnnpid_run_plant(&env, &scenario, &dir, "lockstep", &python, &[&script]);
    check_success(
        "fnnpid run --plant python3 --plant-arg python/plant.py",
        &out,
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("plant.py: ready: prefix"), "{stderr}");
    assert_every_tick_logged(&dir, ticks);
    assert_force_settles(&dir);
    assert_nothing_left(&env.prefix);
}

#[test]
fn fnnpid_run_with_a_plant_that_dies_early_keeps_partial_metrics_and_the_safe_stop() {
    use std::os::unix::fs::PermissionsExt;
    let (env, scenario, ticks) = TestEnv::with_short_scenario("runplantdies", 30.0);
    // A device that fails after 1.5 s (killed by `timeout`, exit 124).
    let plant = env.path("dying-plant.sh");
    std::fs::write(
        &plant,
        format!(
            "#!/bin/sh\nexec timeout -s TERM 1.5 {} \"$@\"\n",
            bin("hwio_template").display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&plant, std::fs::Permissions::from_mode(0o755)).unwrap();
    let dir = env.path("run");
    let out = fnnpid_run_plant(&env, &scenario, &dir, "triggered", &plant, &[]);
    let stderr = exited_with("a failing plant fails the run", &out, 1);
    assert!(stderr.contains("plant failed (exit code 124)"), "{stderr}");
    // The controller, told to stop, commanded the safe stop; the logger ended
    // on it by itself and accounted for every tick.
    let log = json(&dir.join("log.json"));
    assert_eq!(log["end"], "safe-stop", "{log}");
    let (logged, lost) = (
        log["ticks_logged"].as_u64().unwrap(),
        log["ticks_lost"].as_u64().unwrap(),
    );
    assert_eq!(logged + lost, ticks, "{log}");
    assert!(logged > 100 && lost > ticks / 2, "{log}");
    assert_eq!(
        log["lost_after_stop"].as_u64(),
        Some(ticks - logged),
        "{log}"
    );
    // summary.json: the metrics of the ticks run, and why they are partial.
    let summary = json(&dir.join("summary.json"));
    let m = &summary["metrics"];
    assert!(m["force_iae"].is_number(), "{summary}");
    let why = m["incomplete"].as_str().unwrap_or_default();
    assert!(
        why.contains(&format!("of {ticks} ticks")) && why.contains("not recorded"),
        "{summary}"
    );
    assert_nothing_left(&env.prefix);
}

#[test]
fn fnnpid_run_refuses_a_bad_plant_before_anything_starts() {
    let (env, scenario, _) = one_second("runplantbad");
    let dir = env.path("run");
    for plant in [
        env.path("no-such-device"),
        scenario.clone(),             // not executable
        env.dir.path().to_path_buf(), // a directory
    ] {
        let out = fnnpid_run_plant(&env, &scenario, &dir, "triggered", &plant, &[]);
        let err = exited_with(&format!("--plant {}", plant.display()), &out, 2);
        assert!(
            err.contains("--plant") && err.contains(&plant.display().to_string()),
            "the error names the program:\n{err}"
        );
        assert!(!dir.exists(), "nothing written for a bad --plant");
        assert_nothing_left(&env.prefix);
    }
}
