//! Run metrics, computed from the per-tick records of one run and its scenario.
//! Definitions (also in `docs/MODEL.md (Part II)`), with T the control period, n the
//! surface's unit normal, t its tangent, e_t = t·(x_ref − x) (tangential
//! error; x_cmd and x_ref differ only along n) and e_n = n·(x_cmd − x) (normal
//! error against the force-adjusted reference). A *disturbance window* is
//! `[start, start + DISTURBANCE_WINDOW_S)` (and the same after its end, if it
//! ends) for every scheduled disturbance.
//!
//! * `force_settling_s`: the earliest time from which |f_n − f_ref| <= 5 % of
//!   f_ref at every later sample outside disturbance windows (0 if always inside);
//!   null if the last such sample is outside the band;
//! * `force_max_err_n`: max |f_n − f_ref| over t in [1.5 s, end), disturbance
//!   windows excluded;
//! * `track_tan_max_err_mm`, `track_norm_max_err_mm`: max |e_t| and max |e_n|
//!   (mm) over t >= 0.8 s, disturbance windows excluded;
//! * `reconv_x_s`, `reconv_y_s`, `reconv_force_s`: for the first disturbance,
//!   at time t_d >= 2 s: the band B = 1.1·max |err| over [2 s, t_d) with err the
//!   world-x error x_cmd − x, the world-y error y_cmd − y, or f_n − f_ref; the
//!   re-convergence time is (first sample time after t_d from which |err| <= B
//!   for good) − t_d (0 if it never leaves). Null without a disturbance (or
//!   t_d < 2 s, or when the run ends outside the band);
//! * `force_iae`: Σ |f_n − f_ref|·T over the whole run (N·s);
//! * `track_iae`: Σ ‖x_cmd − x‖·T over the whole run (m·s).
//!
//! # Incomplete runs
//!
//! Every function here is total: any slice of records (empty, NaN, a run
//! stopped early, ticks missing) gives a result and never a panic. A row is
//! *usable* when none of the values the metrics read (`t`, `x`, `x_ref`,
//! `x_cmd`, `f_n`, `f_ref`) is NaN; the logger writes NaN where the state of a
//! tick never arrived. Unusable rows are left out of every metric (a NaN would
//! otherwise read as "never settled", or make a re-convergence band that
//! every error fits in). [`Metrics::of_run`] also says how much of the
//! scenario the metrics cover, and refuses when nothing usable is left.

use std::path::Path;

use serde::{Deserialize, Deserializer, Serialize};
use shared::Scenario;

use crate::record::TickRecord;
use crate::RunFolderError;

/// Length of the window after each disturbance step that the steady-state
/// maxima leave out (s).
pub const DISTURBANCE_WINDOW_S: f64 = 1.0;
/// Force settling band: ±5 % of the set-point.
pub const SETTLING_BAND: f64 = 0.05;
/// Start of the steady interval of the force error (s), the paper's 1.5 s.
pub const FORCE_STEADY_FROM_S: f64 = 1.5;
/// Start of the steady interval of the tracking error (s), the paper's 0.8 s.
pub const TRACK_STEADY_FROM_S: f64 = 0.8;
/// Start of the interval whose error band the re-convergence uses (s).
pub const BAND_FROM_S: f64 = 2.0;
/// Margin on that band: +10 %.
pub const BAND_MARGIN: f64 = 1.1;

/// The keys of [`Metrics`] in `summary.json`, in display order
/// ([`Metrics::values`]).
pub const METRIC_KEYS: [&str; 9] = [
    "force_settling_s",
    "force_max_err_n",
    "track_tan_max_err_mm",
    "track_norm_max_err_mm",
    "reconv_x_s",
    "reconv_y_s",
    "reconv_force_s",
    "force_iae",
    "track_iae",
];

/// The metrics of one run; the keys of `summary.json`'s `metrics`. A value
/// that is not finite is written as `null` (JSON has no NaN) and an `f64`
/// read back from `null` is NaN.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Force settling time (s).
    pub force_settling_s: Option<f64>,
    /// Max force error over [1.5 s, end), disturbance windows excluded (N).
    pub force_max_err_n: Option<f64>,
    /// Max tangential tracking error after 0.8 s (mm).
    pub track_tan_max_err_mm: Option<f64>,
    /// Max normal tracking error after 0.8 s, against x_cmd (mm).
    pub track_norm_max_err_mm: Option<f64>,
    /// Re-convergence time in world x after the disturbance (s).
    pub reconv_x_s: Option<f64>,
    /// Re-convergence time in world y after the disturbance (s).
    pub reconv_y_s: Option<f64>,
    /// Re-convergence time of the force after the disturbance (s).
    pub reconv_force_s: Option<f64>,
    /// Integral of |force error| (N·s).
    #[serde(deserialize_with = "nan_if_null")]
    pub force_iae: f64,
    /// Integral of the position error norm against x_cmd (m·s).
    #[serde(deserialize_with = "nan_if_null")]
    pub track_iae: f64,
}

fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Option::<f64>::deserialize(d).map(|v| v.unwrap_or(f64::NAN))
}

impl Metrics {
    /// Every metric with its key ([`METRIC_KEYS`]), in display order; a
    /// value that is not finite is `None`, as `summary.json` holds it.
    pub fn values(&self) -> [(&'static str, Option<f64>); 9] {
        let v = [
            self.force_settling_s,
            self.force_max_err_n,
            self.track_tan_max_err_mm,
            self.track_norm_max_err_mm,
            self.reconv_x_s,
            self.reconv_y_s,
            self.reconv_force_s,
            Some(self.force_iae),
            Some(self.track_iae),
        ];
        let mut i = 0;
        METRIC_KEYS.map(|k| {
            let x = v[i].filter(|x| x.is_finite());
            i += 1;
            (k, x)
        })
    }
}

/// Why a run has no metrics at all.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MetricsError {
    /// `ticks.csv` has no row.
    #[error("no tick was recorded")]
    NoTicks,
    /// Every row lacks its state (NaN), so there is nothing to measure.
    #[error("none of the {rows} recorded ticks has its state (all were logged incomplete)")]
    NoUsableTick {
        /// Rows recorded.
        rows: u64,
    },
}

/// What the metrics of a run cover, against the scenario's ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Coverage {
    /// Ticks of the scenario.
    pub expected: u64,
    /// Rows recorded.
    pub rows: u64,
    /// Rows the metrics use (the others lack their state).
    pub usable: u64,
}

impl Coverage {
    /// Why the metrics cover less than the whole scenario; `None` when every
    /// tick is there and usable.
    pub fn shortfall(&self) -> Option<String> {
        let missing = self.expected.saturating_sub(self.rows);
        let unusable = self.rows - self.usable;
        if missing == 0 && unusable == 0 {
            return None;
        }
        let mut why = vec![];
        if missing > 0 {
            why.push(format!(
                "{missing} not recorded (lost, or never run after an early stop)"
            ));
        }
        if unusable > 0 {
            why.push(format!("{unusable} recorded without their state"));
        }
        Some(format!(
            "metrics over {} of {} ticks: {}",
            self.usable,
            self.expected,
            why.join(", ")
        ))
    }
}

/// The metrics of a run that may have ended early or lost ticks.
#[derive(Debug, Clone, PartialEq)]
pub struct RunMetrics {
    /// The metrics over the usable rows.
    pub metrics: Metrics,
    /// What they cover.
    pub coverage: Coverage,
    /// Why they cover less than the whole run (see [`Coverage::shortfall`]).
    pub incomplete: Option<String>,
}

/// The values the metrics read, each with its `ticks.csv` column: the one
/// list [`usable`] checks and [`Metrics::of_ticks_file`] parses.
#[rustfmt::skip]
pub const METRIC_FIELDS: [(&str, MetricField); 9] = [
    ("t", |r| r.t),
    ("x", |r| r.x[0]),
    ("y", |r| r.x[1]),
    ("x_ref", |r| r.x_ref[0]),
    ("y_ref", |r| r.x_ref[1]),
    ("x_cmd", |r| r.x_cmd[0]),
    ("y_cmd", |r| r.x_cmd[1]),
    ("f_n", |r| r.f_n),
    ("f_ref", |r| r.f_ref),
];

/// One value the metrics read from a record.
pub type MetricField = fn(&TickRecord) -> f64;

/// True when none of the values the metrics read is NaN.
pub fn usable(r: &TickRecord) -> bool {
    !METRIC_FIELDS.iter().any(|(_, value)| value(r).is_nan())
}

impl Metrics {
    /// The metrics of a process run, with what they cover: an error when no
    /// row is usable, else the metrics of the usable rows and, when they are
    /// fewer than the scenario's ticks, why (`incomplete`).
    pub fn of_run(records: &[TickRecord], scenario: &Scenario) -> Result<RunMetrics, MetricsError> {
        let rows = records.len() as u64;
        if rows == 0 {
            return Err(MetricsError::NoTicks);
        }
        let kept: Vec<TickRecord> = records.iter().filter(|r| usable(r)).copied().collect();
        if kept.is_empty() {
            return Err(MetricsError::NoUsableTick { rows });
        }
        let coverage = Coverage {
            expected: scenario.ticks(),
            rows,
            usable: kept.len() as u64,
        };
        Ok(RunMetrics {
            metrics: Self::compute_usable(&kept, scenario),
            coverage,
            incomplete: coverage.shortfall(),
        })
    }

    /// [`Metrics::of_run`] of the `ticks.csv` at `path`, with its number of
    /// rows: only `tick` and the columns of [`METRIC_FIELDS`] are parsed
    /// (`fnnpid run`'s summary; plots and replays read the file whole, and
    /// they refuse a bad value in another column, which this does not see).
    /// An unreadable or malformed file is the outer error.
    pub fn of_ticks_file(
        path: &Path,
        scenario: &Scenario,
    ) -> Result<(u64, Result<RunMetrics, MetricsError>), RunFolderError> {
        let mut columns = vec!["tick"];
        columns.extend(METRIC_FIELDS.map(|(name, _)| name));
        let records = crate::read_ticks_columns(path, &columns)?;
        Ok((records.len() as u64, Self::of_run(&records, scenario)))
    }

    /// Computes every metric of a run from its usable rows (the others are
    /// left out, see the module's doc); never panics.
    pub fn compute(records: &[TickRecord], scenario: &Scenario) -> Metrics {
        if records.iter().all(usable) {
            return Self::compute_usable(records, scenario);
        }
        let kept: Vec<TickRecord> = records.iter().filter(|r| usable(r)).copied().collect();
        Self::compute_usable(&kept, scenario)
    }

    fn compute_usable(records: &[TickRecord], scenario: &Scenario) -> Metrics {
        let n = scenario.surface.unit_normal();
        let tg = [-n[1], n[0]];
        let period = scenario.timing.period_s;
        let windows: Vec<(f64, f64)> = scenario
            .disturbances
            .iter()
            .flat_map(|d| {
                let mut w = vec![(d.start_s, d.start_s + DISTURBANCE_WINDOW_S)];
                if let Some(e) = d.end_s {
                    w.push((e, e + DISTURBANCE_WINDOW_S));
                }
                w
            })
            .collect();
        let in_window = |t: f64| windows.iter().any(|(a, b)| t >= *a && t < *b);
        let f_err = |r: &TickRecord| r.f_n - r.f_ref;
        let e_t = |r: &TickRecord| tg[0] * (r.x_ref[0] - r.x[0]) + tg[1] * (r.x_ref[1] - r.x[1]);
        let e_n = |r: &TickRecord| n[0] * (r.x_cmd[0] - r.x[0]) + n[1] * (r.x_cmd[1] - r.x[1]);

        // Settling: first sample after the last out-of-band sample.
        let steady: Vec<&TickRecord> = records.iter().filter(|r| !in_window(r.t)).collect();
        let force_settling_s = match steady.last() {
            None => None,
            Some(last) => {
                let band = |r: &TickRecord| f_err(r).abs() <= SETTLING_BAND * r.f_ref.abs();
                if !band(last) {
                    None
                } else {
                    match steady.iter().rposition(|r| !band(r)) {
                        None => steady.first().map(|r| r.t),
                        Some(i) => steady.get(i + 1).map(|r| r.t),
                    }
                }
            }
        };
        let max_over = |from: f64, f: &dyn Fn(&TickRecord) -> f64| {
            records
                .iter()
                .filter(|r| r.t >= from && !in_window(r.t))
                .map(|r| f(r).abs())
                .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))))
        };
        let force_max_err_n = max_over(FORCE_STEADY_FROM_S, &f_err);
        let track_tan_max_err_mm = max_over(TRACK_STEADY_FROM_S, &e_t).map(|x| x * 1e3);
        let track_norm_max_err_mm = max_over(TRACK_STEADY_FROM_S, &e_n).map(|x| x * 1e3);

        let t_d = scenario
            .disturbances
            .iter()
            .map(|d| d.start_s)
            .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.min(x))));
        let reconv = |f: &dyn Fn(&TickRecord) -> f64| reconvergence(records, t_d?, f);
        let reconv_x_s = reconv(&|r| r.x_cmd[0] - r.x[0]);
        let reconv_y_s = reconv(&|r| r.x_cmd[1] - r.x[1]);
        let reconv_force_s = reconv(&f_err);

        let force_iae = records.iter().map(|r| f_err(r).abs()).sum::<f64>() * period;
        let track_iae = records
            .iter()
            .map(|r| (r.x_cmd[0] - r.x[0]).hypot(r.x_cmd[1] - r.x[1]))
            .sum::<f64>()
            * period;
        Metrics {
            force_settling_s,
            force_max_err_n,
            track_tan_max_err_mm,
            track_norm_max_err_mm,
            reconv_x_s,
            reconv_y_s,
            reconv_force_s,
            force_iae,
            track_iae,
        }
    }
}

/// Re-convergence time of the signal `f` after a disturbance at `t_d`.
pub fn reconvergence(
    records: &[TickRecord],
    t_d: f64,
    f: &dyn Fn(&TickRecord) -> f64,
) -> Option<f64> {
    if t_d < BAND_FROM_S {
        return None;
    }
    // Rows whose error is NaN (no state) are left out: a NaN band would hold
    // every error, a NaN error would count as inside any band.
    let band = records
        .iter()
        .filter(|r| r.t >= BAND_FROM_S && r.t < t_d)
        .map(|r| f(r).abs())
        .filter(|x| !x.is_nan())
        .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))))?
        * BAND_MARGIN;
    let after: Vec<&TickRecord> = records
        .iter()
        .filter(|r| r.t >= t_d && !f(r).is_nan())
        .collect();
    let last = after.last()?;
    if f(last).abs() > band {
        return None;
    }
    match after.iter().rposition(|r| f(r).abs() > band) {
        None => Some(0.0),
        Some(i) => after.get(i + 1).map(|r| r.t - t_d),
    }
}

#[cfg(test)]
mod tests;
