//! Run metrics, computed from the per-tick records of one run and its scenario.
//! Definitions (also in `docs/CONTROL.md`), with T the control period, n the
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

use serde::Serialize;
use shared::Scenario;

use crate::record::TickRecord;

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

impl Metrics {
    /// Computes every metric of a run.
    pub fn compute(records: &[TickRecord], scenario: &Scenario) -> Metrics {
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
pub fn reconvergence(records: &[TickRecord], t_d: f64, f: &dyn Fn(&TickRecord) -> f64) -> Option<f64> {
    if t_d < BAND_FROM_S {
        return None;
    }
    let band = records
        .iter()
        .filter(|r| r.t >= BAND_FROM_S && r.t < t_d)
        .map(|r| f(r).abs())
        .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))))?
        * BAND_MARGIN;
    let after: Vec<&TickRecord> = records.iter().filter(|r| r.t >= t_d).collect();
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
    fn records(f: impl Fn(f64) -> f64, ex: impl Fn(f64) -> f64, ey: impl Fn(f64) -> f64) -> Vec<TickRecord> {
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
        let want_track: f64 = r.iter().map(|x| (x.x_cmd[0] - x.x[0]).hypot(x.x_cmd[1] - x.x[1])).sum::<f64>() * 0.01;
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
        let s = scenario("[[disturbance]]\nkind = \"ee-force\"\nvalue = [1.0, 1.0]\nstart_s = 5.0\n");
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
        assert!((m.force_max_err_n.unwrap() - 0.1).abs() < 1e-9, "window excluded: {m:?}");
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
        assert!(json["reconv_x_s"].is_null() && json["reconv_y_s"].is_null() && json["reconv_force_s"].is_null());
    }
}
