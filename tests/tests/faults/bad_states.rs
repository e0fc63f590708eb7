//! Bad state samples on the wire (NaN, inf, ticks backwards, repeated or
//! jumping, stamps from the future, forces beyond the range): rejected,
//! counted, answered safely, and never seen by the law; in lockstep answered
//! with the safe command for their own tick. A device that starts its ticks
//! over ends the run like a new plant.

use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use shared::msg::{
    command_flags as cf, telemetry_flags as tf, JointCommand, PlantState, Telemetry,
};
use shared::services::{self, Factory, Ipc};
use test_support::{assert_nothing_left, json, wait_until, ChildGuard, LoopPeer, TestEnv};

use crate::{serial, start, SPY_BUFFER};
use shared::process::now_ns;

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
        applied_age: 0,
    }
}

/// Every kind of bad sample, in the order the tests inject them.
const BAD_KINDS: [fn(u64) -> Sample; 7] = [
    Sample::Nan,
    Sample::Inf,
    Sample::Backwards,
    Sample::Repeat,
    Sample::Jump,
    Sample::Future,
    Sample::Force,
];

impl Sample {
    /// The bad sample injected at tick `k`: every third tick from tick 6 on,
    /// the kinds of [`BAD_KINDS`] in turn (each of them within 30 ticks).
    fn bad_at(k: u64) -> Option<Sample> {
        (k >= 5 && k.is_multiple_of(3)).then(|| BAD_KINDS[(k as usize / 3) % BAD_KINDS.len()](k))
    }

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
    telemetry_f: Factory<Telemetry>,
    peer: LoopPeer,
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
        let (env, scenario, ticks) = TestEnv::with_scenario(name, |s| {
            s.timing.period_s = FAKE_PERIOD;
            s.timing.substeps = 50; // a stable RK4 step (scenario rule)
            s.timing.duration_s = 200.0 * FAKE_PERIOD;
            s.runtime.plant_lost_ticks = 1000;
            // The crafted states do not answer the law's torque (its
            // saturation would be held for 0.2 s periods): no envelope.
            s.safety.enabled = false;
            edit(s);
        });
        let buffer = SPY_BUFFER;
        let peer = LoopPeer::open("fake-plant", &env.prefix, buffer);
        let telemetry_f = peer.service::<Telemetry>(buffer);
        let commands = peer.subscriber(&peer.commands, buffer);
        let telemetry = peer.subscriber(&telemetry_f, buffer);
        let state = peer.publisher(&peer.states);
        let out = env.path("run");
        let controller = start(
            "controller",
            &env,
            &scenario,
            mode,
            &["--out", out.to_str().unwrap()],
        );
        assert!(
            wait_until(Duration::from_secs(30), || services::peers(&peer.commands)
                .0
                >= 1),
            "the controller did not come up"
        );
        Self {
            state,
            commands,
            telemetry,
            controller: Some(controller),
            telemetry_f,
            peer,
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

    /// Sends good states for `ticks`, each answered by a command for its tick
    /// that is not the safe one.
    fn answered_normally(&self, ticks: std::ops::Range<u64>) {
        for k in ticks {
            self.send(Sample::Good(k));
            let c = self.command(Duration::from_secs(20)).expect("answer");
            assert_eq!((c.tick, c.flags & cf::SAFE), (k, 0), "{c:?}");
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

    /// Waits for the controller to exit, which it must do by itself with a
    /// safe stop (exit 1) whose message on stderr says each of `says`;
    /// returns its `timing.json`, and checks nothing is left.
    fn safe_stopped(self, says: &[&str]) -> serde_json::Value {
        let (code, err, timing) = self.finish(false);
        eprintln!("controller stderr:\n{err}");
        assert_eq!(code, Some(1), "{err}");
        for s in says {
            assert!(
                err.contains(s),
                "the message says what and when (`{s}`):\n{err}"
            );
        }
        timing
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
            telemetry_f,
            peer,
            env,
            ..
        } = self;
        drop((state, telemetry, commands, telemetry_f, peer));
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
    // A device sends one state per tick: in the dirty run a bad sample takes
    // the place of its tick's state, and the clean run has the same ticks
    // missing (jumps of the device's tick, which skip them).
    let n = 30;
    let dirty: Vec<Sample> = (0..n)
        .map(|k| Sample::bad_at(k).unwrap_or(Sample::Good(k)))
        .collect();
    let clean: Vec<Sample> = (0..n)
        .filter(|&k| Sample::bad_at(k).is_none())
        .map(Sample::Good)
        .collect();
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
    let f = FakePlant::start("lockbad", "lockstep", |s| {
        s.timing.duration_s = 30.0 * FAKE_PERIOD;
    });
    let n = f.ticks;
    let scenario = shared::Scenario::load(f.env.path("scenario.toml")).expect("scenario");
    assert!(n >= 28, "{n} ticks");
    // Per tick: a wrong-tick sample before the real one (rejected, not
    // answered), or state k with bad content (answered with SAFE), or good.
    let plan: Vec<Option<Sample>> = (0..n).map(Sample::bad_at).collect();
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
                applied_age: None,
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
    f.answered_normally(0..5);
    let mut cmds = Vec::new();
    for k in 5..5 + u64::from(lost) {
        f.send(Sample::Nan(k));
        cmds.push(f.command(Duration::from_secs(20)).expect("answer"));
    }
    let timing = f.safe_stopped(&[
        "safe stop: plant lost: no valid state for 3 ticks",
        "last valid state tick: 4",
        "non-finite",
    ]);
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
    f.answered_normally(0..5);
    // The same publisher, counting from 0 again (a device reset).
    f.send(Sample::Good(0));
    let stop = f.command(Duration::from_secs(20)).expect("the safe stop");
    f.safe_stopped(&[
        "started its ticks over (same publisher)",
        "its first state: tick 0",
        "start a new run",
    ]);
    assert!(stop.flags & cf::SAFE_STOP != 0, "{stop:?}");
    assert_eq!(stop.tick, 0, "addressed to the restarted count: {stop:?}");
}

#[test]
fn a_triggered_controller_follows_the_devices_ticks_through_jumps_and_late_states() {
    let _serial = serial();
    let ticks = 16;
    let f = FakePlant::start("devticks", "triggered", |s| {
        s.timing.duration_s = ticks as f64 * FAKE_PERIOD;
    });
    assert_eq!(f.ticks, ticks);
    f.answered_normally(0..5);
    // The device jumps over its cycles 5, 6 and 7: tick 8 answers state 8,
    // and 5–7 are skipped (telemetry SKIPPED), not misses of this loop.
    f.send(Sample::Good(8));
    let c = f
        .command(Duration::from_secs(20))
        .expect("an answer to state 8");
    assert_eq!(c.tick, 8, "{c:?}");
    for k in 5..8 {
        let t = f.telemetry_of(k);
        assert_eq!(t.tick, k, "a telemetry sample for skipped tick {k}");
        assert_eq!(t.flags & (tf::SKIPPED | tf::MISS), tf::SKIPPED, "{t:?}");
    }
    assert_eq!(f.telemetry_of(8).state_tick, 8);
    // No state 9 within half a period of its due time: tick 9 is released
    // stale, holding the command that answered state 8.
    let c = f
        .command(Duration::from_secs(20))
        .expect("the stale release of tick 9");
    assert_eq!(c.tick, 8, "{c:?}");
    let t9 = f.telemetry_of(9);
    assert_eq!((t9.tick, t9.state_tick), (9, 8));
    assert!(t9.flags & tf::STALE != 0, "{t9:?}");
    // State 9 arriving after that is not released a second time: the next
    // answer is state 10's, on tick 10 (before, it was tick 10 on state 9
    // and every later tick one behind the device).
    f.send(Sample::Good(9));
    f.send(Sample::Good(10));
    let c = f
        .command(Duration::from_secs(20))
        .expect("an answer to state 10");
    assert_eq!(c.tick, 10, "{c:?}");
    assert_eq!(f.telemetry_of(10).state_tick, 10);
    f.answered_normally(11..ticks);
    let last = f.telemetry_of(ticks - 1);
    assert_eq!(last.tick, ticks - 1);
    assert!(
        last.flags & tf::FINAL != 0,
        "the device's last tick ends the run: {last:?}"
    );
    let seen: Vec<u64> = f.telemetry_seen.borrow().iter().map(|t| t.tick).collect();
    assert_eq!(
        seen,
        (0..ticks).collect::<Vec<_>>(),
        "one sample per tick, in order"
    );
    let (code, err, timing) = f.finish(false);
    assert_eq!(code, Some(0), "{err}");
    let t = &timing["timing"];
    assert_eq!(t["skipped"], 3, "{t}");
    assert_eq!(t["stale"], 1, "{t}");
}
