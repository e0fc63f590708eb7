//! The `plant_sim` process against a controller peer played by this test:
//! the lockstep handshake and loop (states equal the in-process `Plant` bit for
//! bit), the realtime command timeout (safe mode), and SIGTERM. Each test has
//! its own prefix and directory (`test_support::TestEnv`) and kills and reaps
//! every child it starts (`test_support::ChildGuard`).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use nalgebra::Vector2;
use plant_sim::Plant;
use shared::msg::{state_flags, JointCommand, PlantState};
use shared::services::LOOP_BUFFER;
use shared::Scenario;
use test_support::{succeeded, ChildGuard, LoopPeer, TestEnv};

/// passive.toml with `duration_s` and extra `[runtime]` lines.
fn scenario(dir: &Path, duration: f64, runtime: &str) -> (PathBuf, Scenario) {
    let root = env!("CARGO_MANIFEST_DIR");
    let text = std::fs::read_to_string(format!("{root}/../scenarios/passive.toml")).unwrap();
    assert!(text.contains("duration_s = 10.0"));
    let text = text.replace("duration_s = 10.0", &format!("duration_s = {duration}"))
        + "\n[runtime]\n"
        + runtime;
    let path = dir.join("scenario.toml");
    std::fs::write(&path, &text).unwrap();
    (path, Scenario::parse(&text, "test").unwrap())
}

/// A `plant_sim --mode mode` on [`scenario`]`(duration, runtime)`, under a
/// prefix and folder of its own (`TestEnv`, held by the test to the end).
fn start_plant(
    name: &str,
    duration: f64,
    runtime: &str,
    mode: &str,
) -> (TestEnv, Scenario, ChildGuard) {
    let env = TestEnv::new(name);
    let (path, sc) = scenario(env.dir.path(), duration, runtime);
    let child = ChildGuard::spawn(
        "plant_sim",
        Command::new(env!("CARGO_BIN_EXE_plant_sim"))
            .args(["--scenario", path.to_str().unwrap()])
            .args(["--prefix", &env.prefix, "--mode", mode]),
    );
    (env, sc, child)
}

fn tau_for(k: u64) -> [f64; 2] {
    [0.2 * (k as f64 * 0.01).sin(), -0.1]
}

#[test]
fn lockstep_states_equal_the_in_process_plant() {
    let (env, sc, child) = start_plant("plock", 0.5, "", "lockstep");
    let prefix = env.prefix.clone();

    // The controller side, in handshake order: state subscriber, command publisher last.
    let peer = LoopPeer::open("test-ctrl", &prefix, sc.runtime.logger_buffer);
    let (sub, publ) = peer.controller_side(LOOP_BUFFER);

    let mut reference = Plant::new(&sc);
    for k in 0..sc.ticks() {
        let t0 = Instant::now();
        let s: PlantState = loop {
            if let Some(s) = sub.receive().unwrap() {
                break *s.payload();
            }
            assert!(t0.elapsed() < Duration::from_secs(20), "no state {k}");
            std::thread::yield_now();
        };
        let r = reference.sample();
        assert_eq!(s.tick, k);
        assert_eq!(s.t.to_bits(), r.t.to_bits());
        for (a, b) in [(s.q, r.q), (s.dq, r.dq), (s.ee, r.ee)] {
            assert_eq!(
                (a[0].to_bits(), a[1].to_bits()),
                (b.x.to_bits(), b.y.to_bits()),
                "tick {k}"
            );
        }
        let tau = tau_for(k);
        publ.send_copy(JointCommand {
            tick: k,
            tau,
            ..JointCommand::default()
        })
        .unwrap();
        reference.step(Vector2::new(tau[0], tau[1]));
    }
    let stdout = succeeded("plant_sim", &child.wait_output(Duration::from_secs(20)));
    assert!(
        stdout.contains("500 states published, 500 commands applied"),
        "{stdout}"
    );
    // One turnaround per applied command that has a state after it.
    let line = stdout
        .lines()
        .find(|l| l.starts_with("plant: turnaround_ns p50="))
        .unwrap_or_else(|| panic!("no turnaround line: {stdout}"));
    assert!(line.ends_with(" count=499"), "{line}");
}

#[test]
fn realtime_plant_goes_safe_without_commands_and_ends() {
    let runtime = "command_timeout_ticks = 5\nlock_memory = false\n";
    let (env, sc, child) = start_plant("psafe", 0.2, runtime, "realtime");
    let prefix = env.prefix.clone();
    let peer = LoopPeer::open("test-silent", &prefix, sc.runtime.logger_buffer_for(false));
    let (sub, _silent) = peer.controller_side(1024);

    let mut states = Vec::new();
    let t0 = Instant::now();
    while states.len() < 205 && t0.elapsed() < Duration::from_secs(20) {
        while let Some(s) = sub.receive().unwrap() {
            states.push(*s.payload());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    succeeded("plant_sim", &child.wait_output(Duration::from_secs(20)));
    while let Some(s) = sub.receive().unwrap() {
        states.push(*s.payload());
    }
    // ticks + timeout states, consecutive ticks, safe from tick 6 on
    assert_eq!(states.len(), 205, "states received");
    for (i, s) in states.iter().enumerate() {
        assert_eq!(s.tick, i as u64);
        let safe = s.flags & state_flags::SAFE_MODE != 0;
        assert_eq!(safe, i > 5, "tick {i} flags {:#x}", s.flags);
    }
}

#[test]
fn sigterm_while_waiting_stops_cleanly() {
    let (_env, _, child) = start_plant("pterm", 0.2, "", "lockstep");
    std::thread::sleep(Duration::from_millis(300));
    let out = child.terminate(Duration::from_secs(20));
    assert!(String::from_utf8_lossy(&out.stderr).contains("waiting for a controller"));
}
