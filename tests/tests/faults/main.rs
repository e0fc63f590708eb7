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

use std::fmt::Debug;
use std::path::Path;
use std::process::Command;
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared::msg::{command_flags, JointCommand};
use shared::services::{self, Factory, Ipc, Service};
use test_support::{bin, json, pids_with_arg, ChildGuard, TestEnv};

/// Receive buffer of the test's spies (the services' maximum).
const SPY_BUFFER: usize = 16_384;

/// One fault test at a time: realtime figures mean nothing when two runs
/// share two cores, and the overload test takes both.
fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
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

/// Starts `plant_sim` and the `controller` (with `controller_extra`) in
/// `mode` and waits until `spy` has seen more than `commands` commands.
fn loop_running(
    env: &TestEnv,
    scenario: &Path,
    mode: &str,
    controller_extra: &[&str],
    spy: &mut Spy<JointCommand>,
    commands: usize,
) -> (ChildGuard, ChildGuard) {
    let plant = start("plant_sim", env, scenario, mode, &[]);
    let controller = start("controller", env, scenario, mode, controller_extra);
    assert!(
        spy.until(Duration::from_secs(30), |c| c.len() > commands),
        "the loop did not start"
    );
    (plant, controller)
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
