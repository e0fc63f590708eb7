//! Faults a peer or a user can cause, each ending in a defined outcome
//! (issue 6): a killed plant, controller, logger or launcher; an overloaded
//! machine; bad samples on the wire; a peer of another contract version;
//! a process of another user.
//!
//! The test plays the missing side itself through iceoryx2 ports under the
//! test's own prefix (a "spy" subscriber, a fake plant or a fake
//! controller), so it sees exactly what crossed the wire. Realtime tests run
//! one at a time ([`serial`]): the machine has two cores and the overload
//! test takes both. Every test checks that nothing of its prefix is left.

use std::fmt::Debug;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeValue};
use shared::msg::{
    command_flags as cf, state_flags as sf, telemetry_flags as tf, JointCommand, PlantState,
    Telemetry,
};
use shared::services::{self, Factory, Ipc, Service};
use tests::{
    assert_nothing_left, bin, leftover_services, nodes_of_pid, pid_alive, pids_with_arg, run,
    scenario_with, short_scenario, wait_until, ChildGuard, TestEnv,
};

/// Receive buffer of the test's spies (the services' maximum).
const SPY_BUFFER: usize = 16_384;

/// One fault test at a time: realtime figures mean nothing when two runs
/// share two cores, and the overload test takes both.
fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: valid out-pointer; CLOCK_MONOTONIC exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Starts one of the three processes under the test's prefix.
fn start(name: &str, env: &TestEnv, scenario: &Path, mode: &str, extra: &[&str]) -> ChildGuard {
    let mut cmd = Command::new(bin(name));
    cmd.arg("--scenario")
        .arg(scenario)
        .args(["--prefix", &env.prefix, "--mode", mode])
        .args(extra);
    ChildGuard::spawn(name, &mut cmd)
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

/// A node of the test with one subscriber on one service.
struct Spy<T: Debug + ZeroCopySend + Copy + 'static> {
    sub: Subscriber<Ipc, T, ()>,
    factory: Factory<T>,
    seen: Vec<T>,
    _node: Node<Ipc>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Spy<T> {
    fn new(prefix: &str, service: Service) -> Self {
        let node = services::node("fault-spy").expect("spy node");
        let factory =
            services::open_observer::<T>(&node, prefix, service, SPY_BUFFER).expect("open");
        let buffer = services::max_buffer(&factory);
        let sub = services::subscriber(&factory, prefix, service, buffer).expect("subscriber");
        Self {
            sub,
            factory,
            seen: Vec::new(),
            _node: node,
        }
    }

    /// Takes everything waiting; returns how many arrived.
    fn drain(&mut self) -> usize {
        let before = self.seen.len();
        while let Ok(Some(s)) = self.sub.receive() {
            self.seen.push(*s.payload());
        }
        self.seen.len() - before
    }

    /// Drains until `cond` holds on what was seen (or the timeout).
    fn until(&mut self, timeout: Duration, mut cond: impl FnMut(&[T]) -> bool) -> bool {
        let start = Instant::now();
        loop {
            self.drain();
            if cond(&self.seen) {
                return true;
            }
            if start.elapsed() > timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    fn publishers(&self) -> usize {
        services::peers(&self.factory).0
    }
}

// ---------------------------------------------------------------- the plant dies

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
        s.runtime.max_consecutive_misses = 0;
    });
    let dir = env.path("run");
    let mut spy = Spy::<JointCommand>::new(&env.prefix, Service::Command);
    let plant = start("plant_sim", &env, &scenario, "realtime", &[]);
    let controller = start(
        "controller",
        &env,
        &scenario,
        "realtime",
        &["--out", dir.to_str().unwrap()],
    );
    assert!(
        spy.until(Duration::from_secs(30), |c| c.len() > 500),
        "the loop did not start"
    );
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
    let last = cmds.last().unwrap();
    assert!(
        last.flags & cf::SAFE_STOP != 0,
        "the last command is the safe stop"
    );

    // Recorded: the outcome and the stale count in timing.json.
    let timing = json(&dir.join("timing.json"));
    assert!(
        timing["outcome"]
            .as_str()
            .unwrap_or("")
            .contains("plant lost"),
        "{timing}"
    );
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
        s.runtime.max_consecutive_misses = 0;
    });
    let dir = env.path("run");
    let mut commands = Spy::<JointCommand>::new(&env.prefix, Service::Command);
    let mut states = Spy::<PlantState>::new(&env.prefix, Service::State);
    let old = start("plant_sim", &env, &scenario, "realtime", &[]);
    let controller = start(
        "controller",
        &env,
        &scenario,
        "realtime",
        &["--out", dir.to_str().unwrap()],
    );
    assert!(
        commands.until(Duration::from_secs(30), |c| c.len() > 500),
        "the loop did not start"
    );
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
    let timing = json(&dir.join("timing.json"));
    assert!(
        timing["outcome"]
            .as_str()
            .unwrap_or("")
            .contains("a new plant appeared"),
        "{timing}"
    );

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
    let stop = commands.seen.last().expect("commands");
    assert!(stop.flags & cf::SAFE_STOP != 0, "{stop:?}");
    assert_eq!(stop.tau, [0.0, 0.0], "zero-torque policy");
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
    let plant = start("plant_sim", env, scenario, "lockstep", &[]);
    let controller = start("controller", env, scenario, "lockstep", &[]);
    assert!(
        spy.until(Duration::from_secs(30), |c| c.len() > 2000),
        "the loop did not start"
    );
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
    let last = spy.seen.last().expect("commands");
    assert!(last.flags & cf::SAFE_STOP != 0, "safe stop last: {last:?}");
    assert_eq!(last.tau, [0.0, 0.0], "zero-torque policy");
    assert!(
        reacted < Duration::from_secs(10),
        "no hang: {reacted:?} for a 300 ms timeout"
    );
    drop(spy);
    assert_nothing_left(&env.prefix);
}

// ----------------------------------------------------------- the controller dies

#[test]
fn controller_killed_plant_goes_safe_keeps_publishing_and_a_new_controller_takes_over() {
    let _serial = serial();
    let env = TestEnv::new("ctrlkill");
    let scenario = env.path("scenario.toml");
    let timeout_ticks = 20u32;
    scenario_with(&scenario, |s| {
        s.timing.duration_s = 120.0;
        s.runtime.command_timeout_ticks = timeout_ticks;
        s.runtime.max_consecutive_misses = 0;
        s.runtime.plant_lost_ticks = 100_000;
    });
    let mut spy = Spy::<PlantState>::new(&env.prefix, Service::State);
    let plant = start("plant_sim", &env, &scenario, "realtime", &[]);
    let first = start("controller", &env, &scenario, "realtime", &[]);
    assert!(
        spy.until(Duration::from_secs(30), |s| s.len() > 500),
        "the loop did not start"
    );
    assert!(
        spy.seen
            .iter()
            .rev()
            .take(100)
            .all(|s| s.flags & sf::SAFE_MODE == 0),
        "no safe mode while the controller runs"
    );
    first.signal(libc::SIGKILL);
    spy.drain();
    let kill_tick = spy.seen.last().unwrap().tick;
    drop(first);

    assert!(
        spy.until(Duration::from_secs(10), |s| s
            .iter()
            .any(|x| x.flags & sf::SAFE_MODE != 0)),
        "the plant did not enter its safe behaviour"
    );
    let safe_from = spy
        .seen
        .iter()
        .find(|x| x.flags & sf::SAFE_MODE != 0)
        .unwrap()
        .tick;
    eprintln!("controller killed near plant tick {kill_tick}, safe mode from tick {safe_from}");
    assert!(
        safe_from <= kill_tick + u64::from(timeout_ticks) + 50,
        "the command timeout is {timeout_ticks} ticks: killed near {kill_tick}, safe from {safe_from}"
    );
    // It keeps publishing, with finite values, damped.
    let n = spy.seen.len();
    assert!(
        spy.until(Duration::from_secs(10), |s| s.len() > n + 300),
        "the plant stopped publishing"
    );
    assert!(spy.seen.iter().all(PlantState::is_finite));

    // A restarted controller takes over: states leave safe mode.
    let second = start("controller", &env, &scenario, "realtime", &[]);
    let mark = spy.seen.len();
    let took_over = spy.until(Duration::from_secs(30), |s| {
        s.len() > mark
            && s[mark..]
                .iter()
                .rev()
                .take(200)
                .filter(|x| x.flags & sf::SAFE_MODE == 0)
                .count()
                >= 200
    });
    let mut second = second;
    assert!(
        took_over,
        "the restarted controller did not take over (alive: {})",
        second.try_wait().is_none()
    );
    second.signal(libc::SIGTERM);
    let (status, err) = second.wait_status(Duration::from_secs(20));
    assert_eq!(status.code(), Some(143), "SIGTERM exit:\n{err}");
    plant.signal(libc::SIGTERM);
    let out = plant.wait_output(Duration::from_secs(20));
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("plant: {stdout}");
    assert!(stdout.contains("ticks in safe mode"), "{stdout}");
    drop(spy);
    assert_nothing_left(&env.prefix);
}

#[test]
fn controller_killed_in_lockstep_plant_stops_saying_when() {
    let _serial = serial();
    let env = TestEnv::new("ctrlkillls");
    let scenario = env.path("scenario.toml");
    scenario_with(&scenario, |s| {
        s.timing.duration_s = 3600.0;
        s.runtime.lockstep_timeout_ms = 300;
    });
    let mut spy = Spy::<PlantState>::new(&env.prefix, Service::State);
    let plant = start("plant_sim", &env, &scenario, "lockstep", &[]);
    let controller = start("controller", &env, &scenario, "lockstep", &[]);
    assert!(
        spy.until(Duration::from_secs(30), |s| s.len() > 2000),
        "the loop did not start"
    );
    controller.signal(libc::SIGKILL);
    drop(controller);
    let (status, err) = plant.wait_status(Duration::from_secs(30));
    eprintln!("plant stderr:\n{err}");
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains("no command for tick") && err.contains("within 300 ms"),
        "the message says what and when:\n{err}"
    );
    drop(spy);
    assert_nothing_left(&env.prefix);
}

// --------------------------------------------------------------- the logger dies

#[test]
fn logger_killed_loop_does_not_notice_and_a_restarted_logger_records_the_gap() {
    let _serial = serial();
    let env = TestEnv::new("loggerkill");
    let scenario = env.path("scenario.toml");
    let ticks = scenario_with(&scenario, |s| {
        s.timing.duration_s = 5.0;
        s.runtime.max_consecutive_misses = 0;
    });
    let (a, b, c) = (env.path("logger-a"), env.path("logger-b"), env.path("ctrl"));
    for d in [&a, &b, &c] {
        std::fs::create_dir_all(d).unwrap();
    }
    let logger_a = start(
        "logger",
        &env,
        &scenario,
        "realtime",
        &["--out", a.to_str().unwrap()],
    );
    assert!(
        wait_until(Duration::from_secs(20), || leftover_services(&env.prefix)
            .len()
            == 3),
        "the logger did not open its services"
    );
    let plant = start(
        "plant_sim",
        &env,
        &scenario,
        "realtime",
        &["--wait-subscribers", "2"],
    );
    let controller = start(
        "controller",
        &env,
        &scenario,
        "realtime",
        &["--out", c.to_str().unwrap()],
    );
    std::thread::sleep(Duration::from_millis(1500));
    logger_a.signal(libc::SIGKILL);
    drop(logger_a);
    std::thread::sleep(Duration::from_millis(500));
    let logger_b = start(
        "logger",
        &env,
        &scenario,
        "realtime",
        &["--out", b.to_str().unwrap()],
    );

    let (cs, cerr) = controller.wait_status(Duration::from_secs(60));
    assert!(
        cs.success(),
        "the loop noticed the logger's death ({cs}):\n{cerr}"
    );
    let (ps, perr) = plant.wait_status(Duration::from_secs(30));
    assert!(ps.success(), "plant ({ps}):\n{perr}");
    let (ls, lerr) = logger_b.wait_status(Duration::from_secs(30));
    assert!(ls.success(), "restarted logger ({ls}):\n{lerr}");

    let timing = json(&c.join("timing.json"));
    let misses = timing["timing"]["misses"].as_u64().unwrap();
    eprintln!(
        "misses {misses} of {ticks}, lateness {}",
        timing["timing"]["lateness_ns"]
    );
    assert_eq!(
        timing["timing"]["ticks"].as_u64(),
        Some(ticks),
        "every tick ran"
    );
    assert!(
        misses * 20 < ticks,
        "misses stay a small fraction: {misses} of {ticks}"
    );

    let log = json(&b.join("log.json"));
    let logged = log["ticks_logged"].as_u64().unwrap();
    let lost = log["ticks_lost"].as_u64().unwrap();
    assert_eq!(logged + lost, ticks, "{log}");
    assert_eq!(log["end"], "last-tick", "{log}");
    let gap = &log["gaps"][0];
    assert_eq!(gap["first_tick"], 0, "{log}");
    assert!(
        gap["count"].as_u64().unwrap() >= 1000,
        "the ticks before the restart (incl. the dead time) are a gap: {log}"
    );
    assert!(logged >= 1000, "the restarted logger resumed: {log}");
    let gaps = std::fs::read_to_string(b.join("gaps.csv")).unwrap();
    assert!(
        gaps.lines().nth(1).is_some_and(|l| l.starts_with("0,")),
        "{gaps}"
    );
    assert_nothing_left(&env.prefix);
}

/// iceoryx2 updates a publisher's connections inside `send` when a
/// subscriber joins or leaves: measure what that costs one `send`.
#[test]
fn cost_of_a_subscriber_joining_or_leaving_is_measured() {
    let _serial = serial();
    let mut report = String::new();
    // The cost of a leave is iceoryx2 walking the leaving connection's list of
    // the publisher's samples, so it grows with the service's largest receive
    // buffer (which sizes the data segment), not with the leaver's own buffer.
    for service_max in [256, 2_048, SPY_BUFFER] {
        let env = TestEnv::new(&format!("joincost{service_max}"));
        let node = services::node("fault-pub").unwrap();
        let factory = services::open_telemetry(&node, &env.prefix, service_max).unwrap();
        let publisher: Publisher<Ipc, Telemetry, ()> =
            services::publisher(&factory, &env.prefix, Service::Telemetry).unwrap();
        let other = services::node("fault-sub").unwrap();
        let other_factory = services::open_telemetry(&other, &env.prefix, service_max).unwrap();
        let keep =
            services::subscriber(&other_factory, &env.prefix, Service::Telemetry, 2).unwrap();
        for joiner_buffer in [2, service_max] {
            let time_send = || {
                let t0 = now_ns();
                publisher.send_copy(Telemetry::default()).unwrap();
                now_ns() - t0
            };
            let mut steady = Vec::new();
            let mut join = Vec::new();
            let mut leave = Vec::new();
            // What the loops do (`runtime.connection_lead_ns`): update the
            // connections before the tick, then the tick's send.
            let mut update = Vec::new();
            let mut send_after_update = Vec::new();
            for _ in 0..30 {
                let sub = services::subscriber(
                    &other_factory,
                    &env.prefix,
                    Service::Telemetry,
                    joiner_buffer,
                )
                .unwrap();
                publisher.send_copy(Telemetry::default()).unwrap();
                drop(sub);
                let t0 = now_ns();
                publisher.update_connections().unwrap();
                update.push(now_ns() - t0);
                send_after_update.push(time_send());
                while keep.receive().ok().flatten().is_some() {}
            }
            for _ in 0..30 {
                for _ in 0..50 {
                    steady.push(time_send());
                    while keep.receive().ok().flatten().is_some() {}
                }
                let sub = services::subscriber(
                    &other_factory,
                    &env.prefix,
                    Service::Telemetry,
                    joiner_buffer,
                )
                .unwrap();
                join.push(time_send());
                drop(sub);
                leave.push(time_send());
            }
            let med = |v: &mut Vec<u64>| {
                v.sort_unstable();
                (v[v.len() / 2], v[v.len() - 1])
            };
            let (s50, smax) = med(&mut steady);
            let (j50, jmax) = med(&mut join);
            let (l50, lmax) = med(&mut leave);
            let (u50, umax) = med(&mut update);
            let (a50, amax) = med(&mut send_after_update);
            let line = format!(
                "service max buffer {service_max}, subscriber buffer {joiner_buffer}: send() steady p50 {s50} ns max {smax} ns; first send after a subscriber joins p50 {j50} ns max {jmax} ns; after one leaves p50 {l50} ns max {lmax} ns; with update_connections() first: update p50 {u50} ns max {umax} ns, then send p50 {a50} ns max {amax} ns"
            );
            eprintln!("{line}");
            report.push_str(&line);
            report.push('\n');
            assert_eq!(join.len(), 30);
            assert_eq!(leave.len(), 30);
            assert_eq!(send_after_update.len(), 30);
        }
        drop((keep, other_factory, other, publisher, factory, node));
        assert_nothing_left(&env.prefix);
    }
    std::fs::write(std::env::temp_dir().join("fnnpid-join-cost.txt"), report).ok();
}

// ------------------------------------------------------------- the launcher dies

fn launcher(env: &TestEnv, scenario: &Path, mode: &str, dir: &Path) -> ChildGuard {
    let mut cmd = Command::new(bin("fnnpid"));
    cmd.args(["run", "--mode", mode, "--scenario"])
        .arg(scenario)
        .arg("--out")
        .arg(dir)
        .args(["--prefix", &env.prefix]);
    ChildGuard::spawn("fnnpid run", &mut cmd)
}

fn children_of(env: &TestEnv, launcher_pid: u32) -> Vec<u32> {
    pids_with_arg(&env.prefix)
        .into_iter()
        .filter(|p| *p != launcher_pid)
        .collect()
}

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

// ---------------------------------------------------------------------- overload

/// Spins a SCHED_FIFO thread of priority `prio` on every CPU for `dur`.
/// Returns false when the scheduler refuses (not root).
fn cpu_hog(prio: i32, dur: Duration) -> bool {
    let cpus = std::thread::available_parallelism().map_or(2, |n| n.get());
    let (tx, rx) = std::sync::mpsc::channel();
    let mut hogs = Vec::new();
    for cpu in 0..cpus {
        let tx = tx.clone();
        hogs.push(std::thread::spawn(move || {
            // SAFETY: plain syscalls on this thread with initialised arguments.
            let ok = unsafe {
                let mut set: libc::cpu_set_t = std::mem::zeroed();
                libc::CPU_SET(cpu, &mut set);
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
                let p = libc::sched_param {
                    sched_priority: prio,
                };
                libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) == 0
            };
            let _ = tx.send(ok);
            if !ok {
                return;
            }
            let end = now_ns() + dur.as_nanos() as u64;
            while now_ns() < end {
                std::hint::spin_loop();
            }
        }));
    }
    drop(tx);
    let granted = rx.iter().all(|ok| ok);
    for h in hogs {
        let _ = h.join();
    }
    granted
}

#[test]
fn overload_on_both_cores_counts_misses_and_triggers_the_safe_stop() {
    let _serial = serial();
    let env = TestEnv::new("overload");
    let scenario = env.path("scenario.toml");
    let limit = 10u32;
    let mut prio = 80;
    scenario_with(&scenario, |s| {
        s.timing.duration_s = 30.0;
        s.runtime.max_consecutive_misses = limit;
        prio = i32::from(s.runtime.priority);
    });
    let dir = env.path("run");
    let l = launcher(&env, &scenario, "realtime", &dir);
    let lpid = l.pid();
    assert!(
        wait_until(Duration::from_secs(30), || children_of(&env, lpid).len()
            == 3),
        "three children did not start"
    );
    std::thread::sleep(Duration::from_millis(1500));
    let hog = Duration::from_millis(400);
    if !cpu_hog((prio + 10).min(99), hog) {
        eprintln!("skipped: SCHED_FIFO refused to this test (not root); cannot out-prioritise the controller");
        drop(l);
        return;
    }
    let (status, err) = l.wait_status(Duration::from_secs(60));
    eprintln!("fnnpid run stderr:\n{err}");
    assert_eq!(
        status.code(),
        Some(1),
        "the safe stop ends the run with a failure"
    );
    assert!(
        err.contains("consecutive deadline misses")
            && err.contains("runtime.max_consecutive_misses"),
        "the launcher says what happened:\n{err}"
    );
    assert!(!err.contains("panicked"), "no crash:\n{err}");
    let summary = json(&dir.join("summary.json"));
    let t = &summary["timing"];
    eprintln!("timing: {t}");
    assert!(t["misses"].as_u64().unwrap() >= u64::from(limit), "{t}");
    assert!(
        t["max_consecutive_misses"].as_u64().unwrap() >= u64::from(limit),
        "{t}"
    );
    assert!(
        t["ticks"].as_u64().unwrap() < 30_000,
        "the run stopped early: {t}"
    );
    let timing = json(&dir.join("timing.json"));
    assert!(
        timing["outcome"]
            .as_str()
            .unwrap_or("")
            .contains("consecutive deadline misses"),
        "{timing}"
    );
    assert_nothing_left(&env.prefix);
}

// ------------------------------------------------------ bad samples on the wire

/// What the fake plant sends.
#[derive(Clone, Copy, Debug)]
enum Sample {
    Good(u64),
    Nan(u64),
    Inf(u64),
    Backwards(u64),
    Repeat(u64),
    Jump(u64),
    Future(u64),
    Force(u64),
}

fn good_state(tick: u64, period: f64) -> PlantState {
    let x = tick as f64;
    let q = [
        1.022_446_879_332_045_8 + 1e-3 * (0.1 * x).sin(),
        -1.807_371_937_640_439_8,
    ];
    let f_n = 5.0 + 0.05 * x;
    PlantState {
        tick,
        stamp_ns: now_ns(),
        t: x * period,
        q,
        dq: [1e-2 * (0.1 * x).cos(), 0.0],
        ee: [0.7, 0.4],
        ee_vel: [0.0, 0.0],
        force: [0.0, f_n],
        f_n,
        penetration: f_n / 1e4,
        flags: 0,
        reserved: 0,
    }
}

impl Sample {
    fn state(self, period: f64) -> PlantState {
        match self {
            Sample::Good(k) => good_state(k, period),
            Sample::Nan(k) => PlantState {
                q: [f64::NAN, 0.0],
                ..good_state(k, period)
            },
            Sample::Inf(k) => PlantState {
                f_n: f64::INFINITY,
                ..good_state(k, period)
            },
            Sample::Backwards(k) => good_state(k - 3, period),
            Sample::Repeat(k) => good_state(k - 1, period),
            Sample::Jump(k) => good_state(k + 1_000_000, period),
            Sample::Future(k) => PlantState {
                stamp_ns: now_ns() + 1_000_000_000,
                ..good_state(k, period)
            },
            Sample::Force(k) => PlantState {
                force: [0.0, 5_000.0],
                f_n: 5_000.0,
                ..good_state(k, period)
            },
        }
    }

    fn is_good(self) -> bool {
        matches!(self, Sample::Good(_))
    }
}

/// Period of the fake plant's scenarios (s). A triggered controller takes a
/// state more than half a period late as stale: this period leaves the test's
/// thread 100 ms on this shared machine to send the next one.
const FAKE_PERIOD: f64 = 0.2;

/// The test playing the plant for a controller process: it publishes crafted
/// states and reads the controller's commands and telemetry.
struct FakePlant {
    state: Publisher<Ipc, PlantState, ()>,
    commands: Subscriber<Ipc, JointCommand, ()>,
    telemetry: Subscriber<Ipc, Telemetry, ()>,
    controller: Option<ChildGuard>,
    state_f: Factory<PlantState>,
    telemetry_f: Factory<Telemetry>,
    command_f: Factory<JointCommand>,
    node: Node<Ipc>,
    env: TestEnv,
    /// Ticks of the scenario.
    ticks: u64,
    /// Telemetry received so far (read while waiting for commands: what a
    /// publisher sent is lost to its subscribers once it is gone).
    telemetry_seen: std::cell::RefCell<Vec<Telemetry>>,
}

impl FakePlant {
    /// Starts a controller in `mode` on a scenario of period [`FAKE_PERIOD`]
    /// changed by `edit`, and waits until it is up.
    fn start(
        name: &str,
        mode: &str,
        edit: impl FnOnce(&mut shared::scenario::ScenarioSpec),
    ) -> Self {
        let env = TestEnv::new(name);
        let scenario = env.path("scenario.toml");
        let ticks = scenario_with(&scenario, |s| {
            s.timing.period_s = FAKE_PERIOD;
            s.timing.substeps = 50; // a stable RK4 step (scenario rule)
            s.timing.duration_s = 200.0 * FAKE_PERIOD;
            s.runtime.plant_lost_ticks = 1000;
            edit(s);
        });
        let node = services::node("fake-plant").unwrap();
        let buffer = SPY_BUFFER;
        let command_f = services::open_command(&node, &env.prefix, buffer).unwrap();
        let telemetry_f = services::open_telemetry(&node, &env.prefix, buffer).unwrap();
        let state_f = services::open_state(&node, &env.prefix, buffer).unwrap();
        let commands =
            services::subscriber(&command_f, &env.prefix, Service::Command, buffer).unwrap();
        let telemetry =
            services::subscriber(&telemetry_f, &env.prefix, Service::Telemetry, buffer).unwrap();
        let state = services::publisher(&state_f, &env.prefix, Service::State).unwrap();
        let out = env.path("run");
        let controller = start(
            "controller",
            &env,
            &scenario,
            mode,
            &["--out", out.to_str().unwrap()],
        );
        assert!(
            wait_until(Duration::from_secs(30), || services::peers(&command_f).0
                >= 1),
            "the controller did not come up"
        );
        Self {
            state,
            commands,
            telemetry,
            controller: Some(controller),
            state_f,
            telemetry_f,
            command_f,
            node,
            env,
            ticks,
            telemetry_seen: Default::default(),
        }
    }

    fn drain_telemetry(&self) {
        while let Ok(Some(t)) = self.telemetry.receive() {
            self.telemetry_seen.borrow_mut().push(*t.payload());
        }
    }

    fn send(&self, s: Sample) {
        self.state.send_copy(s.state(FAKE_PERIOD)).unwrap();
    }

    /// The next command, waiting at most `timeout`.
    fn command(&self, timeout: Duration) -> Option<JointCommand> {
        let start = Instant::now();
        loop {
            self.drain_telemetry();
            if let Ok(Some(c)) = self.commands.receive() {
                return Some(*c.payload());
            }
            if start.elapsed() > timeout {
                return None;
            }
            std::thread::yield_now();
        }
    }

    /// The telemetry sample of controller tick `tick` (or the last one seen).
    fn telemetry_of(&self, tick: u64) -> Telemetry {
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            self.drain_telemetry();
            let seen = self.telemetry_seen.borrow();
            if let Some(t) = seen.iter().find(|t| t.tick == tick) {
                return *t;
            }
            if Instant::now() > deadline {
                return seen.last().copied().unwrap_or_default();
            }
            drop(seen);
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Waits for the controller to exit (SIGTERM first if `stop`); returns its
    /// exit code, stderr and `timing.json`, and checks nothing is left.
    fn finish(mut self, stop: bool) -> (Option<i32>, String, serde_json::Value) {
        let controller = self.controller.take().expect("controller");
        if stop {
            controller.signal(libc::SIGTERM);
        }
        let (status, err) = controller.wait_status(Duration::from_secs(20));
        let timing = json(&self.env.path("run/timing.json"));
        let FakePlant {
            state,
            commands,
            telemetry,
            state_f,
            telemetry_f,
            command_f,
            node,
            env,
            ..
        } = self;
        drop((
            state,
            telemetry,
            commands,
            state_f,
            telemetry_f,
            command_f,
            node,
        ));
        assert_nothing_left(&env.prefix);
        (status.code(), err, timing)
    }
}

/// Plays the plant for a `controller --mode triggered`: one sample out, one
/// command back. Returns the commands and the controller's last telemetry.
fn play_plant(name: &str, samples: &[Sample]) -> (Vec<JointCommand>, Telemetry) {
    play_plant_on(name, samples, |_| {})
}

/// [`play_plant`] on a scenario changed by `edit`.
fn play_plant_on(
    name: &str,
    samples: &[Sample],
    edit: impl FnOnce(&mut shared::scenario::ScenarioSpec),
) -> (Vec<JointCommand>, Telemetry) {
    let fake = FakePlant::start(name, "triggered", edit);
    let mut got = Vec::new();
    for s in samples {
        fake.send(*s);
        let cmd = fake
            .command(Duration::from_secs(20))
            .unwrap_or_else(|| panic!("no command answered {s:?}"));
        got.push(cmd);
    }
    // The telemetry of the last answer is published right after its command.
    let last_tel = fake.telemetry_of(samples.len() as u64 - 1);
    let (code, err, _) = fake.finish(true);
    assert_eq!(code, Some(143), "{err}");
    (got, last_tel)
}

#[test]
fn bad_samples_are_rejected_counted_answered_safely_and_never_reach_the_law() {
    let _serial = serial();
    let n = 30;
    let clean: Vec<Sample> = (0..n).map(Sample::Good).collect();
    let mut dirty = Vec::new();
    let bad_kinds: [fn(u64) -> Sample; 7] = [
        Sample::Nan,
        Sample::Inf,
        Sample::Backwards,
        Sample::Repeat,
        Sample::Jump,
        Sample::Future,
        Sample::Force,
    ];
    for k in 0..n {
        if k >= 5 && k % 3 == 0 {
            dirty.push(bad_kinds[(k as usize / 3) % bad_kinds.len()](k));
        }
        dirty.push(Sample::Good(k));
    }
    let bad = dirty.iter().filter(|s| !s.is_good()).count() as u64;
    assert!(bad >= 7, "every kind of bad sample is injected");

    let (a, _) = play_plant("cleanstates", &clean);
    let (b, tel) = play_plant("dirtystates", &dirty);
    assert_eq!(b.len(), dirty.len());

    // Every bad sample was answered with the safe command (zero torque).
    for (s, c) in dirty.iter().zip(&b) {
        if !s.is_good() {
            assert!(c.flags & cf::SAFE != 0, "{s:?} answered with {c:?}");
            assert_eq!(c.tau, [0.0, 0.0], "{s:?}: zero-torque policy");
        } else {
            assert_eq!(c.flags & cf::SAFE, 0, "{s:?} answered with {c:?}");
        }
    }
    // Counted in telemetry.
    assert_eq!(
        tel.rejected, bad,
        "telemetry counts every rejection: {tel:?}"
    );
    assert!(tel.flags & tf::FINAL == 0);
    // The law saw exactly the clean sequence: same torques, bit for bit.
    let good_b: Vec<&JointCommand> = dirty
        .iter()
        .zip(&b)
        .filter(|(s, _)| s.is_good())
        .map(|(_, c)| c)
        .collect();
    assert_eq!(good_b.len(), a.len());
    for (k, (x, y)) in a.iter().zip(good_b).enumerate() {
        assert_eq!(x.tick, y.tick, "tick {k}");
        assert_eq!(
            (x.tau[0].to_bits(), x.tau[1].to_bits()),
            (y.tau[0].to_bits(), y.tau[1].to_bits()),
            "tick {k}: a rejected sample changed the law's state"
        );
    }
}

impl Sample {
    /// A sample whose tick is not the one it stands for (lockstep: not the
    /// state the controller waits for), as opposed to bad content.
    fn wrong_tick(self) -> bool {
        matches!(
            self,
            Sample::Backwards(_) | Sample::Repeat(_) | Sample::Jump(_)
        )
    }
}

#[test]
fn lockstep_bad_samples_are_answered_with_the_safe_command_for_their_tick_and_the_run_completes() {
    let _serial = serial();
    let bad_kinds: [fn(u64) -> Sample; 7] = [
        Sample::Nan,
        Sample::Inf,
        Sample::Backwards,
        Sample::Repeat,
        Sample::Jump,
        Sample::Future,
        Sample::Force,
    ];
    let f = FakePlant::start("lockbad", "lockstep", |s| {
        s.timing.duration_s = 30.0 * FAKE_PERIOD;
    });
    let n = f.ticks;
    let scenario = shared::Scenario::load(f.env.path("scenario.toml")).expect("scenario");
    assert!(n >= 28, "{n} ticks");
    // Per tick: a wrong-tick sample before the real one (rejected, not
    // answered), or state k with bad content (answered with SAFE), or good.
    let plan: Vec<Option<Sample>> = (0..n)
        .map(|k| (k >= 5 && k % 3 == 0).then(|| bad_kinds[(k as usize / 3) % 7](k)))
        .collect();
    let injected = plan.iter().flatten().count() as u64;
    let kinds: std::collections::BTreeSet<String> = plan
        .iter()
        .flatten()
        .map(|s| format!("{s:?}").split('(').next().unwrap_or("").to_string())
        .collect();
    assert_eq!(
        kinds.len(),
        7,
        "every kind of bad sample is injected: {kinds:?}"
    );

    let mut answers = Vec::new();
    let mut tel = Telemetry::default();
    for (k, bad) in plan.iter().enumerate() {
        let k = k as u64;
        if k + 1 == n {
            // The last telemetry may be lost when the controller exits.
            tel = f.telemetry_of(k - 1);
        }
        let sent = match bad {
            Some(b) if b.wrong_tick() => {
                f.send(*b);
                assert!(
                    f.command(Duration::from_millis(30)).is_none(),
                    "{b:?} at tick {k} is not the state waited for: no answer"
                );
                Sample::Good(k)
            }
            Some(b) => *b,
            None => Sample::Good(k),
        };
        f.send(sent);
        let c = f
            .command(Duration::from_secs(20))
            .unwrap_or_else(|| panic!("no command answered {sent:?}"));
        assert_eq!(c.tick, k, "the answer to {sent:?} carries its tick: {c:?}");
        if sent.is_good() {
            assert_eq!(c.flags & cf::SAFE, 0, "{sent:?} answered with {c:?}");
        } else {
            assert!(c.flags & cf::SAFE != 0, "{sent:?} answered with {c:?}");
            assert_eq!(c.tau, [0.0, 0.0], "{sent:?}: zero-torque policy");
        }
        answers.push((sent, c));
    }
    let telemetry = f.telemetry_seen.borrow().clone();
    let (code, err, timing) = f.finish(false);
    eprintln!("controller stderr:\n{err}");
    assert_eq!(code, Some(0), "the run completes:\n{err}");
    let last = answers.last().map(|(_, c)| *c).expect("answers");
    assert!(
        last.flags & cf::FINAL != 0,
        "the last command is FINAL: {last:?}"
    );
    // Flagged: state k with bad content is tick k's REJECTED | SAFE telemetry.
    for (s, c) in answers.iter().filter(|(s, _)| !s.is_good()) {
        let t = telemetry.iter().find(|t| t.tick == c.tick);
        assert!(
            t.is_some_and(|t| t.flags & tf::REJECTED != 0 && t.flags & tf::SAFE != 0),
            "{s:?}: telemetry {t:?}"
        );
    }
    // Counted: every injected sample once.
    assert_eq!(
        tel.rejected, injected,
        "telemetry counts every rejection: {tel:?}"
    );
    assert_eq!(
        timing["timing"]["rejected"].as_u64(),
        Some(injected),
        "{timing}"
    );

    // The law saw exactly the good states: the same law fed only those, in
    // this process, computes the same torques bit for bit.
    let good: Vec<Sample> = answers
        .iter()
        .filter(|(s, _)| s.is_good())
        .map(|(s, _)| *s)
        .collect();
    assert!(
        good.len() < n as usize,
        "some states were replaced by bad ones"
    );
    let reference = law_alone(&scenario, &good);
    let good_answers = answers.iter().filter(|(s, _)| s.is_good());
    for (x, (s, y)) in reference.iter().zip(good_answers) {
        assert_eq!(
            (x[0].to_bits(), x[1].to_bits()),
            (y.tau[0].to_bits(), y.tau[1].to_bits()),
            "{s:?}: a rejected sample changed the law's state"
        );
    }
}

/// The torques the scenario's law computes from `samples` alone, in this
/// process: what a controller whose law never saw anything else publishes.
fn law_alone(scenario: &shared::Scenario, samples: &[Sample]) -> Vec<[f64; 2]> {
    let mut law = controller::Controller::new(scenario, scenario.controller.kind).expect("law");
    samples
        .iter()
        .map(|s| {
            let st = s.state(FAKE_PERIOD);
            let out = law.step(&controller::Observation {
                tick: st.tick,
                t: st.t,
                q: nalgebra::Vector2::new(st.q[0], st.q[1]),
                dq: nalgebra::Vector2::new(st.dq[0], st.dq[1]),
                f_n: st.f_n,
            });
            [out.tau.x, out.tau.y]
        })
        .collect()
}

#[test]
fn lockstep_bad_states_in_a_row_end_in_the_safe_stop_addressed_to_their_tick() {
    let _serial = serial();
    let lost = 3u32;
    let f = FakePlant::start("lockbadrow", "lockstep", |s| {
        s.runtime.stale_ticks = lost;
        s.runtime.plant_lost_ticks = lost;
    });
    for k in 0..5 {
        f.send(Sample::Good(k));
        let c = f.command(Duration::from_secs(20)).expect("answer");
        assert_eq!((c.tick, c.flags & cf::SAFE), (k, 0), "{c:?}");
    }
    let mut cmds = Vec::new();
    for k in 5..5 + u64::from(lost) {
        f.send(Sample::Nan(k));
        cmds.push(f.command(Duration::from_secs(20)).expect("answer"));
    }
    let (code, err, timing) = f.finish(false);
    eprintln!("controller stderr:\n{err}");
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("safe stop: plant lost: no valid state for 3 ticks")
            && err.contains("last valid state tick: 4")
            && err.contains("non-finite"),
        "the message says what and when:\n{err}"
    );
    assert!(timing["outcome"]
        .as_str()
        .unwrap_or("")
        .contains("plant lost"));
    // Ticks 5 and 6 answered SAFE; tick 7 with the safe stop, so that a
    // lockstep plant waiting for command 7 takes it and stops.
    for (c, k) in cmds.iter().zip(5u64..) {
        assert_eq!(c.tick, k, "{c:?}");
        assert!(c.flags & cf::SAFE != 0, "{c:?}");
        assert_eq!(c.tau, [0.0, 0.0]);
    }
    let stop = cmds.last().expect("commands");
    assert!(stop.flags & cf::SAFE_STOP != 0, "{stop:?}");
}

#[test]
fn a_device_that_starts_its_ticks_over_ends_the_run_like_a_new_plant() {
    let _serial = serial();
    let f = FakePlant::start("tickreset", "lockstep", |_| {});
    for k in 0..5 {
        f.send(Sample::Good(k));
        let c = f.command(Duration::from_secs(20)).expect("answer");
        assert_eq!((c.tick, c.flags & cf::SAFE), (k, 0), "{c:?}");
    }
    // The same publisher, counting from 0 again (a device reset).
    f.send(Sample::Good(0));
    let stop = f.command(Duration::from_secs(20)).expect("the safe stop");
    let (code, err, _) = f.finish(false);
    eprintln!("controller stderr:\n{err}");
    assert!(stop.flags & cf::SAFE_STOP != 0, "{stop:?}");
    assert_eq!(stop.tick, 0, "addressed to the restarted count: {stop:?}");
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("started its ticks over (same publisher)")
            && err.contains("its first state: tick 0")
            && err.contains("start a new run"),
        "{err}"
    );
}

#[test]
fn bad_commands_are_rejected_and_the_plant_goes_safe_with_finite_state() {
    let _serial = serial();
    let env = TestEnv::new("badcmds");
    let scenario = env.path("scenario.toml");
    scenario_with(&scenario, |s| {
        s.timing.duration_s = 60.0;
        s.runtime.command_timeout_ticks = 20;
    });
    let node = services::node("fake-controller").unwrap();
    let state_f = services::open_state(&node, &env.prefix, SPY_BUFFER).unwrap();
    let command_f = services::open_command(&node, &env.prefix, SPY_BUFFER).unwrap();
    let states = services::subscriber(&state_f, &env.prefix, Service::State, SPY_BUFFER).unwrap();
    let commands = services::publisher(&command_f, &env.prefix, Service::Command).unwrap();
    let plant = start("plant_sim", &env, &scenario, "realtime", &[]);
    let mut seen: Vec<PlantState> = Vec::new();
    let mut sent = 0u64;
    let start_t = Instant::now();
    let mut first_good = None;
    while start_t.elapsed() < Duration::from_secs(20) && seen.len() < 1500 {
        while let Ok(Some(s)) = states.receive() {
            seen.push(*s.payload());
        }
        if let Some(last) = seen.last().filter(|s| s.tick >= 10) {
            let tick = last.tick;
            let cmd = match first_good {
                // One valid command first, then only bad ones.
                None => {
                    first_good = Some(tick);
                    JointCommand {
                        tick,
                        tau: [0.5, 0.1],
                        ..Default::default()
                    }
                }
                Some(g) => match sent % 5 {
                    0 => JointCommand {
                        tick,
                        tau: [f64::NAN, 0.0],
                        ..Default::default()
                    },
                    1 => JointCommand {
                        tick,
                        tau: [0.0, f64::INFINITY],
                        ..Default::default()
                    },
                    // Finite, but older than the command already applied.
                    2 => JointCommand {
                        tick: g.saturating_sub(1),
                        tau: [50.0, 50.0],
                        ..Default::default()
                    },
                    // Answers a state the plant has not published.
                    3 => JointCommand {
                        tick: tick + 1_000,
                        tau: [50.0, 50.0],
                        ..Default::default()
                    },
                    // Stamped 10 s in the future.
                    _ => JointCommand {
                        tick,
                        stamp_ns: shared::process::now_ns() + 10_000_000_000,
                        tau: [50.0, 50.0],
                        ..Default::default()
                    },
                },
            };
            commands.send_copy(cmd).unwrap();
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    plant.signal(libc::SIGTERM);
    let out = plant.wait_output(Duration::from_secs(20));
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("sent {sent} commands; plant: {stdout}");
    assert!(
        seen.len() > 500,
        "the plant kept publishing: {}",
        seen.len()
    );
    assert!(
        seen.iter().all(PlantState::is_finite),
        "a bad command reached the plant's state"
    );
    assert!(
        seen.iter().any(|s| s.flags & sf::SAFE_MODE != 0),
        "without a valid command the plant goes safe"
    );
    let rejected: u64 = stdout
        .split(", ")
        .find_map(|p| {
            p.strip_suffix(" rejected")
                .and_then(|n| n.trim().parse().ok())
        })
        .unwrap_or(0);
    assert!(rejected > 0, "the plant counts rejected commands: {stdout}");
    assert!(
        stdout.contains("plant: last rejected command: "),
        "and says why: {stdout}"
    );
    assert!(
        stdout.contains("1 commands applied"),
        "only the valid one: {stdout}"
    );
    drop((commands, states, command_f, state_f, node));
    assert_nothing_left(&env.prefix);
}

// --------------------------------------------- a peer of another contract version

/// A `PlantState` of a future contract: other layout, other type name.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("fnnpid.PlantState.v2")]
struct PlantStateV2 {
    tick: u64,
    stamp_ns: u64,
    q: [f64; 3],
}

fn versioned(version: &str) -> AttributeSpecifier {
    let k = AttributeKey::new(services::VERSION_ATTRIBUTE.as_bytes()).unwrap();
    let v = AttributeValue::new(version.as_bytes()).unwrap();
    AttributeSpecifier::new().define(&k, &v).unwrap()
}

fn refused_controller(env: &TestEnv) -> String {
    let scenario = env.path("scenario.toml");
    short_scenario(&scenario, 1.0, None);
    let out = run(
        "controller",
        Command::new(bin("controller"))
            .arg("--scenario")
            .arg(&scenario)
            .args(["--prefix", &env.prefix, "--mode", "realtime"]),
        Duration::from_secs(30),
    );
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "refused:\n{err}");
    err
}

#[test]
fn a_peer_of_another_contract_version_or_layout_is_refused_naming_both() {
    let _serial = serial();
    let q = Service::State.qos(16_384);
    // Another layout and type name, contract version 2.
    {
        let env = TestEnv::new("contractv2");
        let node = services::node("peer-v2").unwrap();
        let name = ServiceName::new(&Service::State.name(&env.prefix)).unwrap();
        let _svc = node
            .service_builder(&name)
            .publish_subscribe::<PlantStateV2>()
            .max_publishers(q.max_publishers)
            .max_subscribers(q.max_subscribers)
            .max_nodes(q.max_nodes)
            .history_size(q.history)
            .subscriber_max_buffer_size(q.subscriber_max_buffer)
            .create_with_attributes(&versioned("2"))
            .unwrap();
        let err = refused_controller(&env);
        eprintln!("{err}");
        for want in [
            "fnnpid.PlantState.v1",
            "contract v1",
            "fnnpid.PlantState.v2",
            "attribute 2",
        ] {
            assert!(err.contains(want), "the refusal must name `{want}`:\n{err}");
        }
        drop(_svc);
        drop(node);
        assert_nothing_left(&env.prefix);
    }
    // The same type name, but the service says contract version 2.
    {
        let env = TestEnv::new("contractattr");
        let node = services::node("peer-attr").unwrap();
        let name = ServiceName::new(&Service::State.name(&env.prefix)).unwrap();
        let _svc = node
            .service_builder(&name)
            .publish_subscribe::<PlantState>()
            .max_publishers(q.max_publishers)
            .max_subscribers(q.max_subscribers)
            .max_nodes(q.max_nodes)
            .history_size(q.history)
            .subscriber_max_buffer_size(q.subscriber_max_buffer)
            .create_with_attributes(&versioned("2"))
            .unwrap();
        let err = refused_controller(&env);
        eprintln!("{err}");
        for want in ["contract v1", "attribute 2", "another contract version"] {
            assert!(err.contains(want), "the refusal must name `{want}`:\n{err}");
        }
        drop(_svc);
        drop(node);
        assert_nothing_left(&env.prefix);
    }
}

// ------------------------------------------------------------------------ access

const INTRUDER: &str = "fnnpid-intruder";

fn ensure_intruder() -> Result<(), String> {
    let exists = Command::new("id")
        .arg("-u")
        .arg(INTRUDER)
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if exists {
        return Ok(());
    }
    let out = Command::new("useradd")
        .args([
            "--system",
            "--no-create-home",
            "--shell",
            "/usr/sbin/nologin",
            INTRUDER,
        ])
        .output()
        .map_err(|e| format!("useradd: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

/// A directory every user can read, with copies of the binaries and the
/// scenario (the test's own directory is private).
fn public_dir(env: &TestEnv) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let d = std::env::temp_dir().join(format!("fnnpid-public-{}", env.prefix));
    std::fs::create_dir_all(&d).unwrap();
    std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o755)).unwrap();
    for b in ["controller", "plant_sim"] {
        std::fs::copy(bin(b), d.join(b)).unwrap();
    }
    d
}

#[test]
fn a_process_of_another_user_cannot_open_or_publish_into_the_services() {
    let _serial = serial();
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped: creating a second user and running as it needs root");
        return;
    }
    if let Err(e) = ensure_intruder() {
        eprintln!("skipped: cannot create user {INTRUDER}: {e}");
        return;
    }
    let env = TestEnv::new("access");
    let scenario = env.path("scenario.toml");
    scenario_with(&scenario, |s| {
        s.timing.duration_s = 60.0;
        s.runtime.max_consecutive_misses = 0;
    });
    let public = public_dir(&env);
    std::fs::copy(&scenario, public.join("scenario.toml")).unwrap();
    let mut spy = Spy::<JointCommand>::new(&env.prefix, Service::Command);
    let mut plant = start("plant_sim", &env, &scenario, "realtime", &[]);
    let mut controller = start("controller", &env, &scenario, "realtime", &[]);
    assert!(spy.until(Duration::from_secs(30), |c| c.len() > 200));
    assert_eq!(spy.publishers(), 1);

    // The intruder tries to be a second controller and a second plant.
    for b in ["controller", "plant_sim"] {
        let out = run(
            "intruder",
            Command::new("runuser")
                .args(["-u", INTRUDER, "--"])
                .arg(public.join(b))
                .arg("--scenario")
                .arg(public.join("scenario.toml"))
                .args(["--prefix", &env.prefix, "--mode", "realtime"]),
            Duration::from_secs(30),
        );
        let err = String::from_utf8_lossy(&out.stderr);
        eprintln!("{b} as {INTRUDER}: {}: {err}", out.status);
        assert!(
            !out.status.success(),
            "{b} of another user was let in:\n{err}"
        );
        assert!(err.contains("error"), "the refusal says why:\n{err}");
    }
    // Nor can it touch the files directly.
    let probe = run(
        "intruder probe",
        Command::new("runuser").args(["-u", INTRUDER, "--", "sh", "-c"]).arg(
            "for f in /dev/shm/iox2_* /tmp/iceoryx2/*/* /tmp/iceoryx2/*/*/*; do \
               case \"$f\" in *.global_mgmt) continue;; esac; \
               if [ -e \"$f\" ] && { [ -r \"$f\" ] || [ -w \"$f\" ]; }; then echo \"open: $f\"; fi; \
             done; ls /tmp/iceoryx2/services >/dev/null 2>&1 && echo 'open: services dir'; true",
        ),
        Duration::from_secs(30),
    );
    let open = String::from_utf8_lossy(&probe.stdout);
    assert!(
        open.trim().is_empty(),
        "files another user can open:\n{open}"
    );

    // The run was not disturbed: one publisher, both alive.
    spy.drain();
    assert_eq!(
        spy.publishers(),
        1,
        "only our controller publishes commands"
    );
    assert!(plant.try_wait().is_none() && controller.try_wait().is_none());
    controller.signal(libc::SIGTERM);
    plant.signal(libc::SIGTERM);
    let _ = controller.wait_status(Duration::from_secs(20));
    let _ = plant.wait_status(Duration::from_secs(20));
    let _ = std::fs::remove_dir_all(&public);
    drop(spy);
    assert_nothing_left(&env.prefix);
}
