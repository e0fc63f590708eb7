//! The in-process closed loop: the same `Plant::step` and `Controller::step` the
//! processes use, called one after the other, plus the robustness sweep
//! (surface stiffness × force set-point × sensor noise, [`sweep`]).
//!
//! Per tick k: the plant's sample at t_k is observed, the controller computes
//! τ_k from it, the record of the tick is passed to the sink, then the plant
//! integrates one period with τ_k held (zero-order hold; plus the device's
//! `device.command_delay_periods`), through the plant's command guard as
//! `plant_sim`'s lockstep loop applies it (so its device force limit holds
//! here too, and a lockstep run stays this run bit for bit).
//!
//! [`run_with_faults`] ([`faults`]) is the same loop with the realtime run's failures
//! injected on a schedule ([`FaultSchedule`]): lost or late states, missed
//! releases, late commands and plant stalls, with the controller's input
//! policy ([`shared::safety::InputPolicy`]) and the plant's command guard
//! ([`shared::safety::CommandGuard`]) around the same `Controller::step`: the
//! very rules the processes run, not copies. A failure seen once in a
//! realtime run becomes a deterministic experiment; with an empty schedule it
//! is [`run`] bit for bit.
//!
//! Both check the safety envelope ([`shared::safety::Envelope`], `[safety]`)
//! where the controller process does: on every tick that steps the law, with
//! the state it stepped on and its output ([`envelope_reading`]). A limit
//! broken for its hold ends [`run`] after that tick's record, as the
//! lockstep run ends (the controller's `SAFE_STOP`; [`run_checked`] says
//! which limit, where); [`run_with_faults`] goes on with the plant's safe
//! torque, as a realtime plant outlives its controller. Their records are
//! the same bit for bit before the stop tick, and at it but for `tau`, the
//! torque the plant applied (the fault simulation's: the safe torque).

use controller::{ControlOutput, Controller, ControllerError, Observation};
use nalgebra::Vector2;
use plant_sim::{Plant, PlantSample};
use shared::delay::{DelayLog, DelaySummary};
use shared::msg::JointCommand;
use shared::safety::{envelope, CommandGuard, Envelope, Peaks, Reading, Violation};
use shared::scenario::ControllerKind;
use shared::Scenario;

use runfolder::record::TickRecord;

pub mod faults;
pub mod sweep;

pub use faults::{
    run_with_faults, run_with_faults_and_delay, Fault, FaultCounts, FaultParseError,
    FaultRangeError, FaultSchedule,
};
pub use sweep::{
    bounded, passes, robustness_sweep, sweep_point, sweep_points, SweepError, SweepRow,
    SWEEP_MAX_DEVIATION_M, SWEEP_NOISE, SWEEP_SETPOINT, SWEEP_SETTLE_S, SWEEP_STIFFNESS,
};

/// Builds the observation the controller sees from a plant sample.
pub fn observe(s: &PlantSample) -> Observation {
    Observation {
        tick: s.tick,
        t: s.t,
        q: s.q,
        dq: s.dq,
        f_n: s.f_n,
        applied_age: s.applied_age(),
    }
}

/// The record of one tick: the sample as the state message the plant would
/// publish (one conversion, [`PlantSample::to_state`]), the law's output and
/// `delay_measured`, the last loop delay measured so far (telemetry's).
pub fn record(s: &PlantSample, o: &ControlOutput, delay_measured: u32) -> TickRecord {
    let st = s.to_state(0, 0);
    TickRecord {
        tick: st.tick,
        t: st.t,
        q: st.q,
        dq: st.dq,
        x: st.ee,
        x_ref: o.x_ref.into(),
        x_cmd: o.x_cmd.into(),
        f_n: st.f_n,
        f_ref: o.f_ref,
        tau: o.tau.into(),
        gains_position: o.gains.position,
        gains_force: o.gains.force,
        penetration: st.penetration,
        applied_age: TickRecord::applied_cell(st.applied()),
        delay_measured: f64::from(delay_measured),
        delay_used: f64::from(o.delay.used),
    }
}

/// What the safety envelope checks on release `tick` that stepped the law on
/// sample `s` with output `o`: the state as the plant publishes it
/// ([`PlantSample::to_state`]) and the output, as the controller process has
/// them.
pub fn envelope_reading(tick: u64, s: &PlantSample, o: &ControlOutput) -> Reading {
    let st = s.to_state(0, 0);
    Reading {
        tick,
        f_n: st.f_n,
        f_ref: o.f_ref,
        tracking_error_m: envelope::tracking_error(st.ee, o.x_cmd.into()),
        saturated: o.saturated,
        dq: st.dq,
    }
}

/// Runs a whole scenario with controller `kind`, calling `sink` once per tick
/// (ticks 0 .. scenario.ticks()), in order; returns the loop delay measured
/// (`summary.json` `delay`). A run the safety envelope stops ends after the
/// record of that tick: [`run_checked`] says so.
pub fn run(
    scenario: &Scenario,
    kind: ControllerKind,
    sink: impl FnMut(&TickRecord),
) -> Result<DelaySummary, ControllerError> {
    run_checked(scenario, kind, sink).map(|(d, _)| d)
}

/// What the safety envelope made of an in-process run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvelopeEnd {
    /// `Some` when a limit of `[safety]` was broken for its hold: the run's
    /// last record is that tick's (what `fnnpid run --mode lockstep` ends
    /// with, the same outcome at the same tick).
    pub stop: Option<Violation>,
    /// The worst values the envelope saw (docs/SAFETY.md's table).
    pub peaks: Peaks,
}

/// [`run`], with what the safety envelope made of it.
pub fn run_checked(
    scenario: &Scenario,
    kind: ControllerKind,
    mut sink: impl FnMut(&TickRecord),
) -> Result<(DelaySummary, EnvelopeEnd), ControllerError> {
    let mut plant = Plant::new(scenario);
    let mut ctrl = Controller::new(scenario, kind)?;
    let mut guard = CommandGuard::for_scenario(scenario);
    let mut delay = DelayLog::new(scenario.controller.delay.declared_periods);
    let mut env = Envelope::for_law(scenario, kind);
    for k in 0..scenario.ticks() {
        let s = plant.sample();
        let o = ctrl.step(&observe(&s));
        delay.step(o.delay.measured, o.delay.declared);
        sink(&record(&s, &o, delay.last_measured()));
        if let Some(v) = env.check(&envelope_reading(k, &s, &o)) {
            let end = EnvelopeEnd {
                stop: Some(v),
                peaks: env.peaks(),
            };
            return Ok((delay.summary(), end));
        }
        // As plant_sim's lockstep loop: command k accepted, then the guard's
        // torque of the period (the command's, or the safe one past the
        // device force limit).
        guard.accept(
            &JointCommand {
                tick: k,
                tau: [o.tau.x, o.tau.y],
                ..JointCommand::default()
            },
            k,
        );
        let a = guard.torque(k, [s.dq.x, s.dq.y], s.f_n);
        plant.step_command(Vector2::new(a.tau[0], a.tau[1]), a.command_tick);
    }
    let end = EnvelopeEnd {
        stop: None,
        peaks: env.peaks(),
    };
    Ok((delay.summary(), end))
}

/// Runs a scenario and keeps every record (up to a stop by the safety
/// envelope: [`run_collect_checked`]).
pub fn run_collect(
    scenario: &Scenario,
    kind: ControllerKind,
) -> Result<Vec<TickRecord>, ControllerError> {
    run_collect_checked(scenario, kind).map(|(r, _)| r)
}

/// [`run_collect`], with what the safety envelope made of it ([`run_checked`]).
pub fn run_collect_checked(
    scenario: &Scenario,
    kind: ControllerKind,
) -> Result<(Vec<TickRecord>, EnvelopeEnd), ControllerError> {
    let mut out = Vec::with_capacity(usize::try_from(scenario.ticks()).unwrap_or(0));
    let (_, end) = run_checked(scenario, kind, |r| out.push(*r))?;
    Ok((out, end))
}
