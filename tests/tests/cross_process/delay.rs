//! The loop delay across processes (docs/CONTRACT.md, "The loop delay"):
//! plant_sim reports the command each state was produced with, the
//! controller measures the delay from it and publishes it in telemetry, and
//! `timing.json`, `summary.json`, `ticks.csv` and `telemetry.csv` record it;
//! in lockstep every number equals `fnnpid sim`'s. A device that does not
//! report gets the declared delay and one warning.

use std::time::{Duration, Instant};

use nalgebra::Vector2;
use plant_sim::Plant;
use shared::msg::{state_flags, telemetry_flags, JointCommand, Telemetry};
use shared::Scenario;
use test_support::{
    assert_nothing_left, completed_run, json, process, read_csv, succeeded, ChildGuard, LoopPeer,
    TestEnv,
};

use crate::check_accounting;
use crate::lockstep::{same_ticks_as_sim, sim};

/// The column `name` of a CSV read by [`read_csv`].
fn column(header: &[String], rows: &[Vec<String>], name: &str) -> Vec<f64> {
    let c = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column `{name}` in {header:?}"));
    rows.iter().map(|r| r[c].parse().unwrap()).collect()
}

/// plant_sim with `[device] command_delay_periods = 3` has a loop delay of
/// 4: `fnnpid run --mode lockstep` and `fnnpid sim` give the same bits in
/// every column of `ticks.csv` (the delay columns included) and the same
/// `summary.json` `delay`, which the controller's `timing.json` holds too.
#[test]
fn lockstep_measures_one_plus_the_command_delay_as_sim_does() {
    const D: u64 = 3;
    let (env, scenario, ticks) = TestEnv::with_scenario("delay-lock", |s| {
        s.timing.duration_s = 1.2;
        s.runtime.max_consecutive_misses = Some(0);
        s.device.command_delay_periods = D as u32;
        // What the delay does to the force is not under test here.
        s.safety.enabled = false;
        s.safety.device_force_limit_n = 0.0;
    });
    let sim_dir = sim(&env, &scenario);
    let run_dir = env.path("run");
    let out = completed_run("lockstep", &scenario, &run_dir, &env.prefix);
    let said = String::from_utf8_lossy(&out.stderr) + String::from_utf8_lossy(&out.stdout);
    assert!(
        !said.contains("does not report"),
        "plant_sim reports:\n{said}"
    );
    assert_eq!(check_accounting(&run_dir, ticks), (ticks, 0));

    let (h_run, rows_run) = same_ticks_as_sim(&sim_dir, &run_dir, ticks);
    // No command before tick 1 + D; then each state carries the one
    // answering the state 1 + D ticks before it.
    let age = column(&h_run, &rows_run, "applied_age");
    let measured = column(&h_run, &rows_run, "delay_measured");
    for (k, (a, m)) in age.iter().zip(&measured).enumerate() {
        let k = k as u64;
        let want = if k > D { (D + 1) as f64 } else { -1.0 };
        assert_eq!(*a, want, "tick {k}");
        assert_eq!(*m, if k > D { want } else { 0.0 }, "tick {k}");
    }
    let (ht, tel) = read_csv(&run_dir.join("telemetry.csv"));
    assert_eq!(
        column(&ht, &tel, "delay_measured"),
        measured,
        "telemetry.csv"
    );
    assert_eq!(
        column(&ht, &tel, "delay_used"),
        column(&h_run, &rows_run, "delay_used")
    );

    let delay = &json(&run_dir.join("summary.json"))["delay"];
    assert_eq!(delay, &json(&sim_dir.join("summary.json"))["delay"], "sim");
    assert_eq!(
        delay,
        &json(&run_dir.join("timing.json"))["delay"],
        "timing.json"
    );
    let n = ticks - D - 1;
    assert_eq!(delay["measurements"].as_u64(), Some(n), "{delay}");
    for p in ["min", "p50", "p99", "max"] {
        assert_eq!(delay[p].as_u64(), Some(D + 1), "{p}: {delay}");
    }
    assert_eq!(
        delay["counts"],
        serde_json::json!({ (D + 1).to_string(): n })
    );
    assert_eq!(delay["steps"].as_u64(), Some(ticks));
    let declared = delay["steps_declared"].as_u64().expect("steps_declared");
    assert!(
        (1..=D + 1).contains(&declared),
        "the declared delay only before the first measurement: {delay}"
    );
    assert_nothing_left(&env.prefix);
}

/// A realtime run's telemetry carries the loop delay the controller
/// measured on plant_sim (1: it applies the newest command over the period
/// after the state it answers, 2 when that command was late).
#[test]
fn a_realtime_runs_telemetry_shows_the_delay_measured() {
    let (env, scenario, ticks) = TestEnv::with_short_scenario("delay-rt", 1.0);
    let dir = env.path("run");
    completed_run("realtime", &scenario, &dir, &env.prefix);
    assert_eq!(check_accounting(&dir, ticks), (ticks, 0));
    let (h, rows) = read_csv(&dir.join("telemetry.csv"));
    let measured = column(&h, &rows, "delay_measured");
    let with = measured.iter().filter(|m| **m >= 1.0).count();
    assert!(
        with as u64 >= ticks * 9 / 10,
        "{with} of {ticks} ticks show a measured delay"
    );
    let delay = &json(&dir.join("summary.json"))["delay"];
    assert!(delay["measurements"].as_u64() > Some(ticks / 2), "{delay}");
    assert!(delay["min"].as_u64() >= Some(1), "{delay}");
    assert_nothing_left(&env.prefix);
}

/// A device whose states never carry `APPLIED_REPORTED`: the controller
/// says so once, and every tick's telemetry has the declared delay, flagged
/// `DELAY_DECLARED`, and no measurement.
#[test]
fn a_device_that_does_not_report_gets_the_declared_delay_and_one_warning() {
    const TICKS: u64 = 1200;
    let env = TestEnv::new("delay-none");
    let path = env.path("scenario.toml");
    test_support::scenario_with(&path, |s| {
        s.timing.duration_s = TICKS as f64 * s.timing.period_s;
        s.controller.delay.declared_periods = 2;
        s.safety.enabled = false;
    });
    let sc = Scenario::load(&path).unwrap();
    assert_eq!(sc.ticks(), TICKS);
    let peer = LoopPeer::open("test-plant", &env.prefix, sc.runtime.logger_buffer);
    let tel_service = peer.service::<Telemetry>(sc.runtime.logger_buffer);
    let tel_sub = peer.subscriber(&tel_service, 1024);
    let (cmd_sub, state_pub) = peer.plant_side();
    let out_dir = env.path("controller");
    let child = ChildGuard::spawn(
        "controller",
        process("controller", &path, &env.prefix, "lockstep")
            .arg("--out")
            .arg(&out_dir),
    );
    assert!(
        test_support::wait_until(Duration::from_secs(20), || {
            shared::services::peers(&peer.commands).0 > 0
        }),
        "controller never came up"
    );
    let mut plant = Plant::new(&sc);
    let mut telemetry = Vec::new();
    for k in 0..TICKS {
        let mut s = plant.sample().to_state(1, 0);
        // A device of contract v1's habits: it says nothing of what it applied.
        s.flags &= !state_flags::APPLIED_REPORTED;
        s.applied_age = 0;
        state_pub.send_copy(s).unwrap();
        let t0 = Instant::now();
        let c: JointCommand = loop {
            if let Some(c) = cmd_sub.receive().unwrap() {
                break *c.payload();
            }
            assert!(t0.elapsed() < Duration::from_secs(10), "no command {k}");
            std::thread::yield_now();
        };
        plant.step(Vector2::new(c.tau[0], c.tau[1]));
        while let Some(t) = tel_sub.receive().unwrap() {
            telemetry.push(*t.payload());
        }
    }
    let out = child.wait_output(Duration::from_secs(20));
    succeeded("controller", &out);
    while let Some(t) = tel_sub.receive().unwrap() {
        telemetry.push(*t.payload());
    }
    let stderr = String::from_utf8_lossy(&out.stderr);
    let warning = "warning: the device does not report the command it applied (state flag \
                   APPLIED_REPORTED); the laws assume controller.delay.declared_periods = 2";
    assert_eq!(stderr.matches(warning).count(), 1, "{stderr}");
    assert_eq!(telemetry.len() as u64, TICKS);
    for t in &telemetry {
        assert_ne!(
            t.flags & telemetry_flags::DELAY_DECLARED,
            0,
            "tick {}",
            t.tick
        );
        assert_eq!((t.delay_measured, t.delay_used), (0, 2), "tick {}", t.tick);
    }
    let delay = &json(&out_dir.join("timing.json"))["delay"];
    assert_eq!(delay["measurements"].as_u64(), Some(0), "{delay}");
    assert_eq!(delay["steps_declared"], delay["steps"], "{delay}");
    assert_eq!(delay["declared_periods"].as_u64(), Some(2), "{delay}");
    drop((tel_sub, tel_service, cmd_sub, state_pub, peer));
    assert_nothing_left(&env.prefix);
}
