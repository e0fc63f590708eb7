//! The launcher is interrupted or killed: every child stops and is reaped,
//! and the next run needs no clean-up.

use std::process::Command;
use std::time::Duration;

use test_support::{
    assert_nothing_left, bin, json, nodes_of_pid, pid_alive, run, scenario_with, short_scenario,
    wait_until, TestEnv,
};

use crate::{children_of, launcher, serial};

#[test]
fn interrupted_launcher_stops_reaps_and_flushes_every_child() {
    let _serial = serial();
    let env = TestEnv::new("sigint");
    let scenario = env.path("scenario.toml");
    let ticks = scenario_with(&scenario, |s| {
        s.timing.duration_s = 60.0;
        s.runtime.max_consecutive_misses = 0;
    });
    let dir = env.path("run");
    let mut l = launcher(&env, &scenario, "realtime", &dir);
    let lpid = l.pid();
    assert!(
        wait_until(Duration::from_secs(30), || children_of(&env, lpid).len()
            == 3),
        "three children did not start"
    );
    let kids = children_of(&env, lpid);
    std::thread::sleep(Duration::from_millis(1000));
    l.signal(libc::SIGINT);
    assert!(wait_until(Duration::from_secs(30), || l
        .try_wait()
        .is_some()));
    let (status, err) = l.wait_status(Duration::from_secs(1));
    assert_eq!(status.code(), Some(130), "interrupted exit:\n{err}");
    assert!(err.contains("interrupted"), "{err}");
    for k in &kids {
        assert!(!pid_alive(*k), "child {k} survived");
        assert_eq!(nodes_of_pid(*k), 0, "child {k} left its node");
    }
    let log = json(&dir.join("log.json"));
    assert_eq!(log["end"], "signal", "the logger drained and wrote: {log}");
    assert_eq!(
        log["ticks_logged"].as_u64().unwrap() + log["ticks_lost"].as_u64().unwrap(),
        ticks
    );
    assert!(dir.join("summary.json").is_file());
    assert_nothing_left(&env.prefix);
}

#[test]
fn killed_launcher_in_lockstep_leaves_no_child_and_the_next_run_needs_no_cleanup() {
    let _serial = serial();
    let env = TestEnv::new("sigkillls");
    let scenario = env.path("scenario.toml");
    scenario_with(&scenario, |s| s.timing.duration_s = 3600.0);
    let dir = env.path("run");
    let mut l = launcher(&env, &scenario, "lockstep", &dir);
    let lpid = l.pid();
    assert!(
        wait_until(Duration::from_secs(30), || children_of(&env, lpid).len()
            == 3),
        "three children did not start"
    );
    let kids = children_of(&env, lpid);
    std::thread::sleep(Duration::from_millis(500));
    l.signal(libc::SIGKILL);
    assert!(wait_until(Duration::from_secs(5), || l
        .try_wait()
        .is_some()));
    assert!(
        wait_until(Duration::from_secs(20), || kids
            .iter()
            .all(|p| !pid_alive(*p))),
        "children survived the launcher"
    );
    let next = env.path("next.toml");
    short_scenario(&next, 1.5, None);
    let out = run(
        "next run",
        Command::new(bin("fnnpid"))
            .args(["run", "--mode", "lockstep", "--scenario"])
            .arg(&next)
            .arg("--out")
            .arg(&dir)
            .args(["--prefix", &env.prefix]),
        Duration::from_secs(120),
    );
    assert!(
        out.status.success(),
        "the next run failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for k in kids.iter().chain([&lpid]) {
        assert_eq!(nodes_of_pid(*k), 0, "node of dead process {k} not cleaned");
    }
    assert_nothing_left(&env.prefix);
}
