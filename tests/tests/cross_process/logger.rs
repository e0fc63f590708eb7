//! The logger accounts for every tick, also when it falls behind; the three
//! binaries run alone (as a user would start them in three terminals).

use std::path::{Path, PathBuf};
use std::time::Duration;

use shared::scenario::ScenarioSpec;
use test_support::{assert_nothing_left, json, logged_run, succeeded, ChildGuard, TestEnv};

use crate::check_accounting;

#[test]
fn stalled_logger_writes_gaps_and_accounts_for_every_tick() {
    let (env, scenario, ticks) = TestEnv::with_scenario("stalled", |s| {
        s.timing.duration_s = 2.0;
        s.runtime.realtime_logger_buffer = 64;
        // A stall of this shared machine must not end the run early.
        s.runtime.max_consecutive_misses = Some(0);
    });
    let period_ms = 1000.0 * 2.0 / ticks as f64;
    let dir = env.path("run");
    let (logger, plant, controller) = logged_run(&env, &scenario, &dir, "realtime");

    // Stall the logger for far longer than its 64-sample buffer lasts.
    std::thread::sleep(Duration::from_millis(500));
    logger.signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis((200.0 * period_ms) as u64 + 300));
    logger.signal(libc::SIGCONT);

    let (c, c_err) = controller.wait_status(Duration::from_secs(60));
    assert!(c.success(), "controller failed ({c}):\n{c_err}");
    let (p, p_err) = plant.wait_status(Duration::from_secs(30));
    assert!(p.success(), "plant_sim failed ({p}):\n{p_err}");
    let (l, l_err) = logger.wait_status(Duration::from_secs(30));
    assert!(l.success(), "logger failed ({l}):\n{l_err}");

    let (logged, lost) = check_accounting(&dir, ticks);
    assert!(
        lost >= 200,
        "a stalled logger must lose ticks and say so (lost {lost})"
    );
    assert!(logged > 0);
    // The loop did not wait for the logger: it ran every tick.
    let timing = json(&dir.join("timing.json"));
    assert_eq!(timing["timing"]["ticks"].as_u64(), Some(ticks), "{timing}");
    assert_nothing_left(&env.prefix);
}

/// A [`TestEnv`] (`name`) whose run lasts long enough (600 s) that the loop
/// is still running when the test ends it, with a short lockstep timeout
/// (300 ms) so that a side gives up on its peer quickly; `edit` changes the
/// scenario further.
fn long_run(name: &str, edit: impl FnOnce(&mut ScenarioSpec)) -> (TestEnv, PathBuf, u64) {
    TestEnv::with_scenario(name, |s| {
        s.timing.duration_s = 600.0;
        s.runtime.lockstep_timeout_ms = 300;
        edit(s);
    })
}

/// Nobody signals the `logger` of run folder `dir` (`ticks` ticks): it must
/// notice the end by itself, say `says` and `(end: END)`, account for every
/// tick and write `end` in `log.json`. Returns (logged, lost, `log.json`).
fn ends_by_itself(
    logger: ChildGuard,
    dir: &Path,
    ticks: u64,
    says: &str,
    end: &str,
) -> (u64, u64, serde_json::Value) {
    let stdout = succeeded("logger", &logger.wait_output(Duration::from_secs(30)));
    assert!(stdout.contains(says), "{stdout}");
    assert!(stdout.contains(&format!("(end: {end})")), "{stdout}");
    let (logged, lost) = check_accounting(dir, ticks);
    let log = json(&dir.join("log.json"));
    assert_eq!(log["end"], end, "{log}");
    (logged, lost, log)
}

#[test]
fn standalone_logger_ends_by_itself_after_a_controller_safe_stop() {
    let (env, scenario, ticks) = long_run("safestop", |_| {});
    let dir = env.path("run");
    let (logger, plant, controller) = logged_run(&env, &scenario, &dir, "lockstep");
    std::thread::sleep(Duration::from_millis(800));
    // The plant goes away mid-run: the controller times out waiting for the
    // next state and ends with a safe stop (exit 1).
    plant.terminate(Duration::from_secs(20));
    let (c, c_err) = controller.wait_status(Duration::from_secs(30));
    assert_eq!(c.code(), Some(1), "the controller gives up:\n{c_err}");
    let (logged, lost, log) =
        ends_by_itself(logger, &dir, ticks, "safe-stopped after tick", "safe-stop");
    assert!(logged > 0 && logged < ticks, "logged {logged}");
    // The safe stop repeats the controller's last tick.
    let stop_tick = log["safe_stop_tick"].as_u64().expect("safe_stop_tick");
    assert!(
        stop_tick < logged + lost && stop_tick + 1 >= logged,
        "{log}"
    );
    // The ticks never run are one final gap, counted as lost after the stop.
    let gaps = log["gaps"].as_array().expect("gaps");
    let last = gaps.last().expect("a final gap");
    assert!(
        last["first_tick"]
            .as_u64()
            .is_some_and(|t| t <= stop_tick + 1),
        "{log}"
    );
    assert_eq!(last["last_tick"].as_u64(), Some(ticks - 1), "{log}");
    assert_eq!(log["lost_after_stop"], last["count"], "{log}");
    assert_nothing_left(&env.prefix);
}

#[test]
fn standalone_logger_ends_by_itself_after_the_controller_is_killed() {
    // A killed controller sends no safe stop: the logger goes by silence
    // (`lockstep_timeout_ms` + 1 s = 1.3 s here).
    let (env, scenario, ticks) = long_run("ctrlkill", |s| {
        s.runtime.max_consecutive_misses = Some(0);
    });
    let dir = env.path("run");
    let (logger, plant, controller) = logged_run(&env, &scenario, &dir, "realtime");
    std::thread::sleep(Duration::from_millis(1000));
    controller.signal(libc::SIGKILL);
    drop(controller);
    let (logged, lost, _) = ends_by_itself(
        logger,
        &dir,
        ticks,
        "the controller is gone",
        "controller-gone",
    );
    assert!(logged > 0 && lost > 0, "logged {logged} lost {lost}");
    // The plant goes safe and runs on until told to stop.
    plant.terminate(Duration::from_secs(20));
    assert_nothing_left(&env.prefix);
}
