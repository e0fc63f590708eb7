//! The logger dies: the loop does not notice, and a restarted logger records
//! the gap.

use std::time::Duration;

use test_support::{
    assert_nothing_left, json, leftover_services, scenario_with, wait_until, TestEnv,
};

use crate::{serial, start};

#[test]
fn logger_killed_loop_does_not_notice_and_a_restarted_logger_records_the_gap() {
    let _serial = serial();
    let env = TestEnv::new("loggerkill");
    let scenario = env.path("scenario.toml");
    let ticks = scenario_with(&scenario, |s| {
        s.timing.duration_s = 5.0;
        s.runtime.max_consecutive_misses = 0;
    });
    let (a, b, c) = (env.path("logger-a"), env.path("logger-b"), env.path("ctrl"));
    for d in [&a, &b, &c] {
        std::fs::create_dir_all(d).unwrap();
    }
    let logger_a = start(
        "logger",
        &env,
        &scenario,
        "realtime",
        &["--out", a.to_str().unwrap()],
    );
    assert!(
        wait_until(Duration::from_secs(20), || leftover_services(&env.prefix)
            .len()
            == 3),
        "the logger did not open its services"
    );
    let plant = start(
        "plant_sim",
        &env,
        &scenario,
        "realtime",
        &["--wait-subscribers", "2"],
    );
    let controller = start(
        "controller",
        &env,
        &scenario,
        "realtime",
        &["--out", c.to_str().unwrap()],
    );
    std::thread::sleep(Duration::from_millis(1500));
    logger_a.signal(libc::SIGKILL);
    drop(logger_a);
    std::thread::sleep(Duration::from_millis(500));
    let logger_b = start(
        "logger",
        &env,
        &scenario,
        "realtime",
        &["--out", b.to_str().unwrap()],
    );

    let (cs, cerr) = controller.wait_status(Duration::from_secs(60));
    assert!(
        cs.success(),
        "the loop noticed the logger's death ({cs}):\n{cerr}"
    );
    let (ps, perr) = plant.wait_status(Duration::from_secs(30));
    assert!(ps.success(), "plant ({ps}):\n{perr}");
    let (ls, lerr) = logger_b.wait_status(Duration::from_secs(30));
    assert!(ls.success(), "restarted logger ({ls}):\n{lerr}");

    let timing = json(&c.join("timing.json"));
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
