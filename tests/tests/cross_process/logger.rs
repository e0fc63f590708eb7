//! The logger accounts for every tick, also when it falls behind; the three
//! binaries run alone (as a user would start them in three terminals).

use std::process::Command;
use std::time::Duration;

use tests::{
    assert_nothing_left, bin, leftover_services, scenario_with, wait_until, ChildGuard, TestEnv,
};

use crate::{check_accounting, json};

fn start(
    name: &str,
    env: &TestEnv,
    scenario: &std::path::Path,
    dir: &std::path::Path,
    mode: &str,
) -> ChildGuard {
    let mut cmd = Command::new(bin(name));
    cmd.arg("--scenario")
        .arg(scenario)
        .args(["--prefix", &env.prefix, "--mode", mode]);
    if name == "plant_sim" {
        // Start once the controller and the logger subscribe to the state.
        cmd.args(["--wait-subscribers", "2"]);
    } else {
        cmd.arg("--out").arg(dir);
    }
    ChildGuard::spawn(name, &mut cmd)
}

#[test]
fn stalled_logger_writes_gaps_and_accounts_for_every_tick() {
    let env = TestEnv::new("stalled");
    let scenario = env.path("scenario.toml");
    let ticks = scenario_with(&scenario, |s| {
        s.timing.duration_s = 2.0;
        s.runtime.realtime_logger_buffer = 64;
    });
    let period_ms = 1000.0 * 2.0 / ticks as f64;
    let dir = env.path("run");
    std::fs::create_dir_all(&dir).unwrap();

    let logger = start("logger", &env, &scenario, &dir, "realtime");
    assert!(
        wait_until(Duration::from_secs(20), || leftover_services(&env.prefix)
            .len()
            == 3),
        "the logger did not open its three services"
    );
    let plant = start("plant_sim", &env, &scenario, &dir, "realtime");
    let controller = start("controller", &env, &scenario, &dir, "realtime");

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
