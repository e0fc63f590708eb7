//! The Rust hardware template (`hwio_template`, loopback device): it closes
//! the loop in lockstep, its device clock drives a triggered controller, and it
//! stops cleanly on SIGTERM.

use std::time::Duration;

use test_support::{assert_nothing_left, exited_with, ChildGuard, TestEnv};

use crate::{
    controller, device_clock_drives_a_triggered_controller, hwio, hwio_waiting,
    lockstep_loop_closes,
};

#[test]
fn template_lockstep_closes_the_loop_with_controller_and_logger() {
    let out = lockstep_loop_closes("hwlock", hwio);
    assert!(out.contains("hwio: ready: prefix"), "{out}");
    assert!(out.contains("hwio: stopping: run ended"), "{out}");
}

#[test]
fn template_device_clock_drives_a_triggered_controller() {
    let (out, timing, ticks) = device_clock_drives_a_triggered_controller("hwtrig", hwio);
    assert!(out.contains("hwio: stopping: run ended"), "{out}");
    assert_eq!(timing["timing"]["ticks"].as_u64(), Some(ticks), "{timing}");
    assert!(
        timing["timing"]["skipped"].is_u64(),
        "missed device cycles are counted: {timing}"
    );
}

#[test]
fn template_stops_cleanly_on_sigterm() {
    let (env, scenario, _) = TestEnv::with_scenario("hwterm", |s| {
        s.timing.duration_s = 30.0;
        s.runtime.max_consecutive_misses = Some(0);
        s.runtime.plant_lost_ticks = 200;
        s.runtime.stale_ticks = 3;
    });
    let dir = env.path("run");
    std::fs::create_dir_all(&dir).unwrap();
    let io = ChildGuard::spawn(
        "hwio_template",
        &mut hwio_waiting(&env, &scenario, "device", 1),
    );
    let ctrl = controller(&env, &scenario, "triggered", &dir);
    std::thread::sleep(Duration::from_millis(1500));
    let out = io.terminate(Duration::from_secs(20));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("hwio: stopping: signal 15"), "{stdout}");
    // The controller sees no more states: safe output, then "plant lost".
    let err = exited_with("controller", &ctrl.wait_output(Duration::from_secs(60)), 1);
    assert!(err.contains("plant lost"), "{err}");
    assert_nothing_left(&env.prefix);
}
