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

use serde::Serialize;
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

/// The metrics of one run; the keys of `summary.json`'s `metrics`.
#[derive(Debug, Clone, PartialEq, Serialize)]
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
    pub force_iae: f64,
    /// Integral of the position error norm against x_cmd (m·s).
    pub track_iae: f64,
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
mod tests {
    use super::*;

    const BASE: &str = r#"
[initial]
q = [1.0223, -1.8074]
[surface]
normal = [0.0, 1.0]
offset = 0.4
stiffness = 1e4
max_initial_penetration = 0.1
[timing]
period_s = 0.01
duration_s = 10.0
[trajectory]
kind = "hold"
start = [0.7, 0.4]
[controller]
kind = "pid"
torque_limit = 10.0
force_setpoint = 10.0
"#;

    fn scenario(extra: &str) -> Scenario {
        Scenario::parse(&format!("{BASE}{extra}"), "test").expect("test scenario")
    }

    /// 1000 ticks of 10 ms: force rises linearly to 10 N at 1 s, then holds.
    fn records(
        f: impl Fn(f64) -> f64,
        ex: impl Fn(f64) -> f64,
        ey: impl Fn(f64) -> f64,
    ) -> Vec<TickRecord> {
        (0..1000)
            .map(|k| {
                let t = k as f64 * 0.01;
                TickRecord {
                    tick: k,
                    t,
                    x: [0.7 - ex(t), 0.399 - ey(t)],
                    x_ref: [0.7, 0.4],
                    x_cmd: [0.7, 0.399],
                    f_n: f(t),
                    f_ref: 10.0,
                    ..Default::default()
                }
            })
            .collect()
    }

    fn ramp(t: f64) -> f64 {
        10.0 * t.min(1.0)
    }

    #[test]
    fn settling_max_errors_and_iae_of_a_ramp() {
        let s = scenario("");
        let r = records(ramp, |t| if t < 0.5 { 1e-3 } else { 2e-5 }, |_| -3e-5);
        let m = Metrics::compute(&r, &s);
        // Band ±0.5 N: first inside at f = 9.5 N, t = 0.95 s.
        assert!((m.force_settling_s.unwrap() - 0.95).abs() < 1e-9, "{m:?}");
        assert_eq!(m.force_max_err_n, Some(0.0));
        assert!((m.track_tan_max_err_mm.unwrap() - 0.02).abs() < 1e-9);
        assert!((m.track_norm_max_err_mm.unwrap() - 0.03).abs() < 1e-9);
        assert_eq!(m.reconv_x_s, None);
        assert_eq!(m.reconv_force_s, None);
        // IAE: Σ over t = 0, 0.01, ..., 0.99 of (10 − 10t)·0.01 = 0.01·(1000 − 495) ·0.01... exactly:
        let want: f64 = (0..100).map(|k| 10.0 - 10.0 * k as f64 * 0.01).sum::<f64>() * 0.01;
        assert!((m.force_iae - want).abs() < 1e-9);
        let want_track: f64 = r
            .iter()
            .map(|x| (x.x_cmd[0] - x.x[0]).hypot(x.x_cmd[1] - x.x[1]))
            .sum::<f64>()
            * 0.01;
        assert!((m.track_iae - want_track).abs() < 1e-12);
    }

    #[test]
    fn never_settling_gives_null() {
        let s = scenario("");
        let r = records(|t| if t > 9.0 { 5.0 } else { 10.0 }, |_| 0.0, |_| 0.0);
        let m = Metrics::compute(&r, &s);
        assert_eq!(m.force_settling_s, None);
        assert_eq!(m.force_max_err_n, Some(5.0));
    }

    #[test]
    fn disturbance_window_is_excluded_and_reconvergence_measured() {
        let s =
            scenario("[[disturbance]]\nkind = \"ee-force\"\nvalue = [1.0, 1.0]\nstart_s = 5.0\n");
        // Before 5 s: force error ±0.1, x error 1e-5, y error 2e-5. After: a
        // bump that decays back into the band at 5.3 s (force), 5.6 s (x), 5.2 s (y).
        let f = |t: f64| {
            if t < 1.0 {
                ramp(t)
            } else if (5.0..5.3).contains(&t) {
                8.0
            } else {
                10.0 + 0.1 * (t * 7.0).sin().signum()
            }
        };
        let ex = |t: f64| if (5.0..5.6).contains(&t) { 1e-3 } else { 1e-5 };
        let ey = |t: f64| if (5.0..5.2).contains(&t) { -1e-3 } else { 2e-5 };
        let m = Metrics::compute(&records(f, ex, ey), &s);
        assert!(
            (m.force_max_err_n.unwrap() - 0.1).abs() < 1e-9,
            "window excluded: {m:?}"
        );
        assert!((m.reconv_force_s.unwrap() - 0.3).abs() < 1e-6, "{m:?}");
        assert!((m.reconv_x_s.unwrap() - 0.6).abs() < 1e-6, "{m:?}");
        assert!((m.reconv_y_s.unwrap() - 0.2).abs() < 1e-6, "{m:?}");
        assert!((m.track_tan_max_err_mm.unwrap() - 0.01).abs() < 1e-9);
        let json = serde_json::to_value(&m).unwrap();
        for key in [
            "force_settling_s",
            "force_max_err_n",
            "track_tan_max_err_mm",
            "track_norm_max_err_mm",
            "reconv_x_s",
            "reconv_y_s",
            "reconv_force_s",
            "force_iae",
            "track_iae",
        ] {
            assert!(json.get(key).is_some(), "missing {key}");
        }
    }

    #[test]
    fn no_disturbance_serialises_reconvergence_as_null() {
        let s = scenario("");
        let m = Metrics::compute(&records(ramp, |_| 0.0, |_| 0.0), &s);
        let json = serde_json::to_value(&m).unwrap();
        assert!(
            json["reconv_x_s"].is_null()
                && json["reconv_y_s"].is_null()
                && json["reconv_force_s"].is_null()
        );
    }
    /// A row as the logger writes it when the state never arrived.
    fn without_state(mut r: TickRecord) -> TickRecord {
        r.x = [f64::NAN; 2];
        r.f_n = f64::NAN;
        r.q = [f64::NAN; 2];
        r
    }

    #[test]
    fn no_rows_is_an_error_and_compute_still_answers() {
        let s = scenario("");
        assert_eq!(Metrics::of_run(&[], &s), Err(MetricsError::NoTicks));
        let m = Metrics::compute(&[], &s);
        assert_eq!(m.force_settling_s, None);
        assert_eq!(m.force_max_err_n, None);
        assert_eq!((m.force_iae, m.track_iae), (0.0, 0.0));
    }

    #[test]
    fn rows_without_state_only_is_an_error() {
        let s =
            scenario("[[disturbance]]\nkind = \"ee-force\"\nvalue = [1.0, 1.0]\nstart_s = 5.0\n");
        let r: Vec<_> = records(ramp, |_| 0.0, |_| 0.0)
            .into_iter()
            .map(without_state)
            .collect();
        assert_eq!(
            Metrics::of_run(&r, &s),
            Err(MetricsError::NoUsableTick { rows: 1000 })
        );
        let m = Metrics::compute(&r, &s);
        assert_eq!(m.reconv_force_s, None, "no band from NaN: {m:?}");
        assert_eq!(m.force_iae, 0.0);
    }

    #[test]
    fn rows_without_state_are_left_out_and_reported() {
        let s =
            scenario("[[disturbance]]\nkind = \"ee-force\"\nvalue = [1.0, 1.0]\nstart_s = 5.0\n");
        let f = |t: f64| {
            if (5.0..5.3).contains(&t) {
                8.0
            } else {
                ramp(t)
            }
        };
        let full = records(f, |_| 1e-5, |_| 2e-5);
        // Every 7th row and the last one lost their state: a NaN last row
        // used to read as "never settled".
        let holed: Vec<_> = full
            .iter()
            .map(|r| {
                if r.tick % 7 == 3 || r.tick == 999 || r.tick == 400 {
                    without_state(*r)
                } else {
                    *r
                }
            })
            .collect();
        let kept: Vec<_> = holed.iter().filter(|r| usable(r)).copied().collect();
        let run = Metrics::of_run(&holed, &s).unwrap();
        assert_eq!(run.metrics, Metrics::compute(&kept, &s));
        assert_eq!(run.metrics, Metrics::compute(&holed, &s));
        assert_eq!(run.coverage.rows, 1000);
        assert_eq!(run.coverage.usable, kept.len() as u64);
        let why = run.incomplete.expect("reported");
        assert!(why.contains("recorded without their state"), "{why}");
        let m = run.metrics;
        assert!(m.force_settling_s.is_some(), "{m:?}");
        assert!(m.force_iae.is_finite() && m.track_iae.is_finite(), "{m:?}");
        assert!((m.reconv_force_s.unwrap() - 0.3).abs() < 1e-6, "{m:?}");
        let json = serde_json::to_value(&m).unwrap();
        assert!(json["force_iae"].is_number(), "{json}");
    }

    #[test]
    fn a_run_stopped_early_has_partial_metrics_and_says_so() {
        let s =
            scenario("[[disturbance]]\nkind = \"ee-force\"\nvalue = [1.0, 1.0]\nstart_s = 5.0\n");
        let mut r = records(ramp, |_| 0.0, |_| 0.0);
        // Stopped at 1.2 s: before the steady force interval and the disturbance.
        r.truncate(120);
        let run = Metrics::of_run(&r, &s).unwrap();
        assert_eq!(run.metrics.force_max_err_n, None);
        assert_eq!(run.metrics.reconv_force_s, None);
        assert!(run.metrics.track_tan_max_err_mm.is_some());
        let why = run.incomplete.expect("reported");
        assert!(why.contains("120 of 1000 ticks"), "{why}");
        assert!(why.contains("880 not recorded"), "{why}");
        // One row only.
        let one = Metrics::of_run(&r[..1], &s).unwrap();
        assert_eq!(one.coverage.usable, 1);
        // Complete: nothing to report.
        let all = Metrics::of_run(&records(ramp, |_| 0.0, |_| 0.0), &s).unwrap();
        assert_eq!(all.incomplete, None);
    }

    #[test]
    fn infinite_values_are_kept_so_a_divergence_shows() {
        let s = scenario("");
        let mut r = records(ramp, |_| 0.0, |_| 0.0);
        r[500].f_n = f64::INFINITY;
        let m = Metrics::of_run(&r, &s).unwrap().metrics;
        assert_eq!(m.force_max_err_n, Some(f64::INFINITY));
    }

    /// The summary's read of `ticks.csv` (only [`METRIC_FIELDS`] parsed)
    /// gives the metrics, coverage and row count of the whole records, NaN
    /// rows and a disturbance included, and a broken file is an error.
    #[test]
    fn metrics_of_the_file_equal_those_of_its_records() {
        let s =
            scenario("[[disturbance]]\nkind = \"ee-force\"\nvalue = [1.0, 1.0]\nstart_s = 5.0\n");
        let mut r = records(ramp, |t| 1e-4 * t.sin(), |t| 2e-4 * t.cos());
        r.truncate(900);
        r[300].x[1] = f64::NAN;
        r[301].q = [1.5, -0.25];
        let dir = tempfile::tempdir().expect("temp dir");
        let folder = crate::RunFolder::create(dir.path()).expect("run folder");
        let mut w = folder.ticks_writer().expect("writer");
        for rec in &r {
            w.push(rec).expect("row");
        }
        w.finish().expect("flushed");
        let path = dir.path().join(crate::TICKS_FILE);
        let (rows, m) = Metrics::of_ticks_file(&path, &s).expect("read");
        assert_eq!(rows, 900);
        assert_eq!(
            m.expect("metrics"),
            Metrics::of_run(&r, &s).expect("metrics")
        );
        std::fs::write(&path, "tick,t\n0,0.0\n").expect("write");
        let e = Metrics::of_ticks_file(&path, &s).expect_err("columns missing");
        assert!(e.to_string().contains("missing column `x`"), "{e}");
    }
}
