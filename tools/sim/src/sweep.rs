//! The robustness sweep: the closed loop over surface stiffness × force
//! set-point × sensor noise, one row per point.

use controller::ControllerError;
use serde::Serialize;
use shared::safety::Violation;
use shared::scenario::ControllerKind;
use shared::{Scenario, ScenarioError};

use runfolder::metrics::Metrics;
use runfolder::record::TickRecord;

use super::run_collect_checked;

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
    /// The run's metrics (over the ticks run).
    pub metrics: Metrics,
    /// The safety envelope stopped the run (`[safety]`): it fails.
    pub stopped: Option<Violation>,
}

impl SweepRow {
    /// Not stopped by the safety envelope, bounded and settled within
    /// `SWEEP_SETTLE_S` ([`passes`]).
    pub fn ok(&self) -> bool {
        self.stopped.is_none() && passes(self.bounded, self.metrics.force_settling_s)
    }
}

/// The sweeps' pass rule: the run stayed bounded ([`bounded`]) and its force
/// settled within [`SWEEP_SETTLE_S`].
pub fn passes(bounded: bool, force_settling_s: Option<f64>) -> bool {
    bounded && force_settling_s.is_some_and(|t| t <= SWEEP_SETTLE_S)
}

/// Whether a run stayed bounded (every state and torque finite, the tip
/// within [`SWEEP_MAX_DEVIATION_M`] of its commanded position), and that
/// largest deviation (m): the sweeps' rule for "did not diverge".
pub fn bounded(recs: &[TickRecord]) -> (bool, f64) {
    let mut finite = true;
    let mut max_dev: f64 = 0.0;
    for r in recs {
        finite &=
            r.x.iter()
                .chain(&r.q)
                .chain(&r.dq)
                .chain(&r.tau)
                .all(|v| v.is_finite())
                && r.f_n.is_finite();
        max_dev = max_dev.max((r.x_cmd[0] - r.x[0]).hypot(r.x_cmd[1] - r.x[1]));
    }
    (finite && max_dev <= SWEEP_MAX_DEVIATION_M, max_dev)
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
    let (recs, end) = run_collect_checked(&s, kind)?;
    let (bounded, max_dev) = bounded(&recs);
    let max_f = recs
        .iter()
        .filter(|r| r.t >= SWEEP_SETTLE_S)
        .fold(0.0_f64, |m, r| m.max((r.f_n - r.f_ref).abs()));
    Ok(SweepRow {
        controller: kind.name().to_string(),
        stiffness,
        setpoint,
        noise,
        bounded,
        max_deviation_m: max_dev,
        max_force_err_after_3s_n: max_f,
        metrics: Metrics::compute(&recs, &s),
        stopped: end.stop,
    })
}

/// The points of the robustness sweep, (stiffness, set-point, noise):
/// [`SWEEP_STIFFNESS`] × [`SWEEP_SETPOINT`] × [`SWEEP_NOISE`], in that order.
pub fn sweep_points() -> Vec<(f64, f64, f64)> {
    let mut points = Vec::new();
    for &k in &SWEEP_STIFFNESS {
        for &f in &SWEEP_SETPOINT {
            for &n in &SWEEP_NOISE {
                points.push((k, f, n));
            }
        }
    }
    points
}

/// The full robustness sweep for one controller on `base` (normally
/// `scenarios/paper.toml`), one run per point of [`sweep_points`].
pub fn robustness_sweep(
    base: &Scenario,
    kind: ControllerKind,
) -> Result<Vec<SweepRow>, SweepError> {
    sweep_points()
        .into_iter()
        .map(|(k, f, n)| sweep_point(base, kind, k, f, n))
        .collect()
}
