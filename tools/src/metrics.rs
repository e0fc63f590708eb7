//! Run metrics.
//!
//! INTERFACE STUB added on the `tools` branch so the `fnnpid` CLI compiles
//! before the controller work lands; the controller work owns this file and
//! replaces it (on merge, take the `control` side).

use serde::Serialize;
use shared::Scenario;

use crate::record::TickRecord;

/// The metrics of one run (keys of `summary.json` → `metrics`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Force settling time (s).
    pub force_settling_s: Option<f64>,
    /// Max force error over the steady interval (N).
    pub force_max_err_n: f64,
    /// Max tangential tracking error after 0.8 s (mm).
    pub track_tan_max_err_mm: f64,
    /// Max normal tracking error after 0.8 s (mm).
    pub track_norm_max_err_mm: f64,
    /// Re-convergence time in x after the disturbance (s).
    pub reconv_x_s: Option<f64>,
    /// Re-convergence time in y after the disturbance (s).
    pub reconv_y_s: Option<f64>,
    /// Re-convergence time of the force after the disturbance (s).
    pub reconv_force_s: Option<f64>,
    /// IAE of the force error (N·s).
    pub force_iae: f64,
    /// IAE of the position error (m·s).
    pub track_iae: f64,
}

impl Metrics {
    /// Computes the metrics of a run.
    pub fn compute(_ticks: &[TickRecord], _scenario: &Scenario) -> Metrics {
        todo!("controller work")
    }
}
