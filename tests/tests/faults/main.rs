//! Faults a peer or a user can cause, each ending in a defined outcome: a
//! killed plant, controller, logger or launcher; a subscriber joining or
//! leaving; an overloaded machine; bad samples on the wire; a peer of another
//! contract version; a process of another user. One file per subject.
//!
//! The test plays the missing side itself through iceoryx2 ports under the
//! test's own prefix (a "spy" subscriber, a fake plant or a fake
//! controller), so it sees exactly what crossed the wire. Realtime tests run
//! one at a time ([`serial`]): the machine has two cores and the overload
//! test takes both. Every test checks that nothing of its prefix is left.
//!
//! A test whose prerequisite is missing (root for the overload and the
//! other-user tests) fails under CI and says "skipped: why" elsewhere
//! (`test_support::missing_prerequisite`).

mod access;
mod bad_commands;
mod bad_states;
mod connections;
mod dead_controller;
mod dead_launcher;
mod dead_logger;
mod dead_plant;
mod overload;
mod version;

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared::msg::{command_flags, JointCommand};
use shared::scenario::ScenarioSpec;
use shared::services::{self, Factory, Ipc, Payload};
use test_support::{fnnpid_run, json, process, ChildGuard, TestEnv};

/// Receive buffer of the test's spies (the services' maximum).
const SPY_BUFFER: usize = 16_384;

/// One fault test at a time: realtime figures mean nothing when two runs
/// share two cores, and the overload test takes both.
fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// One fault test: the [`serial`] lock, its own prefix and directory, and
/// its scenario.
struct Case {
    env: TestEnv,
    /// `scenarios/paper.toml` as the test changed it.
    scenario: PathBuf,
    /// Ticks of the scenario.
    ticks: u64,
    // Dropped last: the next test starts once this one's guards are gone.
    _serial: MutexGuard<'static, ()>,
}

/// Takes the [`serial`] lock, then makes the test's [`TestEnv`] (`name`) and
/// writes its scenario: `scenarios/paper.toml` changed by `edit`.
fn case(name: &str, edit: impl FnOnce(&mut ScenarioSpec)) -> Case {
    let serial = serial();
    let (env, scenario, ticks) = TestEnv::with_scenario(name, edit);
    Case {
        env,
        scenario,
        ticks,
        _serial: serial,
    }
}

/// A [`case`] whose lockstep loop runs until the test ends it (an hour of
/// ticks), each side giving up on its peer after `timeout_ms`.
fn lockstep_case(name: &str, timeout_ms: u64) -> Case {
    case(name, |s| {
        s.timing.duration_s = 3600.0;
        s.runtime.lockstep_timeout_ms = timeout_ms;
    })
}

/// Starts one of the three processes under the test's prefix.
fn start(name: &str, env: &TestEnv, scenario: &Path, mode: &str, extra: &[&str]) -> ChildGuard {
    ChildGuard::spawn(name, process(name, scenario, &env.prefix, mode).args(extra))
}

/// A node of the test with one subscriber on one service.
struct Spy<T: Payload + Copy> {
    sub: Subscriber<Ipc, T, ()>,
    factory: Factory<T>,
    seen: Vec<T>,
    _node: Node<Ipc>,
}

impl<T: Payload + Copy> Spy<T> {
    fn new(prefix: &str) -> Self {
        let node = services::node("fault-spy").expect("spy node");
        let factory = services::open_observer::<T>(&node, prefix, SPY_BUFFER).expect("open");
        let buffer = services::max_buffer(&factory);
        let sub = services::subscriber(&factory, prefix, buffer).expect("subscriber");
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

    /// [`Spy::until`], failing the test with `failure` if `cond` does not
    /// come to hold.
    fn wait_for(&mut self, timeout: Duration, failure: &str, cond: impl FnMut(&[T]) -> bool) {
        assert!(self.until(timeout, cond), "{failure}");
    }

    fn publishers(&self) -> usize {
        services::peers(&self.factory).0
    }

    /// The largest receive buffer of the service (what it was created with).
    fn max_buffer(&self) -> usize {
        services::max_buffer(&self.factory)
    }
}

/// Starts `plant_sim` and the `controller` (with `controller_extra`) in
/// `mode` and waits until `spy` has seen more than `messages` messages.
fn loop_running<T: Payload + Copy>(
    env: &TestEnv,
    scenario: &Path,
    mode: &str,
    controller_extra: &[&str],
    spy: &mut Spy<T>,
    messages: usize,
) -> (ChildGuard, ChildGuard) {
    let plant = start("plant_sim", env, scenario, mode, &[]);
    let controller = start("controller", env, scenario, mode, controller_extra);
    spy.wait_for(Duration::from_secs(30), "the loop did not start", |m| {
        m.len() > messages
    });
    (plant, controller)
}

/// A spy on the service of `T`, then a lockstep plant and controller, once
/// 2000 messages went by.
fn lockstep_loop_running<T: Payload + Copy>(
    env: &TestEnv,
    scenario: &Path,
) -> (Spy<T>, ChildGuard, ChildGuard) {
    let mut spy = Spy::<T>::new(&env.prefix);
    let (plant, controller) = loop_running(env, scenario, "lockstep", &[], &mut spy, 2000);
    (spy, plant, controller)
}

/// The controller's `timing.json` in `dir`, whose `outcome` must say `want`.
fn outcome_says(dir: &Path, want: &str) -> serde_json::Value {
    let timing = json(&dir.join("timing.json"));
    assert!(
        timing["outcome"].as_str().unwrap_or("").contains(want),
        "the outcome says `{want}`: {timing}"
    );
    timing
}

/// The last of `cmds` is the safe stop, with zero torque (the zero-torque
/// policy); returns it.
fn ends_with_safe_stop(cmds: &[JointCommand]) -> &JointCommand {
    let last = cmds.last().expect("commands");
    assert!(
        last.flags & command_flags::SAFE_STOP != 0,
        "the last command is the safe stop: {last:?}"
    );
    assert_eq!(last.tau, [0.0, 0.0], "zero-torque policy");
    last
}

/// `fnnpid run` of `scenario` in `mode` into `dir`, under the test's prefix.
fn launcher(env: &TestEnv, scenario: &Path, mode: &str, dir: &Path) -> ChildGuard {
    ChildGuard::spawn(
        "fnnpid run",
        &mut fnnpid_run(mode, scenario, dir, &env.prefix),
    )
}
