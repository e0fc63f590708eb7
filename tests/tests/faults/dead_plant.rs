//! The plant dies or is replaced: in realtime and in lockstep the controller
//! commands safe, ends with the safe stop and says why.

use std::path::Path;
use std::time::{Duration, Instant};

use shared::msg::{command_flags as cf, state_flags as sf, JointCommand, PlantState};
use shared::services::Service;
use test_support::{assert_nothing_left, scenario_with, ChildGuard, TestEnv};

use crate::{ends_with_safe_stop, loop_running, outcome_says, serial, start, Spy};

#[test]
fn plant_killed_in_realtime_controller_commands_safe_and_exits_saying_when() {
    let _serial = serial();
    let env = TestEnv::new("plantkillrt");
    let scenario = env.path("scenario.toml");
    let (stale_ticks, lost_ticks) = (3u32, 200u32);
    scenario_with(&scenario, |s| {
        s.timing.duration_s = 60.0;
        s.runtime.stale_ticks = stale_ticks;
        s.runtime.plant_lost_ticks = lost_ticks;
        s.runtime.max_consecutive_misses = Some(0);
    });
    let dir = env.path("run");
    let mut spy = Spy::<JointCommand>::new(&env.prefix, Service::Command);
    let out = ["--out", dir.to_str().unwrap()];
    let (plant, controller) = loop_running(&env, &scenario, "realtime", &out, &mut spy, 500);
    plant.signal(libc::SIGKILL);
    drop(plant); // reaps it
    let (status, err) = controller.wait_status(Duration::from_secs(30));
    spy.drain();
    eprintln!("controller stderr:\n{err}");
    assert_eq!(
        status.code(),
        Some(1),
        "plant lost is a failure exit:\n{err}"
    );
    assert!(
        err.contains("safe stop") && err.contains("plant lost"),
        "the message says what happened:\n{err}"
    );
    assert!(
        err.contains(&format!("no valid state for {lost_ticks} ticks"))
            && err.contains("state tick"),
        "the message says when:\n{err}"
    );

    // On the wire: the last fresh command, at most stale_ticks - 1 holds,
    // then only the safe command (zero torque), ending in SAFE_STOP.
    let cmds = &spy.seen;
    let last_state = cmds.last().expect("commands").tick;
    let answering: Vec<&JointCommand> = cmds.iter().filter(|c| c.tick == last_state).collect();
    let not_safe = answering
        .iter()
        .take_while(|c| c.flags & cf::SAFE == 0)
        .count();
    assert!(
        not_safe <= stale_ticks as usize,
        "stale must be detected within {stale_ticks} ticks: {not_safe} commands before the safe one"
    );
    let safe: Vec<_> = answering
        .iter()
        .filter(|c| c.flags & cf::SAFE != 0)
        .collect();
    assert!(
        safe.len() as u32 >= lost_ticks - stale_ticks,
        "the safe command is published every tick until the limit: {}",
        safe.len()
    );
    assert!(
        safe.iter().all(|c| c.tau == [0.0, 0.0]),
        "zero-torque policy"
    );
    ends_with_safe_stop(cmds);

    // Recorded: the outcome and the stale count in timing.json.
    let timing = outcome_says(&dir, "plant lost");
    assert!(timing["timing"]["stale"].as_u64().unwrap_or(0) >= u64::from(lost_ticks));
    drop(spy);
    assert_nothing_left(&env.prefix);
}

/// How long a restarted plant may take to act on the controller's safe stop
/// before the test stops it.
const GRACE: Duration = Duration::from_secs(3);

#[test]
fn plant_restarted_in_realtime_controller_ends_with_the_safe_stop_saying_a_new_plant_appeared() {
    let _serial = serial();
    let env = TestEnv::new("plantrestart");
    let scenario = env.path("scenario.toml");
    scenario_with(&scenario, |s| {
        s.timing.duration_s = 60.0;
        // Long enough that "plant lost" cannot come first.
        s.runtime.plant_lost_ticks = 20_000;
        s.runtime.max_consecutive_misses = Some(0);
    });
    let dir = env.path("run");
    let mut commands = Spy::<JointCommand>::new(&env.prefix, Service::Command);
    let mut states = Spy::<PlantState>::new(&env.prefix, Service::State);
    let out = ["--out", dir.to_str().unwrap()];
    let (old, controller) = loop_running(&env, &scenario, "realtime", &out, &mut commands, 500);
    old.signal(libc::SIGKILL);
    drop(old);
    // The controller notices the old plant is gone and commands safe.
    assert!(
        commands.until(Duration::from_secs(10), |c| c
            .last()
            .is_some_and(|c| c.flags & cf::SAFE != 0)),
        "no safe command after the plant died"
    );
    states.drain();
    let before = states.seen.len();
    let mut new = start("plant_sim", &env, &scenario, "realtime", &[]);
    let started = Instant::now();
    let mut controller = controller;
    // Drain while they run: a subscriber loses what a gone publisher sent.
    let mut reacted = None;
    while started.elapsed() < Duration::from_secs(30) {
        states.drain();
        commands.drain();
        if reacted.is_none() && controller.try_wait().is_some() {
            reacted = Some(started.elapsed());
        }
        if reacted.is_some_and(|r| new.try_wait().is_some() || started.elapsed() > r + GRACE) {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let (status, err) = controller.wait_status(Duration::from_secs(30));
    eprintln!("controller stderr ({reacted:?} after the new plant was started):\n{err}");
    assert_eq!(status.code(), Some(1), "{err}");
    let want = format!("safe stop: a new plant appeared on `{}/state`", env.prefix);
    assert!(
        err.contains(&want),
        "the message says what happened:\n{err}"
    );
    assert!(
        err.contains("its first state: tick ")
            && err.contains("while this run was at tick ")
            && err.contains("a run does not resume with another plant: start a new run"),
        "the message says when and what to do:\n{err}"
    );
    assert!(!err.contains("plant lost"), "{err}");
    assert!(!err.contains("not after the last accepted tick"), "{err}");
    outcome_says(&dir, "a new plant appeared");

    // The new plant took the SAFE_STOP (addressed to its own state, FINAL),
    // went safe and ended by itself (or, had it missed it, went safe on the
    // command timeout: then it is stopped here).
    let ended_by_itself = new.try_wait().is_some();
    if !ended_by_itself {
        new.signal(libc::SIGTERM);
    }
    let (new_status, new_err) = new.wait_status(Duration::from_secs(30));
    eprintln!("new plant (ended by itself: {ended_by_itself}) stderr:\n{new_err}");
    let want_code = if ended_by_itself { 0 } else { 143 };
    assert_eq!(new_status.code(), Some(want_code), "{new_err}");
    let stop = ends_with_safe_stop(&commands.seen);
    let new_states = &states.seen[before..];
    if let Some(first) = new_states.first() {
        eprintln!(
            "safe stop {:.3} ms after the new plant's first state (tick {})",
            stop.stamp_ns.saturating_sub(first.stamp_ns) as f64 * 1e-6,
            first.tick
        );
    }
    assert!(
        new_states.first().is_some_and(|s| s.tick < 100),
        "the new plant starts again from tick 0: {:?}",
        new_states.first()
    );
    assert!(
        new_states
            .iter()
            .any(|s| (s.tick, s.stamp_ns) == (stop.tick, stop.state_stamp_ns)),
        "the safe stop answers a state of the new plant: {stop:?}"
    );
    assert!(
        new_states
            .last()
            .is_some_and(|s| s.flags & sf::SAFE_MODE != 0),
        "the new plant's last state is in safe mode: {:?}",
        new_states.last()
    );

    drop((commands, states));
    assert_nothing_left(&env.prefix);
}

/// A command spy, then a lockstep plant and controller, once 2000 commands
/// went by.
fn lockstep_loop_running(
    env: &TestEnv,
    scenario: &Path,
) -> (Spy<JointCommand>, ChildGuard, ChildGuard) {
    let mut spy = Spy::<JointCommand>::new(&env.prefix, Service::Command);
    let (plant, controller) = loop_running(env, scenario, "lockstep", &[], &mut spy, 2000);
    (spy, plant, controller)
}

#[test]
fn plant_restarted_in_lockstep_both_stop_saying_a_new_plant_appeared() {
    let _serial = serial();
    let env = TestEnv::new("plantrestartls");
    let scenario = env.path("scenario.toml");
    scenario_with(&scenario, |s| {
        s.timing.duration_s = 3600.0;
        s.runtime.lockstep_timeout_ms = 20_000;
    });
    let (spy, old, controller) = lockstep_loop_running(&env, &scenario);
    old.signal(libc::SIGKILL);
    drop(old);
    let new = start("plant_sim", &env, &scenario, "lockstep", &[]);
    let (status, err) = controller.wait_status(Duration::from_secs(30));
    eprintln!("controller stderr:\n{err}");
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains("a new plant appeared")
            && err.contains("its first state: tick 0")
            && err.contains("start a new run"),
        "{err}"
    );
    // The SAFE_STOP answers the new plant's state 0: it takes it and stops.
    let (new_status, new_err) = new.wait_status(Duration::from_secs(30));
    eprintln!("new plant stderr:\n{new_err}");
    assert_eq!(new_status.code(), Some(1), "{new_err}");
    assert!(
        new_err.contains("the controller commanded a safe stop at tick 0"),
        "{new_err}"
    );
    drop(spy);
    assert_nothing_left(&env.prefix);
}

#[test]
fn plant_killed_in_lockstep_controller_commands_safe_stop_and_exits_saying_when() {
    let _serial = serial();
    let env = TestEnv::new("plantkillls");
    let scenario = env.path("scenario.toml");
    scenario_with(&scenario, |s| {
        s.timing.duration_s = 3600.0;
        s.runtime.lockstep_timeout_ms = 300;
    });
    let (mut spy, plant, controller) = lockstep_loop_running(&env, &scenario);
    plant.signal(libc::SIGKILL);
    let killed = Instant::now();
    drop(plant);
    let (status, err) = controller.wait_status(Duration::from_secs(30));
    let reacted = killed.elapsed();
    spy.drain();
    eprintln!("controller stderr (after {reacted:?}):\n{err}");
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains("no valid state for tick") && err.contains("within 300 ms"),
        "the message says what and when:\n{err}"
    );
    ends_with_safe_stop(&spy.seen);
    assert!(
        reacted < Duration::from_secs(10),
        "no hang: {reacted:?} for a 300 ms timeout"
    );
    drop(spy);
    assert_nothing_left(&env.prefix);
}
