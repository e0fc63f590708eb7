//! The plant dies or is replaced: in realtime and in lockstep the controller
//! commands safe, ends with the safe stop and says why.

use std::time::{Duration, Instant};

use shared::msg::{command_flags as cf, state_flags as sf, JointCommand, PlantState};
use test_support::{assert_nothing_left, pid_state, wait_until};

use crate::{
    case, ends_with_safe_stop, lockstep_case, lockstep_loop_running, loop_running, outcome_says,
    start, Spy,
};

#[test]
fn plant_killed_in_realtime_controller_commands_safe_and_exits_saying_when() {
    let (stale_ticks, lost_ticks) = (3u32, 200u32);
    let c = case("plantkillrt", |s| {
        s.timing.duration_s = 60.0;
        s.runtime.stale_ticks = stale_ticks;
        s.runtime.plant_lost_ticks = lost_ticks;
        s.runtime.max_consecutive_misses = Some(0);
    });
    let (env, dir) = (&c.env, c.env.path("run"));
    let mut spy = Spy::<JointCommand>::new(&env.prefix);
    let out = ["--out", dir.to_str().unwrap()];
    let (plant, controller) = loop_running(env, &c.scenario, "realtime", &out, &mut spy, 500);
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
    let c = case("plantrestart", |s| {
        // Long enough that neither the end of the run nor "plant lost" can
        // come first, however long the controller is held stopped below.
        s.timing.duration_s = 600.0;
        s.runtime.plant_lost_ticks = 1_000_000;
        s.runtime.max_consecutive_misses = Some(0);
        // And the new plant never goes safe on its own command timeout while
        // the controller is held: only the controller's SAFE_STOP can put it
        // in safe mode, which the last assertion checks.
        s.runtime.command_timeout_ticks = 1_000_000;
    });
    let (env, scenario, dir) = (&c.env, &c.scenario, c.env.path("run"));
    let mut commands = Spy::<JointCommand>::new(&env.prefix);
    let mut states = Spy::<PlantState>::new(&env.prefix);
    let out = ["--out", dir.to_str().unwrap()];
    let (old, mut controller) = loop_running(env, scenario, "realtime", &out, &mut commands, 500);
    old.signal(libc::SIGKILL);
    drop(old);
    // The controller notices the old plant is gone and commands safe.
    commands.wait_for(
        Duration::from_secs(10),
        "no safe command after the plant died",
        |c| c.last().is_some_and(|c| c.flags & cf::SAFE != 0),
    );
    // The race this test once lost: the spy must receive from the new
    // plant's publisher while it exists (a subscriber that had not yet
    // connected to a publisher loses what it sent once it is gone), and,
    // left alone, the new plant lives a few milliseconds (its first state,
    // the controller's safe stop, its exit), which a loaded machine can spend
    // without running this test at all. So the controller is held stopped
    // until the spy has seen a state of the new plant (a condition, with a
    // generous deadline); let go, it finds the new plant's states waiting, as
    // after any stall, and the run ends as it would have.
    controller.signal(libc::SIGSTOP);
    let cpid = controller.pid();
    assert!(
        wait_until(Duration::from_secs(10), || pid_state(cpid) == Some('T')),
        "the controller did not stop: {:?}",
        pid_state(cpid)
    );
    states.drain();
    let before = states.seen.len();
    let mut new = start("plant_sim", env, scenario, "realtime", &[]);
    states.wait_for(
        Duration::from_secs(60),
        "the spy saw no state of the new plant",
        |s| s.len() > before,
    );
    controller.signal(libc::SIGCONT);
    let started = Instant::now();
    // Drain while they run, so that nothing waits on a full buffer.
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
    eprintln!("controller stderr ({reacted:?} after it was let go):\n{err}");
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
    // went safe and ended by itself (or, had it missed it, stayed safe on the
    // command timeout: then it is stopped here).
    let ended_by_itself = new.try_wait().is_some();
    states.drain();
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

#[test]
fn plant_restarted_in_lockstep_both_stop_saying_a_new_plant_appeared() {
    let c = lockstep_case("plantrestartls", 20_000);
    let (env, scenario) = (&c.env, &c.scenario);
    let (spy, old, controller) = lockstep_loop_running::<JointCommand>(env, scenario);
    old.signal(libc::SIGKILL);
    drop(old);
    let new = start("plant_sim", env, scenario, "lockstep", &[]);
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
    assert_nothing_left(&c.env.prefix);
}

#[test]
fn plant_killed_in_lockstep_controller_commands_safe_stop_and_exits_saying_when() {
    let c = lockstep_case("plantkillls", 300);
    let (mut spy, plant, controller) = lockstep_loop_running::<JointCommand>(&c.env, &c.scenario);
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
    assert_nothing_left(&c.env.prefix);
}
