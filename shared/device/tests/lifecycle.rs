//! The device loop around a recording device, with the controller played by
//! this test: in lockstep every state goes out, every command is written,
//! each state reports the command before it (`applied_age` 1), the safe
//! torque is written last, and the lifecycle hooks run in their order; a
//! `SAFE_STOP` ends the run with its error, `on_error` first. Each test has
//! its own prefix ([`test_support::unique_prefix`]) and leaves nothing.

use std::time::Duration;

use device::{BoxError, Device, LoopError, Mode, Outcome, Served, Session};
use iceoryx2::port::subscriber::Subscriber;
use shared::clock::now_ns;
use shared::msg::{command_flags as cf, state_flags as sf, JointCommand, PlantState};
use shared::safety::Applied;
use shared::services::{Ipc, LOOP_BUFFER};
use shared::Scenario;
use test_support::{assert_nothing_left, unique_prefix, LoopPeer};

/// `scenarios/passive.toml` for `ticks` periods of 1 ms.
fn scenario(ticks: u64) -> Scenario {
    let path = test_support::repo_file("scenarios/passive.toml");
    let text = std::fs::read_to_string(path).expect("passive.toml");
    let text = text.replace(
        "duration_s = 10.0",
        &format!("duration_s = {}", ticks as f64 / 1000.0),
    );
    let s = Scenario::parse(&text, "test").expect("the scenario");
    assert_eq!(s.ticks(), ticks);
    s
}

/// A device that records what the loop does with it.
#[derive(Default)]
struct Recorder {
    hooks: Vec<&'static str>,
    reads: u64,
    writes: Vec<Applied>,
}

impl Device for Recorder {
    fn read(&mut self) -> Result<PlantState, BoxError> {
        self.reads += 1;
        Ok(PlantState {
            q: [self.reads as f64, 0.0],
            dq: [0.5, -0.5],
            // Not the loop's: it sets its own.
            flags: sf::SAFE_MODE | sf::FORCE_CLIPPED,
            ..PlantState::default()
        })
    }
    fn write(&mut self, out: &Applied) -> Result<(), BoxError> {
        self.writes.push(*out);
        Ok(())
    }
    fn configure(&mut self, _: &Scenario) -> Result<(), BoxError> {
        self.hooks.push("configure");
        Ok(())
    }
    fn activate(&mut self) -> Result<(), BoxError> {
        self.hooks.push("activate");
        Ok(())
    }
    fn deactivate(&mut self) -> Result<(), BoxError> {
        self.hooks.push("deactivate");
        Ok(())
    }
    fn on_error(&mut self, _: &LoopError) {
        self.hooks.push("on_error");
    }
}

/// The next state, within 10 s.
fn next_state(sub: &Subscriber<Ipc, PlantState, ()>) -> PlantState {
    let end = now_ns() + 10_000_000_000;
    while now_ns() < end {
        if let Some(s) = sub.receive().expect("receive") {
            return *s.payload();
        }
        std::thread::sleep(Duration::from_micros(50));
    }
    panic!("no state within 10 s");
}

/// Serves a lockstep run of `ticks` with a [`Recorder`]; the test's
/// controller answers each state with `flags(k)`. Returns the states seen,
/// the session's end and the device.
fn lockstep(
    name: &str,
    ticks: u64,
    flags: impl Fn(u64) -> u32,
) -> (Vec<PlantState>, Served, Recorder) {
    let sc = scenario(ticks);
    let prefix = unique_prefix(name);
    let buffer = sc.runtime.logger_buffer_for(true);
    let plant = {
        let (sc, prefix) = (sc.clone(), prefix.clone());
        std::thread::spawn(move || {
            let mut dev = Recorder::default();
            let session = Session {
                name: "test-dev",
                prefix: &prefix,
                mode: Mode::Lockstep,
                wait_subscribers: 1,
            };
            let served = device::serve(&mut dev, &sc, &session, || {}).expect("the session");
            (served, dev)
        })
    };
    let peer = LoopPeer::open("test-ctrl", &prefix, buffer);
    let (sub, publ) = peer.controller_side(LOOP_BUFFER);
    let mut states = Vec::new();
    for k in 0..ticks {
        let s = next_state(&sub);
        assert_eq!(s.tick, k);
        states.push(s);
        let f = flags(k);
        publ.send_copy(JointCommand {
            tick: k,
            stamp_ns: now_ns(),
            tau: [k as f64 * 0.1, 1.0],
            state_stamp_ns: s.stamp_ns,
            flags: f,
            ..JointCommand::default()
        })
        .expect("send");
        if f & cf::SAFE_STOP != 0 {
            break;
        }
    }
    let (served, dev) = plant.join().expect("the device thread");
    drop((sub, publ, peer));
    assert_nothing_left(&prefix);
    (states, served, dev)
}

#[test]
fn lockstep_writes_every_command_reports_it_and_ends_safe_with_the_hooks_in_order() {
    let ticks = 40;
    let (states, served, dev) =
        lockstep(
            "devlife",
            ticks,
            |k| if k + 1 == ticks { cf::FINAL } else { 0 },
        );
    assert!(
        matches!(served.result, Ok(Outcome::Completed)),
        "{:?}",
        served.result.err()
    );
    assert!(served.started);
    let n = &served.run.counters;
    assert_eq!(
        (n.published, n.applied, n.rejected, n.safe),
        (ticks, ticks, 0, 0)
    );
    assert_eq!(served.run.turnaround.count(), ticks - 1);
    assert_eq!(dev.hooks, ["configure", "activate", "deactivate"]);
    assert_eq!(dev.reads, ticks);
    // One write per tick with its command, then the safe torque.
    assert_eq!(dev.writes.len() as u64, ticks + 1);
    for (k, w) in dev.writes[..ticks as usize].iter().enumerate() {
        assert_eq!(
            (w.tau, w.safe, w.command_tick),
            ([k as f64 * 0.1, 1.0], false, Some(k as u64))
        );
    }
    let last = dev.writes[ticks as usize];
    assert!(last.safe && last.command_tick.is_none());
    assert_eq!(last.tau, [-0.5 * served_damping(), 0.5 * served_damping()]);
    for (k, s) in states.iter().enumerate() {
        let reported = s.flags & sf::APPLIED_REPORTED != 0;
        assert_eq!(reported, k > 0, "tick {k}");
        assert_eq!(
            s.flags & !sf::APPLIED_REPORTED,
            sf::FORCE_CLIPPED,
            "tick {k}"
        );
        assert_eq!(s.applied_age, u32::from(k > 0), "tick {k}");
        assert_eq!(s.t.to_bits(), (k as f64 * 0.001).to_bits(), "tick {k}");
        assert_eq!(s.q[0], (k + 1) as f64, "tick {k}");
    }
}

/// `runtime.safe_damping` of the test scenario.
fn served_damping() -> f64 {
    scenario(1).runtime.safe_damping
}

#[test]
fn a_safe_stop_in_lockstep_ends_the_run_with_its_error_after_on_error_and_the_safe_torque() {
    let (states, served, dev) = lockstep("devstop", 40, |k| {
        if k == 5 {
            cf::SAFE_STOP | cf::FINAL
        } else {
            0
        }
    });
    assert_eq!(states.len(), 6);
    assert!(
        matches!(served.result, Err(LoopError::SafeStop { tick: 5 })),
        "{:?}",
        served.result
    );
    assert_eq!(
        dev.hooks,
        ["configure", "activate", "on_error", "deactivate"]
    );
    // Ticks 0..5 written, tick 5's command not; then the safe torque.
    assert_eq!(dev.writes.len(), 6);
    assert!(dev.writes[5].safe);
}
