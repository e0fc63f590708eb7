//! The in-process closed loop: the same `Plant::step` and `Controller::step` the
//! processes use, called one after the other. (Stub; the controller work owns it.)

use controller::{ControlOutput, Controller, ControllerError, Observation};
use plant_sim::{Plant, PlantSample};
use shared::scenario::ControllerKind;
use shared::Scenario;

use crate::record::TickRecord;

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

/// The record of one tick.
pub fn record(s: &PlantSample, o: &ControlOutput) -> TickRecord {
    TickRecord {
        tick: s.tick,
        t: s.t,
        q: [s.q.x, s.q.y],
        dq: [s.dq.x, s.dq.y],
        x: [s.ee.x, s.ee.y],
        x_ref: [o.x_ref.x, o.x_ref.y],
        x_cmd: [o.x_cmd.x, o.x_cmd.y],
        f_n: s.f_n,
        f_ref: o.f_ref,
        tau: [o.tau.x, o.tau.y],
        gains_position: o.gains.position,
        gains_force: o.gains.force,
        penetration: s.penetration,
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
