//! The `controller` process against a plant peer played by this test (the
//! real `Plant`, the real contract): the lockstep loop closes for 1200
//! ticks and its commands equal the in-process loop bit for bit; a second
//! controller on the same prefix is refused. Each test has its own prefix and
//! kills and reaps every child it starts.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use controller::{Controller, Observation};
use nalgebra::Vector2;
use plant_sim::Plant;
use shared::msg::{command_flags, JointCommand, PlantState};
use shared::services::{self, Service, LOOP_BUFFER};
use shared::Scenario;

const TICKS: u64 = 1200;

/// Kills and reaps the child when dropped.
struct Guard(Option<Child>);

impl Guard {
    fn wait(mut self, timeout: Duration) -> Output {
        let mut child = self.0.take().expect("child present");
        let start = Instant::now();
        while child.try_wait().expect("try_wait").is_none() {
            if start.elapsed() > timeout {
                let _ = child.kill();
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        child.wait_with_output().expect("wait")
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn unique(tag: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("fnnpid-t-{tag}-{}-{nanos}", std::process::id())
}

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

fn spawn_controller(scenario: &Path, prefix: &str, out: &Path) -> Guard {
    Guard(Some(
        Command::new(env!("CARGO_BIN_EXE_controller"))
            .args(["--scenario", scenario.to_str().unwrap()])
            .args(["--prefix", prefix, "--mode", "lockstep"])
            .args(["--out", out.to_str().unwrap()])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn controller"),
    ))
}

fn obs(s: &plant_sim::PlantSample) -> Observation {
    Observation {
        tick: s.tick,
        t: s.t,
        q: s.q,
        dq: s.dq,
        f_n: s.f_n,
    }
}

fn reference(sc: &Scenario) -> Vec<[f64; 2]> {
    let mut plant = Plant::new(sc);
    let mut ctrl = Controller::new(sc, sc.controller.kind).unwrap();
    (0..sc.ticks())
        .map(|_| {
            let o = ctrl.step(&obs(&plant.sample()));
            plant.step(o.tau);
            [o.tau.x, o.tau.y]
        })
        .collect()
}

#[test]
fn lockstep_loop_closes_and_equals_the_in_process_loop() {
    let prefix = unique("lock");
    let dir = std::env::temp_dir().join(&prefix);
    std::fs::create_dir_all(&dir).unwrap();
    let (path, sc) = scenario(&dir);

    // The plant side, as plant_sim does it: command subscriber, state publisher.
    let node = services::node("test-plant").unwrap();
    let buf = sc.runtime.logger_buffer;
    let state_s = services::open_state(&node, &prefix, buf).unwrap();
    let cmd_s = services::open_command(&node, &prefix, buf).unwrap();
    let cmd_sub = services::subscriber(&cmd_s, &prefix, Service::Command, LOOP_BUFFER).unwrap();
    let state_pub = services::publisher(&state_s, &prefix, Service::State).unwrap();

    let child = spawn_controller(&path, &prefix, &dir);
    let start = Instant::now();
    while services::peers(&cmd_s).0 == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "controller never came up"
        );
        std::thread::sleep(Duration::from_millis(5));
    }

    // A second controller on the same prefix is refused.
    let second =
        spawn_controller(&path, &prefix, &dir.join("second")).wait(Duration::from_secs(20));
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "stderr: {err}");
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
            .send_copy(PlantState {
                tick: s.tick,
                stamp_ns: 1, // any past CLOCK_MONOTONIC value
                t: s.t,
                q: [s.q.x, s.q.y],
                dq: [s.dq.x, s.dq.y],
                ee: [s.ee.x, s.ee.y],
                ee_vel: [s.ee_vel.x, s.ee_vel.y],
                force: [s.force.x, s.force.y],
                f_n: s.f_n,
                penetration: s.penetration,
                flags: 0,
                reserved: 0,
            })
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
    let out = child.wait(Duration::from_secs(20));
    assert!(
        out.status.success(),
        "controller: {}",
        String::from_utf8_lossy(&out.stderr)
    );

    let want = reference(&sc);
    assert_eq!(got.len(), want.len());
    for (k, (g, w)) in got.iter().zip(&want).enumerate() {
        assert!(
            g[0].to_bits() == w[0].to_bits() && g[1].to_bits() == w[1].to_bits(),
            "tick {k}: process {g:?} != in-process {w:?}"
        );
    }
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("timing.json")).unwrap()).unwrap();
    assert_eq!(timing["timing"]["ticks"], TICKS);
    assert_eq!(timing["timing"]["rejected"], 0);
    assert_eq!(timing["outcome"], "completed");
    assert!(dir.join("timing.hlog").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn controller_without_a_plant_times_out_with_a_clear_message() {
    let prefix = unique("alone");
    let dir = std::env::temp_dir().join(&prefix);
    std::fs::create_dir_all(&dir).unwrap();
    let (path, _) = scenario(&dir);
    let text = std::fs::read_to_string(&path).unwrap() + "\n[runtime]\nstartup_timeout_ms = 300\n";
    std::fs::write(&path, text).unwrap();
    let out = spawn_controller(&path, &prefix, &dir).wait(Duration::from_secs(20));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {err}");
    assert!(err.contains("no valid state for tick 0"), "stderr: {err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_arguments_exit_2() {
    let out = Command::new(env!("CARGO_BIN_EXE_controller"))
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
    let out = Command::new(env!("CARGO_BIN_EXE_controller"))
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
