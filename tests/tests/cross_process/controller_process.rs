//! The `controller` process against a plant peer played by this test (the
//! real `Plant`, the real contract): the lockstep loop closes for 1200
//! ticks and its commands equal the in-process loop bit for bit; a second
//! controller on the same prefix is refused. Each test has its own prefix and
//! directory and kills and reaps every child it starts.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use nalgebra::Vector2;
use plant_sim::Plant;
use shared::msg::{command_flags, JointCommand, Telemetry};
use shared::process::now_ns;
use shared::services::{self, Factory};
use shared::Scenario;
use test_support::{
    bin, exited_with, json, process, succeeded, wait_until, ChildGuard, LoopPeer, TestEnv,
};

const TICKS: u64 = 1200;

/// paper.toml shortened to TICKS ticks, written to a fresh directory.
fn scenario(dir: &Path) -> (PathBuf, Scenario) {
    let root = env!("CARGO_MANIFEST_DIR");
    let text = std::fs::read_to_string(format!("{root}/../scenarios/paper.toml")).unwrap();
    assert!(text.contains("duration_s = 10.0") && text.contains("period_s = 0.001"));
    let text = text.replace(
        "duration_s = 10.0",
        &format!("duration_s = {}", TICKS as f64 * 0.001),
    );
    let path = dir.join("scenario.toml");
    std::fs::write(&path, &text).unwrap();
    let sc = Scenario::parse(&text, "test").unwrap();
    assert_eq!(sc.ticks(), TICKS);
    (path, sc)
}

fn spawn_controller(scenario: &Path, prefix: &str, out: &Path, mode: &str) -> ChildGuard {
    ChildGuard::spawn(
        "controller",
        process("controller", scenario, prefix, mode)
            .arg("--out")
            .arg(out),
    )
}

/// Waits until the controller's `command` publisher exists (its handshake's
/// last step).
fn wait_for_controller(commands: &Factory<JointCommand>) {
    assert!(
        wait_until(Duration::from_secs(20), || services::peers(commands).0 > 0),
        "controller never came up"
    );
}

/// The commands of the in-process loop (`fnnpid sim`'s), tick by tick.
fn reference(sc: &Scenario) -> Vec<[f64; 2]> {
    tools::sim::run_collect(sc, sc.controller.kind)
        .unwrap()
        .iter()
        .map(|r| r.tau)
        .collect()
}

#[test]
fn lockstep_loop_closes_and_equals_the_in_process_loop() {
    let env = TestEnv::new("lock");
    let (prefix, dir) = (env.prefix.clone(), env.dir.path().to_path_buf());
    let (path, sc) = scenario(&dir);

    // The plant side, as plant_sim does it: command subscriber, state publisher.
    let peer = LoopPeer::open("test-plant", &prefix, sc.runtime.logger_buffer);
    let (cmd_sub, state_pub) = peer.plant_side();

    let child = spawn_controller(&path, &prefix, &dir, "lockstep");
    wait_for_controller(&peer.commands);

    // A second controller on the same prefix is refused.
    let second = spawn_controller(&path, &prefix, &dir.join("second"), "lockstep")
        .wait_output(Duration::from_secs(20));
    let err = exited_with("a second controller", &second, 1);
    assert!(
        err.contains(&format!(
            "a controller is already running under prefix `{prefix}`"
        )),
        "stderr: {err}"
    );

    let mut plant = Plant::new(&sc);
    let mut got = Vec::new();
    let mut last_flags = 0;
    for k in 0..TICKS {
        let s = plant.sample();
        state_pub
            // Any past CLOCK_MONOTONIC value will do in lockstep.
            .send_copy(s.to_state(1, 0))
            .unwrap();
        let t0 = Instant::now();
        let c: JointCommand = loop {
            if let Some(c) = cmd_sub.receive().unwrap() {
                break *c.payload();
            }
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "no command for tick {k}"
            );
            std::thread::yield_now();
        };
        assert_eq!(c.tick, k);
        last_flags = c.flags;
        got.push(c.tau);
        plant.step(Vector2::new(c.tau[0], c.tau[1]));
    }
    assert_ne!(
        last_flags & command_flags::FINAL,
        0,
        "last command is FINAL"
    );
    succeeded("controller", &child.wait_output(Duration::from_secs(20)));

    let want = reference(&sc);
    assert_eq!(got.len(), want.len());
    for (k, (g, w)) in got.iter().zip(&want).enumerate() {
        assert!(
            g[0].to_bits() == w[0].to_bits() && g[1].to_bits() == w[1].to_bits(),
            "tick {k}: process {g:?} != in-process {w:?}"
        );
    }
    let timing = json(&dir.join("timing.json"));
    assert_eq!(timing["timing"]["ticks"], TICKS);
    assert_eq!(timing["timing"]["rejected"], 0);
    assert_eq!(timing["outcome"], "completed");
    assert!(dir.join("timing.hlog").exists());
}

#[test]
fn controller_without_a_plant_times_out_with_a_clear_message() {
    let env = TestEnv::new("alone");
    let (prefix, dir) = (env.prefix.clone(), env.dir.path().to_path_buf());
    let (path, _) = scenario(&dir);
    let text = std::fs::read_to_string(&path).unwrap() + "\n[runtime]\nstartup_timeout_ms = 300\n";
    std::fs::write(&path, text).unwrap();
    let out =
        spawn_controller(&path, &prefix, &dir, "lockstep").wait_output(Duration::from_secs(20));
    let err = exited_with("a controller without a plant", &out, 1);
    assert!(err.contains("no valid state for tick 0"), "stderr: {err}");
}

#[test]
fn bad_arguments_exit_2() {
    let out = Command::new(bin("controller"))
        .args([
            "--scenario",
            "/nonexistent.toml",
            "--prefix",
            "x",
            "--mode",
            "lockstep",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read scenario file"));
    let out = Command::new(bin("controller"))
        .args([
            "--scenario",
            "a",
            "--prefix",
            "bad/prefix",
            "--mode",
            "lockstep",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn sigterm_stops_cleanly_and_still_writes_timing() {
    let env = TestEnv::new("term");
    let (prefix, dir) = (env.prefix.clone(), env.dir.path().to_path_buf());
    let (path, _) = scenario(&dir);
    let child = spawn_controller(&path, &prefix, &dir, "lockstep");
    std::thread::sleep(Duration::from_millis(300));
    child.terminate(Duration::from_secs(20));
    let timing = json(&dir.join("timing.json"));
    assert_eq!(timing["outcome"], "interrupted by signal 15");
}

/// A plant peer on its own 1 kHz clock (the test thread) against the
/// realtime controller: the controller runs every tick and publishes one
/// telemetry sample per tick, the last one FINAL.
#[test]
fn realtime_run_has_telemetry_for_every_tick() {
    use shared::msg::telemetry_flags;
    let env = TestEnv::new("rt");
    let (prefix, dir) = (env.prefix.clone(), env.dir.path().to_path_buf());
    let (path, sc) = scenario(&dir);
    // Timing on a shared test machine is not under test: never safe-stop on misses.
    let text = std::fs::read_to_string(&path).unwrap()
        + "\n[runtime]\nmax_consecutive_misses = 0\nlock_memory = false\n";
    std::fs::write(&path, text).unwrap();

    let buf = sc.runtime.logger_buffer_for(false);
    let peer = LoopPeer::open("test-rt-plant", &prefix, buf);
    let tel_sub = peer.subscriber(&peer.service::<Telemetry>(buf), buf);
    let (cmd_sub, state_pub) = peer.plant_side();

    let child = spawn_controller(&path, &prefix, &dir, "realtime");
    wait_for_controller(&peer.commands);
    let mut plant = Plant::new(&sc);
    let mut tau = Vector2::zeros();
    let t0 = Instant::now();
    let mut final_seen = false;
    let mut ticks = Vec::new();
    let mut last_flags = 0;
    for k in 0..TICKS + 200 {
        while let Some(t) = tel_sub.receive().unwrap() {
            ticks.push(t.tick);
            last_flags = t.flags;
        }
        let due = t0 + Duration::from_millis(k);
        if let Some(d) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        while let Some(c) = cmd_sub.receive().unwrap() {
            tau = Vector2::new(c.tau[0], c.tau[1]);
            final_seen |= c.flags & command_flags::FINAL != 0;
        }
        if final_seen {
            break;
        }
        if k > 0 {
            plant.step(tau);
        }
        let s = plant.sample();
        state_pub.send_copy(s.to_state(now_ns(), 0)).unwrap();
    }
    succeeded("controller", &child.wait_output(Duration::from_secs(20)));
    assert!(final_seen, "the last command carries FINAL");
    // Samples still queued when the publisher has gone are delivered.
    while let Some(t) = tel_sub.receive().unwrap() {
        ticks.push(t.tick);
        last_flags = t.flags;
    }
    assert_eq!(
        ticks,
        (0..TICKS).collect::<Vec<_>>(),
        "one telemetry sample per tick"
    );
    assert_ne!(last_flags & telemetry_flags::FINAL, 0);
    let timing = json(&dir.join("timing.json"));
    assert_eq!(timing["timing"]["ticks"], TICKS);
    assert_eq!(timing["rt"]["asked"]["policy"], "SCHED_FIFO");
}
