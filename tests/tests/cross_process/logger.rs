//! The logger accounts for every tick, also when it falls behind; the three
//! binaries run alone (as a user would start them in three terminals).

use std::time::Duration;

use test_support::{assert_nothing_left, json, logged_run, succeeded, TestEnv};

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

#[test]
fn standalone_logger_ends_by_itself_after_a_controller_safe_stop() {
    // Long enough that the loop is still running when the plant goes; a
    // short lockstep timeout so the controller gives up quickly.
    let (env, scenario, ticks) = TestEnv::with_scenario("safestop", |s| {
        s.timing.duration_s = 600.0;
        s.runtime.lockstep_timeout_ms = 300;
    });
    let dir = env.path("run");
    let (logger, plant, controller) = logged_run(&env, &scenario, &dir, "lockstep");
    std::thread::sleep(Duration::from_millis(800));
    // The plant goes away mid-run: the controller times out waiting for the
    // next state and ends with a safe stop (exit 1).
    plant.terminate(Duration::from_secs(20));
    let (c, c_err) = controller.wait_status(Duration::from_secs(30));
    assert_eq!(c.code(), Some(1), "the controller gives up:\n{c_err}");
    // Nobody signals the logger: it must notice the safe stop and end.
    let stdout = succeeded("logger", &logger.wait_output(Duration::from_secs(30)));
    assert!(stdout.contains("safe-stopped after tick"), "{stdout}");
    assert!(stdout.contains("(end: safe-stop)"), "{stdout}");

    let (logged, lost) = check_accounting(&dir, ticks);
    assert!(logged > 0 && logged < ticks, "logged {logged}");
    let log = json(&dir.join("log.json"));
    assert_eq!(log["end"], "safe-stop", "{log}");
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
    let (env, scenario, ticks) = TestEnv::with_scenario("ctrlkill", |s| {
        s.timing.duration_s = 600.0;
        s.runtime.lockstep_timeout_ms = 300;
        s.runtime.max_consecutive_misses = Some(0);
    });
    let dir = env.path("run");
    let (logger, plant, controller) = logged_run(&env, &scenario, &dir, "realtime");
    std::thread::sleep(Duration::from_millis(1000));
    controller.signal(libc::SIGKILL);
    drop(controller);
    // Nobody signals the logger: it must notice the silence and end.
    let stdout = succeeded("logger", &logger.wait_output(Duration::from_secs(30)));
    assert!(stdout.contains("the controller is gone"), "{stdout}");
    assert!(stdout.contains("(end: controller-gone)"), "{stdout}");
    let (logged, lost) = check_accounting(&dir, ticks);
    assert!(logged > 0 && lost > 0, "logged {logged} lost {lost}");
    let log = json(&dir.join("log.json"));
    assert_eq!(log["end"], "controller-gone", "{log}");
    // The plant goes safe and runs on until told to stop.
    plant.terminate(Duration::from_secs(20));
    assert_nothing_left(&env.prefix);
}
