//! The closed loop with the realtime run's failures injected on a schedule
//! ([`FaultSchedule`]), around the processes' own input policy and command
//! guard.

use controller::{ControlOutput, Controller, ControllerError};
use nalgebra::Vector2;
use plant_sim::{Plant, PlantSample};
use serde::Serialize;
use shared::delay::{DelayLog, DelaySummary};
use shared::msg::{command_flags as cf, JointCommand};
use shared::safety::{self, CommandGuard, Decision, Envelope, InputPolicy, Violation};
use shared::scenario::ControllerKind;
use shared::Scenario;

use runfolder::record::TickRecord;

use super::{envelope_reading, observe, record};

/// A failure of the realtime loop, injected at one tick by [`run_with_faults`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fault {
    /// The plant's sample of this tick never reaches the controller.
    StateLost,
    /// The sample of this tick becomes visible to the controller this many
    /// releases late (a newer sample visible by then supersedes it).
    StateLate(u32),
    /// The controller misses this release (an overrun): no command is sent,
    /// the plant holds the previous one.
    ReleaseMissed,
    /// The command of this release reaches the plant this many periods late
    /// (the plant holds its previous command meanwhile).
    CommandLate(u32),
    /// The plant is descheduled for this many periods from this tick on, then
    /// catches up: it steps the missed periods back to back with the newest
    /// command it has by then and publishes their samples at once (what
    /// `plant_sim`'s realtime loop does after oversleeping). The controller
    /// sees no new state meanwhile.
    PlantStall(u32),
}

/// Which faults happen at which tick: rules `fault` at `first`,
/// `first + every`, … before `until`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaultSchedule {
    rules: Vec<Rule>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Rule {
    fault: Fault,
    first: u64,
    every: u64,
    until: u64,
}

impl FaultSchedule {
    /// No fault: [`run_with_faults`] is then [`run`](super::run).
    pub fn none() -> Self {
        Self::default()
    }

    /// Adds `fault` at `tick`.
    pub fn with(self, tick: u64, fault: Fault) -> Self {
        self.every(fault, tick, 1, tick.saturating_add(1))
    }

    /// Adds `fault` at `first`, `first + every`, … before `until`
    /// (`every` 0 counts as 1).
    pub fn every(mut self, fault: Fault, first: u64, every: u64, until: u64) -> Self {
        self.rules.push(Rule {
            fault,
            first,
            every: every.max(1),
            until,
        });
        self
    }

    /// True when nothing is injected.
    pub fn is_empty(&self) -> bool {
        self.rules.is_empty()
    }

    /// The faults at `tick`, in the order their rules were added.
    pub fn at(&self, tick: u64) -> impl Iterator<Item = Fault> + '_ {
        self.rules
            .iter()
            .filter(move |r| {
                tick >= r.first && tick < r.until && (tick - r.first).is_multiple_of(r.every)
            })
            .map(|r| r.fault)
    }
}

impl Fault {
    /// The schedule's spelling of the fault: `lost`, `late:2`, `stall:8`, ...
    fn spec(self) -> String {
        match self {
            Self::StateLost => "lost".into(),
            Self::StateLate(d) => format!("late:{d}"),
            Self::ReleaseMissed => "miss".into(),
            Self::CommandLate(d) => format!("cmd-late:{d}"),
            Self::PlantStall(d) => format!("stall:{d}"),
        }
    }

    /// What the fault does, for messages.
    fn what(self) -> &'static str {
        match self {
            Self::StateLost => "state lost",
            Self::StateLate(_) => "state late",
            Self::ReleaseMissed => "release missed",
            Self::CommandLate(_) => "command late",
            Self::PlantStall(_) => "plant stalled",
        }
    }
}

impl std::fmt::Display for Rule {
    /// The rule in the schedule's grammar, `KIND[:N]@TICK[/EVERY[..UNTIL]]`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}@{}", self.fault.spec(), self.first)?;
        if self.until == self.first.saturating_add(1) {
            return Ok(());
        }
        write!(f, "/{}", self.every)?;
        if self.until != u64::MAX {
            write!(f, "..{}", self.until)?;
        }
        Ok(())
    }
}

/// A fault schedule item that cannot inject anything into the run at hand.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("fault schedule item `{item}` ({what}) injects nothing: {why} (this run has ticks 0..={last}, {ticks} in all)")]
pub struct FaultRangeError {
    /// The item at fault, in the schedule's grammar.
    pub item: String,
    /// The fault, in words.
    pub what: &'static str,
    /// Why it injects nothing.
    pub why: String,
    /// The run's number of ticks (`scenario.ticks()`).
    pub ticks: u64,
    /// The run's last tick.
    pub last: u64,
}

impl FaultSchedule {
    /// Checks that every rule injects something into a run of `ticks` ticks
    /// (0 .. ticks − 1): a TICK within the run, an UNTIL after the TICK, and
    /// a delay N of at least 1 for `late`, `cmd-late` and `stall`. A rule
    /// that could inject nothing is a mistake in the schedule (a typo in a
    /// tick, a schedule meant for a longer run), not an experiment.
    pub fn check_run(&self, ticks: u64) -> Result<(), FaultRangeError> {
        for r in &self.rules {
            let err = |why: String| FaultRangeError {
                item: r.to_string(),
                what: r.fault.what(),
                why,
                ticks,
                last: ticks.saturating_sub(1),
            };
            if let Fault::StateLate(0) | Fault::CommandLate(0) | Fault::PlantStall(0) = r.fault {
                return Err(err("N = 0 delays nothing".into()));
            }
            if r.until <= r.first {
                return Err(err(format!(
                    "UNTIL {} is not after TICK {}, so no tick is in the rule",
                    r.until, r.first
                )));
            }
            if r.first >= ticks {
                return Err(err(format!(
                    "TICK {} is past the run's last tick {}",
                    r.first,
                    ticks.saturating_sub(1)
                )));
            }
        }
        Ok(())
    }
}

/// Why a fault schedule could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("fault schedule item `{item}`: {why} (expected KIND[:N]@TICK[/EVERY[..UNTIL]], KIND one of lost, late:N, miss, cmd-late:N, stall:N)")]
pub struct FaultParseError {
    /// The item at fault.
    pub item: String,
    /// What is wrong with it.
    pub why: &'static str,
}

impl FaultSchedule {
    /// Reads a schedule from comma-separated items `KIND[:N]@TICK[/EVERY[..UNTIL]]`:
    /// `lost@500` (state 500 lost), `late:2@500` (state 500 two releases
    /// late), `miss@500` (release 500 missed), `cmd-late:1@500` (command 500
    /// one period late), `stall:10@500` (plant stalled 10 periods from 500);
    /// `/EVERY` repeats the fault every EVERY ticks before UNTIL (default: to
    /// the end of the run).
    pub fn parse(text: &str) -> Result<Self, FaultParseError> {
        let mut out = Self::none();
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let err = |why| FaultParseError {
                item: item.to_string(),
                why,
            };
            let (kind, when) = item.split_once('@').ok_or_else(|| err("no `@TICK`"))?;
            let (name, arg) = match kind.split_once(':') {
                Some((n, a)) => (n, Some(a.parse::<u32>().map_err(|_| err("bad count N"))?)),
                None => (kind, None),
            };
            let fault = match (name, arg) {
                ("lost", None) => Fault::StateLost,
                ("late", Some(d)) => Fault::StateLate(d),
                ("miss", None) => Fault::ReleaseMissed,
                ("cmd-late", Some(d)) => Fault::CommandLate(d),
                ("stall", Some(d)) => Fault::PlantStall(d),
                _ => return Err(err("unknown kind or missing/extra `:N`")),
            };
            let num = |t: &str| t.parse::<u64>().map_err(|_| err("bad tick number"));
            match when.split_once('/') {
                None => out = out.with(num(when)?, fault),
                Some((first, rep)) => {
                    let (every, until) = match rep.split_once("..") {
                        Some((e, u)) => (num(e)?, num(u)?),
                        None => (num(rep)?, u64::MAX),
                    };
                    if every == 0 {
                        return Err(err("EVERY must be > 0"));
                    }
                    out = out.every(fault, num(first)?, every, until);
                }
            }
        }
        Ok(out)
    }
}

/// Why the controller gave up in [`run_with_faults`], as the controller
/// process would.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopCause {
    /// `runtime.plant_lost_ticks` releases without a new state.
    PlantLost,
    /// `runtime.max_consecutive_misses` missed releases in a row (the limit).
    Misses(u32),
    /// A limit of the safety envelope (`[safety]`) broken for its hold.
    Envelope(Violation),
}

/// What the controller and the plant went through in [`run_with_faults`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct FaultCounts {
    /// Releases that stepped the law on a new state.
    pub fresh: u64,
    /// ... of which on a state older than the release (tick < release).
    pub old_states: u64,
    /// Releases without a new state (`STALE` in a process run).
    pub stale: u64,
    /// Stale releases that repeated the last command (`HOLD`).
    pub held: u64,
    /// Stale releases that commanded the safe output (`SAFE`).
    pub safe: u64,
    /// Releases the controller missed (`SKIPPED`).
    pub missed: u64,
    /// Plant steps in the plant's own safe behaviour (command timeout).
    pub plant_safe: u64,
    /// Largest tick gap between two states the law stepped on.
    pub max_gap: u64,
    /// The release at which the controller gave up and sent the safe stop;
    /// none after it. For [`StopCause::PlantLost`] that release is counted
    /// in `stale`, neither `held` nor `safe`; for [`StopCause::Misses`] in
    /// `missed` (the miss that reached the limit); for
    /// [`StopCause::Envelope`] in `fresh` (it stepped the law and sent its
    /// command, then the safe stop).
    pub safe_stop_at: Option<u64>,
    /// Why, when `safe_stop_at` is set.
    pub stop_cause: Option<StopCause>,
    /// The last state the law stepped on before the safe stop.
    pub last_state: Option<u64>,
    /// Releases after the safe stop: the controller process has exited
    /// (exit 1, safe stop; 3, the safety envelope) and runs none of them.
    pub after_stop: u64,
    /// Releases of the run (`scenario.ticks()`): `fresh + stale + missed +
    /// after_stop`.
    pub releases: u64,
}

impl StopCause {
    /// Why the controller stopped, the one wording of [`FaultCounts::outcome`]
    /// and of the `faults injected` line.
    fn describe(self) -> String {
        match self {
            StopCause::Misses(limit) => format!(
                "{limit} consecutive missed releases (limit runtime.max_consecutive_misses = {limit})"
            ),
            StopCause::PlantLost => {
                "plant lost (no new state for runtime.plant_lost_ticks releases)".to_string()
            }
            StopCause::Envelope(v) => v.to_string(),
        }
    }
}

impl FaultCounts {
    /// How the controller process would have ended the run, as a
    /// `summary.json` `outcome`: `completed`, or `safe stop: <cause> at
    /// release k` (the sim's words: the controller's own name the tick and
    /// its counters differently); a stop by the safety envelope in the
    /// controller's own words (`safety envelope: …`).
    pub fn outcome(&self) -> String {
        match (self.safe_stop_at, self.stop_cause) {
            (Some(_), Some(StopCause::Envelope(v))) => v.to_string(),
            (Some(k), Some(cause)) => format!("safe stop: {} at release {k}", cause.describe()),
            _ => "completed".to_string(),
        }
    }
}

impl std::fmt::Display for FaultCounts {
    /// The `fnnpid sim: faults injected: …` line: every release accounted
    /// for, the safe stop (when the controller would have stopped) included.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} fresh ({} on old states), {} stale ({} held, {} safe",
            self.fresh, self.old_states, self.stale, self.held, self.safe
        )?;
        // A plant-lost stop is a stale release; a miss-limit stop is missed.
        if self.stop_cause == Some(StopCause::PlantLost) {
            write!(f, ", 1 safe stop")?;
        }
        write!(f, "), {} missed releases", self.missed)?;
        if let Some(k) = self.safe_stop_at {
            let last = self
                .last_state
                .map_or_else(|| "none".to_string(), |s| s.to_string());
            let why = self
                .stop_cause
                .map_or_else(String::new, StopCause::describe);
            let code = match self.stop_cause {
                Some(StopCause::Envelope(_)) => shared::safety::envelope::ENVELOPE_EXIT_CODE,
                _ => 1,
            };
            write!(
                f,
                ", then the controller's safe stop at release {k} ({why}; last state stepped \
                 on: {last}), where the controller process exits {code}: the {} releases \
                 after it ran nothing",
                self.after_stop
            )?;
        }
        write!(
            f,
            "; {} releases in all, {} plant steps in safe mode, largest gap {} ticks",
            self.releases, self.plant_safe, self.max_gap
        )
    }
}

/// A command on its way to the plant.
#[derive(Debug, Clone, Copy)]
struct InFlight {
    release: u64,
    /// The tick of the state it answers, as its `JointCommand::tick` would
    /// be in a process run (a held or safe command repeats the last one's).
    answers: u64,
    tau: Vector2<f64>,
    flags: u32,
    arrives: u64,
}

/// The realtime plant around [`Plant`]: each period it offers the commands
/// that arrived to the plant's [`CommandGuard`] (as
/// `plant_sim::process::run_realtime` does) and applies the guard's torque.
struct RealtimePlant {
    plant: Plant,
    samples: Vec<PlantSample>,
    visible_from: Vec<u64>,
    applied: Vec<Vector2<f64>>,
    guard: CommandGuard,
    /// Commands arriving up to this period were offered.
    delivered: u64,
    plant_safe: u64,
}

impl RealtimePlant {
    /// Steps until sample `upto` exists; every sample produced now is
    /// published at period `now` (visible `late` releases later).
    fn catch_up(&mut self, upto: u64, now: u64, cmds: &[InFlight], late: impl Fn(u64) -> u64) {
        while (self.samples.len() as u64) <= upto {
            let k = self.samples.len() as u64;
            // The commands that arrived since the last step, in release
            // order. A command carries its release as tick, and has no stamps:
            // the guard refuses one older than the one applied, as the
            // realtime plant refuses out-of-order commands.
            for c in cmds
                .iter()
                .filter(|c| c.arrives > self.delivered && c.arrives <= now)
            {
                let cmd = JointCommand {
                    tick: c.release,
                    tau: [c.tau.x, c.tau.y],
                    flags: c.flags,
                    ..JointCommand::default()
                };
                let _ = self.guard.offer(&cmd, u64::MAX, 0, k);
            }
            self.delivered = self.delivered.max(now);
            let last = self.plant.sample();
            let a = self.guard.torque(k, [last.dq.x, last.dq.y], last.f_n);
            if a.safe {
                self.plant_safe += 1;
            }
            // The guard knows the command by its release; the state reports
            // the tick that command answers.
            let answers = a.command_tick.and_then(|r| {
                cmds.binary_search_by_key(&r, |c| c.release)
                    .ok()
                    .map(|i| cmds[i].answers)
            });
            let applied = Vector2::new(a.tau[0], a.tau[1]);
            self.applied.push(applied);
            self.plant.step_command(applied, answers);
            self.samples.push(self.plant.sample());
            self.visible_from.push(now.saturating_add(late(k)));
        }
    }
}

/// [`run_collect`](super::run_collect) with `faults` injected, the controller's input policy
/// (`runtime.stale_ticks`, `runtime.safe_policy`, `runtime.plant_lost_ticks`:
/// hold the last command, then the safe output, then the safe stop) and the
/// realtime plant's command guard (hold, timeout, safe stop), and the
/// controller's miss limit (`runtime.max_consecutive_misses` missed releases
/// in a row: the safe stop). Per period k:
/// the plant steps to sample k (unless stalled), then the controller's
/// release k takes the newest visible state. After a safe stop the
/// controller sends nothing more (the process has ended).
///
/// Record k holds the true plant sample of tick k, the controller's output of
/// release k (the last one sent if the release was missed or held; its
/// references re-sampled at t_k, with the force shift it carries, when it was
/// not computed from sample k), and as `tau` the torque the plant applied
/// from sample k to k+1.
pub fn run_with_faults(
    scenario: &Scenario,
    kind: ControllerKind,
    faults: &FaultSchedule,
) -> Result<(Vec<TickRecord>, FaultCounts), ControllerError> {
    run_with_faults_and_delay(scenario, kind, faults).map(|(r, c, _)| (r, c))
}

/// [`run_with_faults`], with the loop delay the law measured
/// (`summary.json` `delay`).
pub fn run_with_faults_and_delay(
    scenario: &Scenario,
    kind: ControllerKind,
    faults: &FaultSchedule,
) -> Result<(Vec<TickRecord>, FaultCounts, DelaySummary), ControllerError> {
    let n = scenario.ticks();
    let cap = usize::try_from(n + 1).unwrap_or(0);
    let rt = &scenario.runtime;
    let mut ctrl = Controller::new(scenario, kind)?;
    let late_state = |k: u64| -> u64 {
        faults
            .at(k)
            .map(|f| match f {
                Fault::StateLost => u64::MAX,
                Fault::StateLate(d) => u64::from(d),
                _ => 0,
            })
            .max()
            .unwrap_or(0)
    };
    let first = Plant::new(scenario);
    let mut plant = RealtimePlant {
        samples: Vec::with_capacity(cap),
        visible_from: Vec::with_capacity(cap),
        applied: Vec::with_capacity(cap),
        guard: CommandGuard::for_scenario(scenario),
        delivered: 0,
        plant_safe: 0,
        plant: first,
    };
    plant.samples.push(plant.plant.sample());
    plant.visible_from.push(late_state(0));
    let mut cmds: Vec<InFlight> = Vec::with_capacity(cap);
    let mut outs: Vec<ControlOutput> = Vec::with_capacity(cap);
    // Telemetry's `delay_measured` at each release.
    let mut measured: Vec<u32> = Vec::with_capacity(cap);
    let mut delay = DelayLog::new(scenario.controller.delay.declared_periods);
    // The tick a held or safe command repeats (0 before any: the process's).
    let mut last_answer = 0u64;
    let mut fresh: Vec<bool> = Vec::with_capacity(cap);
    let mut counts = FaultCounts::default();
    let mut stalled_until = 0u64;
    let mut consumed: Option<u64> = None;
    let mut policy = InputPolicy::<ControlOutput>::new(rt);
    let mut env = Envelope::for_law(scenario, kind);
    let miss_limit = rt.max_consecutive_misses(&scenario.timing);
    let mut misses_in_a_row = 0u32;
    for k in 0..n {
        for f in faults.at(k) {
            if let Fault::PlantStall(d) = f {
                stalled_until = stalled_until.max(k + u64::from(d));
            }
        }
        if k > 0 && k >= stalled_until {
            plant.catch_up(k, k, &cmds, late_state);
        }
        let stopped = counts.safe_stop_at.is_some();
        if stopped || faults.at(k).any(|f| f == Fault::ReleaseMissed) {
            if stopped {
                counts.after_stop += 1;
                outs.push(policy.held().unwrap_or_else(|| ctrl.safe_output()));
            } else {
                counts.missed += 1;
                misses_in_a_row = misses_in_a_row.saturating_add(1);
                if miss_limit > 0 && misses_in_a_row >= miss_limit {
                    // The controller's miss limit: no command for the missed
                    // release, then the safe stop (the process exits 1).
                    counts.safe_stop_at = Some(k);
                    counts.stop_cause = Some(StopCause::Misses(miss_limit));
                    counts.last_state = consumed;
                    let out = policy.safe().unwrap_or_else(|| ctrl.safe_output());
                    cmds.push(InFlight {
                        release: k,
                        answers: last_answer,
                        tau: out.tau,
                        flags: cf::SAFE_STOP | cf::SAFE | cf::FINAL,
                        arrives: k + 1,
                    });
                    outs.push(out);
                } else {
                    outs.push(policy.held().unwrap_or_else(|| ctrl.safe_output()));
                }
            }
            measured.push(delay.last_measured());
            fresh.push(false);
            continue;
        }
        misses_in_a_row = 0;
        // The newest sample visible at release k.
        let produced = plant.samples.len() as u64;
        let newest = (0..produced)
            .rev()
            .take_while(|s| consumed.is_none_or(|c| *s > c))
            .find(|s| plant.visible_from[*s as usize] <= k);
        let decision = policy.decide(match newest {
            Some(_) => safety::Input::Fresh,
            None => safety::Input::Stale,
        });
        let mut flags = 0;
        let mut envelope_stop = false;
        let out = match (decision, newest) {
            (Decision::Step, Some(s)) => {
                counts.fresh += 1;
                if s < k {
                    counts.old_states += 1;
                }
                if let Some(c) = consumed {
                    counts.max_gap = counts.max_gap.max(s - c);
                }
                consumed = Some(s);
                last_answer = s;
                let o = ctrl.step(&observe(&plant.samples[s as usize]));
                delay.step(o.delay.measured, o.delay.declared);
                policy.stepped(o);
                if let Some(v) = env.check(&envelope_reading(k, &plant.samples[s as usize], &o)) {
                    // The controller process sends this tick's command,
                    // then the safe stop, and exits.
                    counts.safe_stop_at = Some(k);
                    counts.stop_cause = Some(StopCause::Envelope(v));
                    counts.last_state = consumed;
                    envelope_stop = true;
                }
                o
            }
            (Decision::Hold, _) => {
                counts.stale += 1;
                counts.held += 1;
                policy.held().unwrap_or_else(|| ctrl.safe_output())
            }
            (Decision::PlantLost, _) => {
                // The controller stops: its last command is the safe stop.
                counts.stale += 1;
                counts.safe_stop_at = Some(k);
                counts.stop_cause = Some(StopCause::PlantLost);
                counts.last_state = consumed;
                flags = cf::SAFE_STOP | cf::SAFE | cf::FINAL;
                policy.safe().unwrap_or_else(|| ctrl.safe_output())
            }
            _ => {
                counts.stale += 1;
                counts.safe += 1;
                policy.safe().unwrap_or_else(|| ctrl.safe_output())
            }
        };
        let late = faults
            .at(k)
            .map(|f| match f {
                Fault::CommandLate(d) => u64::from(d),
                _ => 0,
            })
            .max()
            .unwrap_or(0);
        cmds.push(InFlight {
            release: k,
            answers: last_answer,
            tau: out.tau,
            flags,
            arrives: k + 1 + late,
        });
        policy.sent(out);
        if envelope_stop {
            let safe = policy.safe().unwrap_or_else(|| ctrl.safe_output());
            cmds.push(InFlight {
                release: k,
                answers: last_answer,
                tau: safe.tau,
                flags: cf::SAFE_STOP | cf::SAFE | cf::FINAL,
                arrives: k + 1 + late,
            });
        }
        outs.push(out);
        measured.push(delay.last_measured());
        fresh.push(newest == Some(k));
    }
    // The step after the last sample, so every record has its applied torque.
    plant.catch_up(n, n.max(stalled_until), &cmds, late_state);
    counts.plant_safe = plant.plant_safe;
    counts.releases = n;
    let recs = outs
        .iter()
        .enumerate()
        .map(|(k, o)| {
            let s = &plant.samples[k];
            let mut r = record(s, o, measured[k]);
            r.tau = [plant.applied[k].x, plant.applied[k].y];
            if !fresh[k] {
                // A held or missed release, or one on an older state: what it
                // stood for at this tick is the reference now, shifted by the
                // force shift it carries.
                let now = ctrl.trajectory().sample(s.t).p;
                let cmd = now + (o.x_cmd - o.x_ref);
                r.x_ref = [now.x, now.y];
                r.x_cmd = [cmd.x, cmd.y];
            }
            r
        })
        .collect();
    Ok((recs, counts, delay.summary()))
}

#[cfg(test)]
mod tests;
