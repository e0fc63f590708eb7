//! Tests of the parent module.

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
    assert!(
        (m.force_max_err_n.unwrap() - 0.1).abs() < 1e-9,
        "window excluded: {m:?}"
    );
    assert!((m.reconv_force_s.unwrap() - 0.3).abs() < 1e-6, "{m:?}");
    assert!((m.reconv_x_s.unwrap() - 0.6).abs() < 1e-6, "{m:?}");
    assert!((m.reconv_y_s.unwrap() - 0.2).abs() < 1e-6, "{m:?}");
    assert!((m.track_tan_max_err_mm.unwrap() - 0.01).abs() < 1e-9);
    let json = serde_json::to_value(&m).unwrap();
    assert_eq!(json.as_object().map(|o| o.len()), Some(METRIC_KEYS.len()));
    for key in METRIC_KEYS {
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
    let s = scenario("[[disturbance]]\nkind = \"ee-force\"\nvalue = [1.0, 1.0]\nstart_s = 5.0\n");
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
    let s = scenario("[[disturbance]]\nkind = \"ee-force\"\nvalue = [1.0, 1.0]\nstart_s = 5.0\n");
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
    let s = scenario("[[disturbance]]\nkind = \"ee-force\"\nvalue = [1.0, 1.0]\nstart_s = 5.0\n");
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
    let s = scenario("[[disturbance]]\nkind = \"ee-force\"\nvalue = [1.0, 1.0]\nstart_s = 5.0\n");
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
