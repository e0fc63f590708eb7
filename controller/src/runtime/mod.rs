//! The controller process loop in its three modes, one module each:
//!
//! * [`lockstep`]: wait for state `k`, compute, publish command `k`;
//!   simulated time, bit-identical to the in-process run;
//! * [`realtime`]: the controller owns the clock (absolute releases,
//!   skip-forward on overrun, a consecutive-miss limit);
//! * [`triggered`]: the device owns the clock; the loop releases on each new
//!   state;
//!
//! and [`tick`], what every mode does once a tick's input is decided (the
//! input policy, the command and telemetry, the measurements, the safety
//! envelope).
//!
//! In every mode a state of a new plant (another iceoryx2 publisher,
//! [`crate::origin`]) ends the run with the safe stop: a run does not resume
//! with another plant.
//!
//! Everything the loop touches is created before it; one tick allocates nothing.

mod lockstep;
mod realtime;
mod tick;
mod triggered;

use anyhow::{bail, Result};
use controller::{ControlOutput, Controller};
use shared::clock::poll_until;
use shared::msg::PlantState;
use shared::ports::ControllerPorts as Ports;
use shared::safety::{Envelope, InputPolicy, Violation};
use shared::scenario::RuntimeSpec;

use crate::clock::{now_ns, IntervalLog, Stats};
use crate::origin::Inbox;
use crate::validate::{Reject, StateCheck};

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
    /// A limit of the safety envelope (`[safety]`) was broken for its hold
    /// on a tick that stepped the law; the safe stop was commanded after
    /// that tick's command.
    Envelope(Violation),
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
    /// A command published more than this after its release is a row of
    /// `misses.csv` (ns; `--misses-over-us`, default the deadline).
    pub miss_threshold_ns: u64,
    /// Consecutive misses that trigger the safe stop (0: never).
    pub max_consecutive_misses: u32,
    /// The loop delay the laws assume when the device does not report one
    /// (`controller.delay.declared_periods`).
    pub declared_delay: u32,
    /// Runtime settings.
    pub rt: RuntimeSpec,
    /// The safety envelope, checked on every tick that steps the law.
    pub envelope: Envelope,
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

/// An output with the tick, stamp and sample time of the state it answers.
type Sent = (ControlOutput, u64, u64, f64);

/// One release of the loop, as the mode's wait found it.
#[derive(Debug, Clone, Copy)]
struct Release {
    /// The release slot (0 … ticks − 1).
    k: u64,
    /// When it was due (ns): the schedule's release, the device grid's, or
    /// in lockstep the state's stamp.
    planned_ns: u64,
    /// When the loop woke for it (ns).
    woke_ns: u64,
    /// Wake-up to the input decided (ns), the tick's drain phase: 0 in
    /// lockstep, where the loop wakes on the state itself.
    drain_ns: u64,
    /// The run's last slot: the command and telemetry carry `FINAL`.
    final_tick: bool,
}

/// The ports' connection update, timed into `stats.connect`.
fn update_connections(ports: &Ports, stats: &mut Stats) {
    let t0 = now_ns();
    ports.update_connections();
    stats.connect.saturating_record(now_ns().saturating_sub(t0));
}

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
    /// The safety envelope ([`shared::safety::Envelope`]).
    envelope: Envelope,
    /// The state tick the first command answered.
    first_command: Option<u64>,
    /// Settled whether the device reports the command it applied (a state
    /// did, or the warning that it does not was printed).
    applied_seen: bool,
    /// The device was found not to report the command it applied: the
    /// warning is printed after the loop.
    unreported: bool,
    /// How lockstep waits for the state ([`device::wait`]).
    lockstep: device::LockstepWait,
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
        let envelope = cfg.envelope;
        let stats = Stats::new()
            .with_declared_delay(cfg.declared_delay)
            .with_miss_threshold(cfg.miss_threshold_ns);
        Self {
            cfg,
            ports,
            ctrl,
            check: StateCheck::new(sensor_range).with_period(period_ns),
            stats,
            last_command_ns: None,
            hlog,
            policy,
            prev_release: None,
            last_reject: None,
            loop_start: None,
            inbox: Inbox::default(),
            stop_answer: None,
            envelope,
            first_command: None,
            applied_seen: false,
            unreported: false,
            lockstep: device::LockstepWait::default(),
        }
    }

    /// Lockstep waits as `wait` says (default: one CPU, yielding).
    pub fn with_lockstep(mut self, wait: device::LockstepWait) -> Self {
        self.lockstep = wait;
        self
    }

    /// Hands back the interval log to finish it.
    pub fn into_parts(self) -> (Stats, IntervalLog) {
        (self.stats, self.hlog)
    }

    /// Runs the whole scenario in the configured mode.
    pub fn run(&mut self) -> Result<Outcome> {
        let r = match self.cfg.mode {
            Mode::Lockstep => self.run_lockstep(),
            Mode::Realtime => self.run_on_first_state("plant", Self::run_realtime),
            Mode::Triggered => self.run_on_first_state("device", Self::run_triggered),
        };
        if self.unreported {
            shared::errln!(
                "controller: warning: the device does not report the command it applied (state flag \
                 APPLIED_REPORTED); the laws assume controller.delay.declared_periods = {}",
                self.cfg.declared_delay
            );
        }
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

    /// Waits until a plant publishes, then runs the clocked loop `run` from
    /// its first state. A stop signal first ends the run; the start-up
    /// timeout is an error naming `who` (`plant`, `device`) was not heard from.
    fn run_on_first_state(
        &mut self,
        who: &str,
        run: fn(&mut Self, PlantState) -> Result<Outcome>,
    ) -> Result<Outcome> {
        shared::errln!(
            "controller: waiting for the plant on `{}/state` ...",
            self.ports.prefix
        );
        let deadline = now_ns() + self.cfg.rt.startup_timeout_ms * 1_000_000;
        if let Some(s) = poll_until::<_, anyhow::Error>(0, deadline, || self.latest_state())? {
            return run(self, s);
        }
        if let Some(o) = self.stopped() {
            return Ok(o);
        }
        bail!(
            "no state from a {who} on `{}/state` within {} ms",
            self.ports.prefix,
            self.cfg.rt.startup_timeout_ms
        );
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
}
