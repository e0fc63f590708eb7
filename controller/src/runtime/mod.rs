//! The controller process loop in its three modes.
//!
//! * **lockstep**: wait for state `k`, compute, publish command `k` (the plant
//!   steps only then). Time is simulated; the run equals the in-process
//!   `tools::sim::run` bit for bit. A state `k` with bad content is answered
//!   with the safe command for tick `k` (it never reaches the law); a state
//!   of another tick is rejected while waiting.
//! * **realtime**: the controller owns the clock. Releases at absolute times on
//!   a grid aligned to the plant's first sample (`stamp + release_offset`); at
//!   each release it takes the newest state without blocking, computes and
//!   publishes. Overruns skip forward; consecutive misses past the limit end
//!   in a safe stop.
//! * **triggered**: the device owns the clock; the controller releases on each
//!   new state and measures lateness against the device's own period grid.
//!
//! In every mode a state of a new plant (another iceoryx2 publisher,
//! [`crate::origin`]) ends the run with the safe stop: a run does not resume
//! with another plant.
//!
//! Everything the loop touches is created before it; one tick allocates nothing.

use anyhow::{bail, Result};
use controller::{ControlOutput, Controller, Observation};
use nalgebra::Vector2;
use shared::clock::poll_until;
use shared::msg::{
    command_flags as cf, telemetry_flags as tf, JointCommand, PlantState, Telemetry,
};
use shared::safety::{self, Decision, InputPolicy};
use shared::scenario::RuntimeSpec;

use crate::clock::{now_ns, IntervalLog, Metronome, Schedule, Stats, TickTiming};
use crate::origin::Inbox;
use crate::validate::{Reject, StateCheck};
use shared::ports::ControllerPorts as Ports;

pub use shared::Mode;

/// How the run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// All ticks done.
    Completed,
    /// SIGINT/SIGTERM.
    Interrupted(i32),
    /// The loop gave up; the safe stop was commanded.
    SafeStop(String),
}

/// Fixed settings of one run.
pub struct LoopConfig {
    /// Mode.
    pub mode: Mode,
    /// Release slots of the run (`scenario.ticks()`).
    pub ticks: u64,
    /// Control period (ns).
    pub period_ns: u64,
    /// Deadline after release (ns).
    pub deadline_ns: u64,
    /// Realtime release offset after the plant's sample instant (ns).
    pub release_offset_ns: u64,
    /// Wake this long before each release to update the ports' connections (ns).
    pub connection_lead_ns: u64,
    /// Consecutive misses that trigger the safe stop (0: never).
    pub max_consecutive_misses: u32,
    /// Runtime settings.
    pub rt: RuntimeSpec,
}

/// What one tick acts on.
#[derive(Clone, Copy)]
enum Input {
    Fresh(PlantState),
    Stale,
    /// A state that failed a check. Lockstep carries it: the safe command
    /// answers that state (its tick and stamp), so the plant steps.
    Rejected(Option<PlantState>),
}

/// What the lockstep wait found.
enum Arrival {
    /// State `k`, valid.
    Valid(PlantState),
    /// State `k`, with content that failed a check.
    Bad(PlantState),
    /// A state of another plant.
    NewPlant,
}

/// How long the controller keeps its ports after the final `SAFE_STOP`, in
/// periods (clamped to 1 ms – 1 s): a subscriber loses what a publisher sent
/// once the publisher is gone, and a realtime plant reads commands once a
/// period.
const SAFE_STOP_LINGER_PERIODS: u64 = 3;

/// Triggered mode: wake this long before a state is due and poll from there
/// (a sleeping thread's wake-up costs ~100 µs on the reference machine).
const TRIGGER_MARGIN_NS: u64 = 150_000;

/// An output with the tick, stamp and sample time of the state it answers.
type Sent = (ControlOutput, u64, u64, f64);

/// The loop's state.
pub struct Loop {
    cfg: LoopConfig,
    ports: Ports,
    ctrl: Controller,
    check: StateCheck,
    /// Counters and histograms.
    pub stats: Stats,
    /// When the last command was published (ns), for the lockstep round trip.
    last_command_ns: Option<u64>,
    hlog: IntervalLog,
    /// Fresh / hold / safe / plant lost ([`shared::safety::InputPolicy`]),
    /// keeping each output with the tick, stamp and time of the state it answers.
    policy: InputPolicy<Sent>,
    prev_release: Option<u64>,
    last_reject: Option<Reject>,
    loop_start: Option<u64>,
    inbox: Inbox,
    /// Tick and stamp the final `SAFE_STOP` answers, when not the last sent.
    stop_answer: Option<(u64, u64)>,
    /// The current tick's drain phase (wake-up to input decided, ns).
    drain_ns: u64,
}

impl Loop {
    /// Ready to run; nothing is sent yet.
    pub fn new(
        cfg: LoopConfig,
        ports: Ports,
        ctrl: Controller,
        sensor_range: f64,
        hlog: IntervalLog,
    ) -> Self {
        let period_ns = cfg.period_ns;
        let policy = InputPolicy::new(&cfg.rt);
        Self {
            cfg,
            ports,
            ctrl,
            check: StateCheck::new(sensor_range).with_period(period_ns),
            stats: Stats::new(),
            last_command_ns: None,
            hlog,
            policy,
            prev_release: None,
            last_reject: None,
            loop_start: None,
            inbox: Inbox::default(),
            stop_answer: None,
            drain_ns: 0,
        }
    }

    /// Hands back the interval log to finish it.
    pub fn into_parts(self) -> (Stats, IntervalLog) {
        (self.stats, self.hlog)
    }

    /// Runs the whole scenario in the configured mode.
    pub fn run(&mut self) -> Result<Outcome> {
        let r = match self.cfg.mode {
            Mode::Lockstep => self.run_lockstep(),
            Mode::Realtime => self.run_realtime(),
            Mode::Triggered => self.run_triggered(),
        };
        match r {
            Ok(Outcome::Completed) => Ok(Outcome::Completed),
            Ok(other) => {
                self.send_safe_stop();
                Ok(other)
            }
            Err(e) => {
                self.send_safe_stop();
                Err(e)
            }
        }
    }

    fn started(&mut self, now: u64) {
        if self.loop_start.is_none() {
            self.loop_start = Some(now);
        }
    }

    fn stopped(&self) -> Option<Outcome> {
        shared::signal::stop_signal().map(Outcome::Interrupted)
    }

    /// Waits until a plant publishes (or the start-up timeout).
    fn wait_first_state(&mut self) -> Result<Option<PlantState>> {
        eprintln!(
            "controller: waiting for the plant on `{}/state` ...",
            self.ports.prefix
        );
        let deadline = now_ns() + self.cfg.rt.startup_timeout_ms * 1_000_000;
        poll_until::<_, anyhow::Error>(0, deadline, || self.latest_state())
    }

    /// The newest state waiting; see [`Inbox::latest`] (check
    /// [`Loop::new_plant`] before using it).
    fn latest_state(&mut self) -> Result<Option<PlantState>> {
        self.inbox.latest(&self.ports.state, &self.ports.prefix)
    }

    /// The safe stop when a state of another plant arrived: the run ends, and
    /// the `SAFE_STOP` answers the new plant's state so that it accepts it.
    fn new_plant(&mut self, k: u64) -> Option<Outcome> {
        let n = self.inbox.new_plant?;
        self.stop_answer = Some((n.state.tick, n.state.stamp_ns));
        Some(Outcome::SafeStop(n.describe(&self.ports.prefix, k)))
    }

    fn run_lockstep(&mut self) -> Result<Outcome> {
        let timeout = self.cfg.rt.lockstep_timeout_ms * 1_000_000;
        eprintln!(
            "controller: lockstep, waiting for state 0 on `{}/state` ...",
            self.ports.prefix
        );
        for k in 0..self.cfg.ticks {
            let wait = if k == 0 {
                self.cfg.rt.startup_timeout_ms * 1_000_000
            } else {
                timeout
            };
            let deadline = now_ns() + wait;
            let mut rejected = 0u64;
            let got = {
                let ports = &self.ports;
                let inbox = &mut self.inbox;
                let check = &mut self.check;
                let last_reject = &mut self.last_reject;
                poll_until::<_, anyhow::Error>(self.cfg.rt.poll_spin_ns, deadline, || {
                    while let Some(s) = inbox.next(&ports.state, &ports.prefix)? {
                        if inbox.new_plant.is_some() {
                            return Ok(Some(Arrival::NewPlant));
                        }
                        match check.check(&s, now_ns(), Some(k)) {
                            Ok(()) => return Ok(Some(Arrival::Valid(s))),
                            Err(r) => {
                                rejected += 1;
                                *last_reject = Some(r);
                                // State k itself, with bad content: answered
                                // (safely), so the plant steps. Any other tick
                                // is not the state this tick waits for.
                                if s.tick == k {
                                    return Ok(Some(Arrival::Bad(s)));
                                }
                            }
                        }
                    }
                    Ok(None)
                })?
            };
            self.stats.rejected += rejected;
            if let Some(o) = self.stopped() {
                return Ok(o);
            }
            let input = match got {
                Some(Arrival::Valid(s)) => Input::Fresh(s),
                Some(Arrival::Bad(s)) => Input::Rejected(Some(s)),
                Some(Arrival::NewPlant) | None => {
                    if let Some(o) = self.new_plant(k) {
                        return Ok(o);
                    }
                    let why = self
                        .last_reject
                        .map(|r| format!(" (last sample rejected: {r})"))
                        .unwrap_or_default();
                    bail!(
                        "lockstep: no valid state for tick {k} within {} ms{why}: the plant stopped or is stuck",
                        wait / 1_000_000
                    );
                }
            };
            let woke = now_ns();
            if let Some(sent) = self.last_command_ns {
                self.stats
                    .loop_rtt
                    .saturating_record(woke.saturating_sub(sent));
            }
            let final_tick = k + 1 == self.cfg.ticks;
            // A rejected stamp may be from the future: no lateness for it.
            let planned = match input {
                Input::Fresh(s) => s.stamp_ns,
                _ => woke,
            };
            if let Some(o) = self.tick(k, planned, woke, input, final_tick)? {
                return Ok(o);
            }
        }
        Ok(Outcome::Completed)
    }

    fn run_realtime(&mut self) -> Result<Outcome> {
        let Some(first) = self.wait_first_state()? else {
            if let Some(o) = self.stopped() {
                return Ok(o);
            }
            bail!(
                "no state from a plant on `{}/state` within {} ms",
                self.ports.prefix,
                self.cfg.rt.startup_timeout_ms
            );
        };
        let p = self.cfg.period_ns;
        let now = now_ns();
        // Align to the plant's sampling grid when its stamp is plausible.
        let mut start = first.stamp_ns + self.cfg.release_offset_ns;
        if first.stamp_ns > now || now - first.stamp_ns > 10 * p {
            start = now + self.cfg.release_offset_ns;
        }
        if start < now {
            start += (now - start).div_ceil(p) * p;
        }
        let metro = Metronome {
            schedule: Schedule {
                start_ns: start,
                period_ns: p,
            },
            spin_ns: self.cfg.rt.spin_ns,
        };
        // The first state is used at release 0 if it is still the newest.
        let mut pending = Some(first);
        let mut k = 0u64;
        while k < self.cfg.ticks {
            let woke = {
                let ports = &self.ports;
                let connect = &mut self.stats.connect;
                metro.wait(k, self.cfg.connection_lead_ns, || {
                    let t0 = now_ns();
                    ports.update_connections();
                    connect.saturating_record(now_ns() - t0);
                })
            };
            if let Some(o) = self.stopped() {
                return Ok(o);
            }
            let planned = metro.schedule.release(k);
            let input = self.take_newest(pending.take())?;
            self.drain_ns = now_ns().saturating_sub(woke);
            if let Some(o) = self.new_plant(k) {
                return Ok(o);
            }
            let final_tick = k + 1 >= self.cfg.ticks;
            if let Some(o) = self.tick(k, planned, woke, input, final_tick)? {
                return Ok(o);
            }
            let (next, _) = metro.schedule.next_after(k, now_ns());
            // Never skip past the last tick: it carries FINAL.
            let next = next.min(self.cfg.ticks.saturating_sub(1)).max(k + 1);
            for j in k + 1..next {
                self.skip(j, metro.schedule.release(j))?;
                if let Some(o) = self.miss_limit() {
                    return Ok(o);
                }
            }
            k = next;
        }
        Ok(Outcome::Completed)
    }

    fn run_triggered(&mut self) -> Result<Outcome> {
        let Some(first) = self.wait_first_state()? else {
            if let Some(o) = self.stopped() {
                return Ok(o);
            }
            bail!(
                "no state from a device on `{}/state` within {} ms",
                self.ports.prefix,
                self.cfg.rt.startup_timeout_ms
            );
        };
        let p = self.cfg.period_ns;
        let mut grid = Schedule {
            start_ns: first.stamp_ns,
            period_ns: p,
        };
        let tick0 = first.tick;
        let mut pending = Some(first);
        let mut expected_tick = tick0;
        let mut k = 0u64;
        while k < self.cfg.ticks {
            // Wait for the next state up to half a period past its due time.
            let due = grid.release(expected_tick - tick0);
            let got = match pending.take() {
                Some(s) => Some(s),
                None => {
                    // Sleep until just before the state is due, then poll: a
                    // SCHED_FIFO thread polling the whole period is throttled
                    // by the kernel (sched_rt_runtime_us) for ~50 ms a second.
                    let wake = due.saturating_sub(TRIGGER_MARGIN_NS);
                    let lead = self.cfg.connection_lead_ns;
                    if lead > TRIGGER_MARGIN_NS && due.saturating_sub(lead) > now_ns() {
                        crate::clock::sleep_until(due - lead);
                    }
                    if lead > 0 {
                        let t0 = now_ns();
                        self.ports.update_connections();
                        self.stats.connect.saturating_record(now_ns() - t0);
                    }
                    if wake > now_ns() {
                        crate::clock::sleep_until(wake);
                    }
                    poll_until::<_, anyhow::Error>(self.cfg.rt.poll_spin_ns, due + p / 2, || {
                        self.latest_state()
                    })?
                }
            };
            if let Some(o) = self.stopped() {
                return Ok(o);
            }
            if let Some(o) = self.new_plant(k) {
                return Ok(o);
            }
            let woke = now_ns();
            let (input, planned) = match got {
                Some(s) => match self.check.check(&s, woke, None) {
                    Ok(()) => {
                        // The grid follows the earliest phase seen: a late first
                        // sample must not make every later one look early.
                        let on_grid = grid.release(s.tick.saturating_sub(tick0));
                        if s.stamp_ns < on_grid {
                            grid.start_ns = grid.start_ns.saturating_sub(on_grid - s.stamp_ns);
                        }
                        let missed = s.tick.saturating_sub(expected_tick);
                        if missed > 0 {
                            self.stats.skipped += missed;
                        }
                        expected_tick = s.tick + 1;
                        (Input::Fresh(s), grid.release(s.tick.saturating_sub(tick0)))
                    }
                    Err(r) => {
                        self.stats.rejected += 1;
                        self.last_reject = Some(r);
                        expected_tick += 1;
                        (Input::Rejected(None), due)
                    }
                },
                None => {
                    expected_tick += 1;
                    (Input::Stale, due)
                }
            };
            self.drain_ns = now_ns().saturating_sub(woke);
            let final_tick = k + 1 >= self.cfg.ticks;
            if let Some(o) = self.tick(k, planned, woke, input, final_tick)? {
                return Ok(o);
            }
            k += 1;
        }
        Ok(Outcome::Completed)
    }

    /// Newest valid state waiting (or the one given), else stale/rejected.
    fn take_newest(&mut self, pending: Option<PlantState>) -> Result<Input> {
        let newest = match self.latest_state()? {
            Some(s) => Some(s),
            None => pending,
        };
        if self.inbox.new_plant.is_some() {
            // Not validated, not counted: the caller ends the run.
            return Ok(Input::Stale);
        }
        Ok(match newest {
            None => Input::Stale,
            Some(s) => match self.check.check(&s, now_ns(), None) {
                Ok(()) => Input::Fresh(s),
                Err(r) => {
                    self.stats.rejected += 1;
                    self.last_reject = Some(r);
                    Input::Rejected(None)
                }
            },
        })
    }

    /// The safe output: the policy's choice, else the law's (zero torque).
    fn safe(&self) -> ControlOutput {
        self.policy
            .safe()
            .map_or_else(|| self.ctrl.safe_output(), |(o, ..)| o)
    }

    /// The last output sent, with what it answered (the law's safe output
    /// answering nothing before the first).
    fn last_sent(&self) -> Sent {
        self.policy
            .held()
            .unwrap_or((self.ctrl.safe_output(), 0, 0, 0.0))
    }

    fn miss_limit(&self) -> Option<Outcome> {
        let limit = self.cfg.max_consecutive_misses;
        (limit > 0 && self.stats.consecutive_misses >= limit).then(|| {
            Outcome::SafeStop(format!(
                "{} consecutive deadline misses (limit runtime.max_consecutive_misses = {limit}) at tick {}",
                self.stats.consecutive_misses, self.stats.ticks
            ))
        })
    }

    /// One tick: act on `input`, publish command and telemetry, measure.
    /// Returns an outcome when the loop must stop.
    fn tick(
        &mut self,
        k: u64,
        planned_ns: u64,
        woke_ns: u64,
        input: Input,
        final_tick: bool,
    ) -> Result<Option<Outcome>> {
        let mut tflags = 0u32;
        let mut cflags = 0u32;
        let mut compute_ns = 0u64;
        let decision = self.policy.decide(match input {
            Input::Fresh(_) => safety::Input::Fresh,
            Input::Stale => safety::Input::Stale,
            Input::Rejected(_) => safety::Input::Rejected,
        });
        let (out, state_tick, state_stamp, t) = match (decision, input) {
            (Decision::Step, Input::Fresh(s)) => {
                let obs = Observation {
                    tick: s.tick,
                    t: s.t,
                    q: Vector2::new(s.q[0], s.q[1]),
                    dq: Vector2::new(s.dq[0], s.dq[1]),
                    f_n: s.f_n,
                };
                let t0 = now_ns();
                let out = self.ctrl.step(&obs);
                compute_ns = now_ns() - t0;
                self.policy.stepped((out, s.tick, s.stamp_ns, s.t));
                (out, s.tick, s.stamp_ns, s.t)
            }
            _ => {
                if matches!(input, Input::Stale) {
                    self.stats.stale += 1;
                    tflags |= tf::STALE;
                } else {
                    tflags |= tf::REJECTED;
                }
                let (prev, mut pt, mut ps, mut ptime) = self.last_sent();
                if let Input::Rejected(Some(s)) = input {
                    // Lockstep: the answer to state k carries its tick and stamp.
                    (pt, ps) = (s.tick, s.stamp_ns);
                    if s.t.is_finite() {
                        ptime = s.t;
                    }
                }
                if decision == Decision::PlantLost {
                    if let Input::Rejected(Some(s)) = input {
                        self.stop_answer = Some((s.tick, s.stamp_ns));
                    }
                    let why = self
                        .last_reject
                        .map(|r| format!("; last sample rejected: {r}"))
                        .unwrap_or_default();
                    return Ok(Some(Outcome::SafeStop(format!(
                        "plant lost: no valid state for {} ticks (last valid state tick: {}; limit runtime.plant_lost_ticks){why}",
                        self.policy.run_without_state(),
                        self.check.last_tick().map_or("none".to_string(), |t| t.to_string())
                    ))));
                }
                let out = if decision == Decision::Safe {
                    tflags |= tf::SAFE;
                    cflags |= cf::SAFE;
                    self.stats.safe += 1;
                    self.safe()
                } else {
                    tflags |= tf::HOLD;
                    prev
                };
                (out, pt, ps, ptime)
            }
        };
        if out.saturated {
            tflags |= tf::SATURATED;
            cflags |= cf::SATURATED;
        }
        if final_tick {
            tflags |= tf::FINAL;
            cflags |= cf::FINAL;
        }
        let published = now_ns();
        self.last_command_ns = Some(published);
        self.ports.send_command(JointCommand {
            tick: state_tick,
            stamp_ns: published,
            tau: [out.tau.x, out.tau.y],
            state_stamp_ns: state_stamp,
            flags: cflags,
            reserved: 0,
        })?;
        self.policy.sent((out, state_tick, state_stamp, t));

        self.stats.ticks += 1;
        let deadline = planned_ns + self.cfg.deadline_ns;
        if self.cfg.mode != Mode::Lockstep && published > deadline {
            tflags |= tf::MISS;
            self.stats.miss(1);
        } else {
            self.stats.hit();
        }
        let timing = TickTiming {
            lateness_ns: woke_ns as i64 - planned_ns as i64,
            compute_ns,
            cycle_ns: self.prev_release.map(|p| woke_ns.saturating_sub(p)),
            state_age_ns: if state_stamp == 0 {
                0
            } else {
                published.saturating_sub(state_stamp)
            },
            fresh: matches!(input, Input::Fresh(_)),
        };
        self.prev_release = Some(woke_ns);
        self.ports.send_telemetry(Telemetry {
            tick: k,
            state_tick,
            t,
            x_ref: [out.x_ref.x, out.x_ref.y],
            x_cmd: [out.x_cmd.x, out.x_cmd.y],
            f_ref: out.f_ref,
            gains_position: out.gains.position,
            gains_force: out.gains.force,
            tau: [out.tau.x, out.tau.y],
            lateness_ns: timing.lateness_ns,
            compute_ns,
            cycle_ns: timing.cycle_ns.unwrap_or(0),
            state_age_ns: timing.state_age_ns,
            misses: self.stats.misses,
            stale: self.stats.stale,
            rejected: self.stats.rejected,
            consecutive_misses: self.stats.consecutive_misses,
            flags: tflags,
        })?;
        let sent = now_ns();
        self.stats.drain.saturating_record(self.drain_ns);
        self.stats
            .send
            .saturating_record(sent.saturating_sub(published));
        if self.cfg.mode != Mode::Lockstep {
            // The tick's command is out: a subscriber that joined or left
            // since the last update is paid here, off the critical path,
            // instead of in the next tick's send.
            self.ports.update_connections();
            self.stats
                .connect
                .saturating_record(now_ns().saturating_sub(sent));
        }
        self.started(woke_ns);
        if let Some(s0) = self.loop_start {
            self.stats.elapsed_ns = now_ns() - s0;
        }
        self.stats.hist.record(&timing);
        self.hlog.record(published, &timing);
        Ok(self.miss_limit())
    }

    /// A release skipped after an overrun: no command, counted as a miss, and
    /// a telemetry sample (flags MISS | SKIPPED) so every tick is accounted for.
    fn skip(&mut self, k: u64, planned_ns: u64) -> Result<()> {
        self.stats.ticks += 1;
        self.stats.skipped += 1;
        self.stats.miss(1);
        let (out, state_tick, _, t) = self.last_sent();
        self.ports.send_telemetry(Telemetry {
            tick: k,
            state_tick,
            t,
            x_ref: [out.x_ref.x, out.x_ref.y],
            x_cmd: [out.x_cmd.x, out.x_cmd.y],
            f_ref: out.f_ref,
            gains_position: out.gains.position,
            gains_force: out.gains.force,
            tau: [out.tau.x, out.tau.y],
            lateness_ns: now_ns() as i64 - planned_ns as i64,
            compute_ns: 0,
            cycle_ns: 0,
            state_age_ns: 0,
            misses: self.stats.misses,
            stale: self.stats.stale,
            rejected: self.stats.rejected,
            consecutive_misses: self.stats.consecutive_misses,
            flags: tf::MISS | tf::SKIPPED,
        })?;
        Ok(())
    }

    /// Publishes the safe command with SAFE_STOP, then keeps the ports for a
    /// few periods so that the plant reads it (best effort: the loop is ending).
    fn send_safe_stop(&mut self) {
        let out = self.safe();
        let (tick, stamp) = self
            .stop_answer
            .or(self.policy.held().map(|(_, t, s, _)| (t, s)))
            .unwrap_or((0, 0));
        let _ = self.ports.send_command(JointCommand {
            tick,
            stamp_ns: now_ns(),
            tau: [out.tau.x, out.tau.y],
            state_stamp_ns: stamp,
            flags: cf::SAFE_STOP | cf::SAFE | cf::FINAL,
            reserved: 0,
        });
        let linger =
            (SAFE_STOP_LINGER_PERIODS * self.cfg.period_ns).clamp(1_000_000, 1_000_000_000);
        std::thread::sleep(std::time::Duration::from_nanos(linger));
    }
}
