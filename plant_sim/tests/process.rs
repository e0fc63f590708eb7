//! The `plant_sim` process against a controller peer played by this test:
//! the lockstep handshake and loop (states equal the in-process `Plant` bit for
//! bit, the command each state reports applied included: a loop delay of
//! 1 + `device.command_delay_periods`), the device force limit, the realtime
//! command timeout (safe mode), and SIGTERM. Each test has
//! its own prefix and directory (`test_support::TestEnv`) and kills and reaps
//! every child it starts (`test_support::ChildGuard`).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use nalgebra::Vector2;
use plant_sim::Plant;
use shared::msg::{state_flags, JointCommand, PlantState};
use shared::safety::CommandGuard;
use shared::services::{Ipc, LOOP_BUFFER};
use shared::Scenario;
use test_support::{succeeded, ChildGuard, LoopPeer, TestEnv};

/// passive.toml with `duration_s` and extra `[runtime]` lines; `tables` are
/// further TOML tables appended after them.
fn scenario_with(dir: &Path, duration: f64, runtime: &str, tables: &str) -> (PathBuf, Scenario) {
    let root = env!("CARGO_MANIFEST_DIR");
    let text = std::fs::read_to_string(format!("{root}/../scenarios/passive.toml")).unwrap();
    assert!(text.contains("duration_s = 10.0"));
    let text = text.replace("duration_s = 10.0", &format!("duration_s = {duration}"))
        + "\n[runtime]\n"
        + runtime
        + "\n"
        + tables;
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
    start_plant_with(name, duration, runtime, "", mode)
}

/// [`start_plant`] on [`scenario_with`]`(duration, runtime, tables)`.
fn start_plant_with(
    name: &str,
    duration: f64,
    runtime: &str,
    tables: &str,
    mode: &str,
) -> (TestEnv, Scenario, ChildGuard) {
    let env = TestEnv::new(name);
    let (path, sc) = scenario_with(env.dir.path(), duration, runtime, tables);
    let child = ChildGuard::spawn(
        "plant_sim",
        Command::new(env!("CARGO_BIN_EXE_plant_sim"))
            .args(["--scenario", path.to_str().unwrap()])
            .args(["--prefix", &env.prefix, "--mode", mode]),
    );
    (env, sc, child)
}

/// Answers state `k`: sends the command of tick `k` on `publ` and steps
/// `reference` with its torque.
fn answer(publ: &Publisher<Ipc, JointCommand, ()>, reference: &mut Plant, k: u64) {
    let tau = [0.2 * (k as f64 * 0.01).sin(), -0.1];
    publ.send_copy(JointCommand {
        tick: k,
        tau,
        ..JointCommand::default()
    })
    .unwrap();
    reference.step(Vector2::new(tau[0], tau[1]));
}

/// A state of the lockstep plant on `sub`, within 20 s.
fn next_state(sub: &Subscriber<Ipc, PlantState, ()>, k: u64) -> PlantState {
    let t0 = Instant::now();
    loop {
        if let Some(s) = sub.receive().unwrap() {
            return *s.payload();
        }
        assert!(t0.elapsed() < Duration::from_secs(20), "no state {k}");
        std::thread::yield_now();
    }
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
        let s = next_state(&sub, k);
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
        // No command delay: the command answering state k - 1 produced state k.
        assert_eq!(s.applied(), (k > 0).then_some(1), "tick {k}");
        assert_eq!(r.applied_age(), s.applied(), "tick {k}");
        answer(&publ, &mut reference, k);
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

/// With `device.command_delay_periods = d` the command answering state k is
/// first applied in state k + 1 + d: every state from then on reports
/// `applied_age` 1 + d, the first 1 + d none (zero torque, no command).
#[test]
fn lockstep_states_report_a_loop_delay_of_one_plus_the_command_delay() {
    for d in [1u64, 3] {
        let tables = format!("[device]\ncommand_delay_periods = {d}\n");
        let (env, sc, child) = start_plant_with("pdelay", 0.05, "", &tables, "lockstep");
        let peer = LoopPeer::open("test-ctrl", &env.prefix, sc.runtime.logger_buffer);
        let (sub, publ) = peer.controller_side(LOOP_BUFFER);
        let mut reference = Plant::new(&sc);
        for k in 0..sc.ticks() {
            let s = next_state(&sub, k);
            let want = (k > d).then_some(1 + d as u32);
            assert_eq!(s.applied(), want, "d = {d}, tick {k}");
            assert_eq!(
                reference.sample().to_state(0, 0).applied(),
                want,
                "d = {d}, tick {k}"
            );
            answer(&publ, &mut reference, k);
        }
        succeeded("plant_sim", &child.wait_output(Duration::from_secs(20)));
    }
}

/// Past `safety.device_force_limit_n` the lockstep plant applies its safe
/// torque for the rest of the run, says so once, flags its states
/// `SAFE_MODE` and reports no command applied: the states are the
/// in-process plant's through the same guard, bit for bit.
#[test]
fn past_the_device_force_limit_the_plant_applies_its_safe_torque_for_good() {
    // passive.toml's arm swings down onto its surface, once it is enabled.
    let env = TestEnv::new("pforce");
    let root = env!("CARGO_MANIFEST_DIR");
    let text = std::fs::read_to_string(format!("{root}/../scenarios/passive.toml")).unwrap();
    assert!(text.contains("enabled = false") && text.contains("duration_s = 10.0"));
    let text = text
        .replace("enabled = false", "enabled = true")
        .replace("duration_s = 10.0", "duration_s = 1.0")
        + "\n[safety]\ndevice_force_limit_n = 5.0\n";
    let path = env.dir.path().join("scenario.toml");
    std::fs::write(&path, &text).unwrap();
    let sc = Scenario::parse(&text, "test").unwrap();
    let child = ChildGuard::spawn(
        "plant_sim",
        Command::new(env!("CARGO_BIN_EXE_plant_sim"))
            .args(["--scenario", path.to_str().unwrap()])
            .args(["--prefix", &env.prefix, "--mode", "lockstep"]),
    );
    let peer = LoopPeer::open("test-ctrl", &env.prefix, sc.runtime.logger_buffer);
    let (sub, publ) = peer.controller_side(LOOP_BUFFER);
    let mut reference = Plant::new(&sc);
    let mut guard = CommandGuard::for_scenario(&sc);
    let mut flags = 0;
    for k in 0..sc.ticks() {
        let s = next_state(&sub, k);
        let want = reference.sample().to_state(s.stamp_ns, flags);
        assert_eq!(s.as_bytes(), want.as_bytes(), "tick {k}: {s:?} != {want:?}");
        let c = JointCommand {
            tick: k,
            tau: [0.0, 0.0],
            ..JointCommand::default()
        };
        publ.send_copy(c).unwrap();
        guard.accept(&c, k);
        let r = reference.sample();
        let a = guard.torque(k, [r.dq.x, r.dq.y], r.f_n);
        flags = if a.safe { state_flags::SAFE_MODE } else { 0 };
        reference.step_command(Vector2::new(a.tau[0], a.tau[1]), a.command_tick);
    }
    let out = child.wait_output(Duration::from_secs(20));
    succeeded("plant_sim", &out);
    let trip = guard
        .force_trip()
        .expect("the arm passes 5 N on the surface");
    assert!(trip.tick > 0 && trip.tick + 10 < sc.ticks(), "{trip:?}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let line = format!("plant: {trip}");
    assert_eq!(
        stderr.matches(&line).count(),
        1,
        "once `{line}` in:\n{stderr}"
    );
    assert!(line.contains("> 5 N at tick"), "{line}");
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
        // No command ever came: none is reported applied.
        assert_eq!(s.applied(), None, "tick {i}");
    }
}

#[test]
fn sigterm_while_waiting_stops_cleanly() {
    let (_env, _, child) = start_plant("pterm", 0.2, "", "lockstep");
    std::thread::sleep(Duration::from_millis(300));
    let out = child.terminate(Duration::from_secs(20));
    assert!(String::from_utf8_lossy(&out.stderr).contains("waiting for a controller"));
}
