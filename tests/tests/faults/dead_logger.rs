//! The logger dies: the loop does not notice, and a restarted logger records
//! the gap.

use std::time::Duration;

use test_support::{assert_nothing_left, json, logged_run, start_logger};

use crate::case;

#[test]
fn logger_killed_loop_does_not_notice_and_a_restarted_logger_records_the_gap() {
    let c = case("loggerkill", |s| {
        s.timing.duration_s = 5.0;
        s.runtime.max_consecutive_misses = Some(0);
    });
    let (env, ticks) = (&c.env, c.ticks);
    // The first logger and the controller write into `a`, the restarted
    // logger into `b`.
    let (a, b) = (env.path("logger-a"), env.path("logger-b"));
    let (logger_a, plant, controller) = logged_run(env, &c.scenario, &a, "realtime");
    std::thread::sleep(Duration::from_millis(1500));
    logger_a.signal(libc::SIGKILL);
    drop(logger_a);
    std::thread::sleep(Duration::from_millis(500));
    let logger_b = start_logger(&env.prefix, &c.scenario, &b, "realtime");

    let (cs, cerr) = controller.wait_status(Duration::from_secs(60));
    assert!(
        cs.success(),
        "the loop noticed the logger's death ({cs}):\n{cerr}"
    );
    let (ps, perr) = plant.wait_status(Duration::from_secs(30));
    assert!(ps.success(), "plant ({ps}):\n{perr}");
    let (ls, lerr) = logger_b.wait_status(Duration::from_secs(30));
    assert!(ls.success(), "restarted logger ({ls}):\n{lerr}");

    let timing = json(&a.join("timing.json"));
    let misses = timing["timing"]["misses"].as_u64().unwrap();
    eprintln!(
        "misses {misses} of {ticks}, lateness {}",
        timing["timing"]["lateness_ns"]
    );
    assert_eq!(
        timing["timing"]["ticks"].as_u64(),
        Some(ticks),
        "every tick ran"
    );
    assert!(
        misses * 20 < ticks,
        "misses stay a small fraction: {misses} of {ticks}"
    );

    let log = json(&b.join("log.json"));
    let logged = log["ticks_logged"].as_u64().unwrap();
    let lost = log["ticks_lost"].as_u64().unwrap();
    assert_eq!(logged + lost, ticks, "{log}");
    assert_eq!(log["end"], "last-tick", "{log}");
    let gap = &log["gaps"][0];
    assert_eq!(gap["first_tick"], 0, "{log}");
    assert!(
        gap["count"].as_u64().unwrap() >= 1000,
        "the ticks before the restart (incl. the dead time) are a gap: {log}"
    );
    assert!(logged >= 1000, "the restarted logger resumed: {log}");
    let gaps = std::fs::read_to_string(b.join("gaps.csv")).unwrap();
    assert!(
        gaps.lines().nth(1).is_some_and(|l| l.starts_with("0,")),
        "{gaps}"
    );
    assert_nothing_left(&env.prefix);
}
