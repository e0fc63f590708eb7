//! The in-process closed loop: the same `Plant::step` and `Controller::step` the
//! processes use, called one after the other, plus the robustness sweep of
//! issue 3 (surface stiffness × force set-point × sensor noise).
//!
//! Per tick k: the plant's sample at t_k is observed, the controller computes
//! τ_k from it, the record of the tick is passed to the sink, then the plant
//! integrates one period with τ_k held (zero-order hold, no extra delay).

use controller::{ControlOutput, Controller, ControllerError, Observation};
use plant_sim::{Plant, PlantSample};
use serde::Serialize;
use shared::scenario::ControllerKind;
use shared::{Scenario, ScenarioError};

use crate::metrics::Metrics;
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

/// Runs a scenario and keeps every record.
pub fn run_collect(
    scenario: &Scenario,
    kind: ControllerKind,
) -> Result<Vec<TickRecord>, ControllerError> {
    let mut out = Vec::with_capacity(usize::try_from(scenario.ticks()).unwrap_or(0));
    run(scenario, kind, |r| out.push(*r))?;
    Ok(out)
}

/// Why a sweep could not run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A varied scenario did not validate.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The controller could not be built.
    #[error(transparent)]
    Controller(#[from] ControllerError),
}

/// Surface stiffnesses of the robustness sweep (N/m).
pub const SWEEP_STIFFNESS: [f64; 3] = [2e3, 1e4, 5e4];
/// Force set-points of the robustness sweep (N).
pub const SWEEP_SETPOINT: [f64; 3] = [5.0, 10.0, 20.0];
/// Force-sensor noise levels of the robustness sweep (N, standard deviation).
pub const SWEEP_NOISE: [f64; 2] = [0.0, 0.02];
/// A sweep run must settle (±5 % band) within this time (s).
pub const SWEEP_SETTLE_S: f64 = 3.0;
/// A run is "bounded" if the tip never strays farther than this from its
/// force-adjusted reference (m) and every recorded value is finite.
pub const SWEEP_MAX_DEVIATION_M: f64 = 0.02;

/// One run of the robustness sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepRow {
    /// Controller.
    pub controller: String,
    /// Surface stiffness (N/m).
    pub stiffness: f64,
    /// Force set-point (N).
    pub setpoint: f64,
    /// Sensor noise (N).
    pub noise: f64,
    /// Every value finite and the tip within `SWEEP_MAX_DEVIATION_M` of x_cmd.
    pub bounded: bool,
    /// Largest |x_cmd − x| over the run (m).
    pub max_deviation_m: f64,
    /// Largest |f_n − f_ref| after 3 s (N).
    pub max_force_err_after_3s_n: f64,
    /// The run's metrics.
    pub metrics: Metrics,
}

impl SweepRow {
    /// Bounded and settled within `SWEEP_SETTLE_S`.
    pub fn ok(&self) -> bool {
        self.bounded
            && self
                .metrics
                .force_settling_s
                .is_some_and(|t| t <= SWEEP_SETTLE_S)
    }
}

/// One sweep point: `base` with the surface stiffness, the force set-point and
/// the sensor noise replaced.
pub fn sweep_point(
    base: &Scenario,
    kind: ControllerKind,
    stiffness: f64,
    setpoint: f64,
    noise: f64,
) -> Result<SweepRow, SweepError> {
    let mut spec = base.spec().clone();
    spec.surface.stiffness = stiffness;
    spec.controller.force_setpoint = setpoint;
    spec.sensor.noise_std = noise;
    let s = Scenario::from_spec(
        spec,
        &format!(
            "{} (k = {stiffness}, f = {setpoint}, noise = {noise})",
            base.name
        ),
    )?;
    let recs = run_collect(&s, kind)?;
    let mut finite = true;
    let mut max_dev: f64 = 0.0;
    let mut max_f: f64 = 0.0;
    for r in &recs {
        finite &=
            r.x.iter()
                .chain(&r.q)
                .chain(&r.dq)
                .chain(&r.tau)
                .all(|v| v.is_finite())
                && r.f_n.is_finite();
        max_dev = max_dev.max((r.x_cmd[0] - r.x[0]).hypot(r.x_cmd[1] - r.x[1]));
        if r.t >= SWEEP_SETTLE_S {
            max_f = max_f.max((r.f_n - r.f_ref).abs());
        }
    }
    Ok(SweepRow {
        controller: kind.name().to_string(),
        stiffness,
        setpoint,
        noise,
        bounded: finite && max_dev <= SWEEP_MAX_DEVIATION_M,
        max_deviation_m: max_dev,
        max_force_err_after_3s_n: max_f,
        metrics: Metrics::compute(&recs, &s),
    })
}

/// The full robustness sweep of issue 3 for one controller on `base`
/// (normally `scenarios/paper.toml`): stiffness {2e3, 1e4, 5e4} N/m ×
/// set-point {5, 10, 20} N × noise {0, 0.02} N, 18 runs, in that order.
pub fn robustness_sweep(
    base: &Scenario,
    kind: ControllerKind,
) -> Result<Vec<SweepRow>, SweepError> {
    let mut rows = Vec::with_capacity(18);
    for &k in &SWEEP_STIFFNESS {
        for &f in &SWEEP_SETPOINT {
            for &n in &SWEEP_NOISE {
                rows.push(sweep_point(base, kind, k, f, n)?);
            }
        }
    }
    Ok(rows)
}
