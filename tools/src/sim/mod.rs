//! The in-process closed loop: the same `Plant::step` and `Controller::step` the
//! processes use, called one after the other, plus the robustness sweep
//! (surface stiffness × force set-point × sensor noise, [`sweep`]).
//!
//! Per tick k: the plant's sample at t_k is observed, the controller computes
//! τ_k from it, the record of the tick is passed to the sink, then the plant
//! integrates one period with τ_k held (zero-order hold, no extra delay).
//!
//! [`run_with_faults`] ([`faults`]) is the same loop with the realtime run's failures
//! injected on a schedule ([`FaultSchedule`]): lost or late states, missed
//! releases, late commands and plant stalls, with the controller's input
//! policy ([`shared::safety::InputPolicy`]) and the plant's command guard
//! ([`shared::safety::CommandGuard`]) around the same `Controller::step`: the
//! very rules the processes run, not copies. A failure seen once in a
//! realtime run becomes a deterministic experiment; with an empty schedule it
//! is [`run`] bit for bit.

use controller::{ControlOutput, Controller, ControllerError, Observation};
use plant_sim::{Plant, PlantSample};
use shared::scenario::ControllerKind;
use shared::Scenario;

use runfolder::record::TickRecord;

pub mod faults;
pub mod sweep;

pub use faults::{
    run_with_faults, Fault, FaultCounts, FaultParseError, FaultRangeError, FaultSchedule,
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
    }
}

/// The record of one tick: the sample as the state message the plant would
/// publish (one conversion, [`PlantSample::to_state`]) and the law's output.
pub fn record(s: &PlantSample, o: &ControlOutput) -> TickRecord {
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
    }
}

/// Runs a whole scenario with controller `kind`, calling `sink` once per tick
/// (ticks 0 .. scenario.ticks()), in order.
pub fn run(
    scenario: &Scenario,
    kind: ControllerKind,
    mut sink: impl FnMut(&TickRecord),
) -> Result<(), ControllerError> {
    let mut plant = Plant::new(scenario);
    let mut ctrl = Controller::new(scenario, kind)?;
    for _ in 0..scenario.ticks() {
        let s = plant.sample();
        let o = ctrl.step(&observe(&s));
        sink(&record(&s, &o));
        plant.step(o.tau);
    }
    Ok(())
}

/// Runs a scenario and keeps every record.
pub fn run_collect(
    scenario: &Scenario,
    kind: ControllerKind,
) -> Result<Vec<TickRecord>, ControllerError> {
    let mut out = Vec::with_capacity(usize::try_from(scenario.ticks()).unwrap_or(0));
    run(scenario, kind, |r| out.push(*r))?;
    Ok(out)
}
