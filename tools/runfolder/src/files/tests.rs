//! Each file type written and read back equal, and files of older formats
//! read with what they lack at its default.

use std::collections::BTreeMap;

use shared::delay::DelaySummary;
use shared::Mode;

use super::*;
use crate::metrics::Metrics;
use crate::{
    read_gaps, read_log, read_summary, read_timing, write_gaps, Decimation, EndReason, Gap,
    LogFile, Percentiles, Phases, Rt, RtAsked, RtGranted, Summary, SummaryMetrics, Timing,
    TimingFile, GAPS_FILE, LOG_FILE, SUMMARY_FILE, TIMING_FILE,
};

fn pct(base: u64) -> Percentiles {
    Percentiles {
        p50: base,
        p90: base + 1,
        p99: base + 2,
        p999: base + 3,
        p9999: base + 4,
        max: base + 5,
    }
}

fn timing() -> Timing {
    Timing {
        ticks: 1000,
        misses: 3,
        miss_ratio: 0.003,
        max_consecutive_misses: 2,
        skipped: 1,
        stale: 4,
        rejected: 5,
        safe: 6,
        elapsed_s: 1.000_000_1,
        ticks_per_s: 999.999_9,
        lateness_ns: pct(100),
        compute_ns: pct(200),
        cycle_ns: pct(300),
        state_age_ns: pct(400),
        loop_rtt_ns: Some(pct(500)),
        state_one_way_ns: Some(pct(900)),
        command_to_state_ns: None,
        phases: Phases {
            wake: pct(100),
            drain: pct(600),
            compute: pct(200),
            send: pct(700),
            connect: pct(800),
        },
    }
}

fn delay() -> DelaySummary {
    DelaySummary {
        measurements: 99,
        min: Some(1),
        p50: Some(1),
        p99: Some(2),
        max: Some(2),
        counts: BTreeMap::from([(1, 97), (2, 2)]),
        beyond: 0,
        steps: 100,
        steps_declared: 1,
        declared_periods: 1,
    }
}

fn timing_file() -> TimingFile {
    TimingFile {
        mode: Mode::Realtime,
        prefix: "fnnpid-1-ab".into(),
        outcome: "completed".into(),
        timing: timing(),
        delay: Some(delay()),
        rt: Rt {
            asked: RtAsked {
                policy: "SCHED_FIFO".into(),
                priority: 80,
                cpu: Some(1),
                mlockall: true,
                prefault_stack_bytes: 262_144,
                cpu_latency_us: Some(0),
            },
            granted: RtGranted {
                policy: "SCHED_FIFO".into(),
                priority: 80,
                cpus: vec![1],
                mlockall: true,
                prefault_stack_bytes: 262_144,
                cpu_latency_us: None,
            },
        },
        degraded: vec!["mlockall refused (EPERM)".into()],
    }
}

fn log_file() -> LogFile {
    let gaps = vec![Gap {
        first_tick: 122,
        last_tick: 2999,
        count: 2878,
    }];
    LogFile {
        ticks: 3000,
        ticks_logged: 122,
        ticks_lost: 2878,
        decimation: Some(Decimation::of(10, 3000, &gaps)),
        gaps,
        rows_incomplete: 1,
        state_samples: 123,
        state_lost: 2877,
        command_samples: 123,
        out_of_order: 2,
        beyond_last_tick: 3,
        lost_after_stop: 2878,
        safe_stop_tick: Some(121),
        end: EndReason::SafeStop,
        envelope: Some("safety envelope: …".into()),
    }
}

fn metrics() -> Metrics {
    Metrics {
        force_settling_s: Some(0.3),
        force_max_err_n: Some(0.1),
        track_tan_max_err_mm: None,
        track_norm_max_err_mm: Some(1.0 / 3.0),
        reconv_x_s: None,
        reconv_y_s: None,
        reconv_force_s: Some(f64::MIN_POSITIVE),
        force_iae: 0.012_345_678_901_234_5,
        track_iae: 1e-300,
    }
}

#[test]
fn every_file_reads_back_equal() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let t = timing_file();
    write_json(&dir.join(TIMING_FILE), &t).unwrap();
    assert_eq!(read_timing(dir).unwrap(), Some(t.clone()));
    let l = log_file();
    write_json(&dir.join(LOG_FILE), &l).unwrap();
    assert_eq!(read_log(dir).unwrap(), Some(l.clone()));
    write_gaps(&dir.join(GAPS_FILE), &l.gaps).unwrap();
    assert_eq!(read_gaps(&dir.join(GAPS_FILE)).unwrap(), l.gaps);
    let mut s = Summary {
        scenario: "paper".into(),
        controller: "fnn-pid".into(),
        mode: "realtime".into(),
        ticks: 3000,
        metrics: SummaryMetrics {
            values: Some(metrics()),
            incomplete: Some("122 of 3000 ticks".into()),
        },
        timing: Some(t.timing),
        delay: t.delay,
        rt: Some(t.rt),
        outcome: Some(t.outcome),
        log: Some(l),
        degraded: t.degraded,
        misses: None,
    };
    let path = dir.join(SUMMARY_FILE);
    write_json(&path, &s).unwrap();
    assert_eq!(read_summary(&path).unwrap(), s);
    // No metrics at all: only `incomplete`.
    s.metrics = SummaryMetrics::none("no metrics: no tick was recorded".into());
    write_json(&path, &s).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(
        text.contains("\"metrics\": {\n    \"incomplete\": \"no metrics"),
        "{text}"
    );
    assert_eq!(read_summary(&path).unwrap(), s);
    assert_eq!(s.metrics.values()[0], ("force_settling_s", None));
}

#[test]
fn a_metric_that_is_not_finite_is_null_and_reads_back_nan() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join(SUMMARY_FILE);
    let mut m = metrics();
    m.force_iae = f64::NAN;
    m.force_settling_s = Some(f64::INFINITY);
    let s = Summary {
        scenario: "x".into(),
        controller: "pid".into(),
        mode: "sim".into(),
        ticks: 1,
        metrics: SummaryMetrics::complete(m),
        timing: None,
        delay: None,
        rt: None,
        outcome: None,
        log: None,
        degraded: Vec::new(),
        misses: None,
    };
    write_json(&path, &s).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("\"force_iae\": null"), "{text}");
    let back = read_summary(&path).unwrap().metrics.values.unwrap();
    assert!(back.force_iae.is_nan());
    assert_eq!(back.force_settling_s, None);
    assert_eq!(back.values()[7], ("force_iae", None));
    assert_eq!(back.values()[8], ("track_iae", Some(1e-300)));
}

/// `timing.json` and `log.json` as the first controller and logger wrote
/// them (no `elapsed_s`, `phases`, `delay` or CPU-latency request; no
/// `envelope`), a `summary.json` of before contract v2: they read, what they
/// lack at its default.
#[test]
fn files_of_older_formats_still_read() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let p = r#"{"p50": 1, "p90": 2, "p99": 3, "p999": 4, "p9999": 5, "max": 6}"#;
    let timing = format!(
        r#"{{"mode": "lockstep", "prefix": "p", "outcome": "completed",
            "timing": {{"ticks": 10, "misses": 0, "miss_ratio": 0.0,
              "max_consecutive_misses": 0, "skipped": 0, "stale": 0, "rejected": 0,
              "safe": 0, "lateness_ns": {p}, "compute_ns": {p}, "cycle_ns": {p},
              "state_age_ns": {p}}},
            "rt": {{"asked": {{"policy": "SCHED_OTHER", "priority": 0, "cpu": null,
              "mlockall": false, "prefault_stack_bytes": 0}},
              "granted": {{"policy": "SCHED_OTHER", "priority": 0, "cpus": [0, 1],
              "mlockall": false, "prefault_stack_bytes": 0}}}},
            "degraded": []}}"#
    );
    std::fs::write(dir.join(TIMING_FILE), timing).unwrap();
    let t = read_timing(dir).unwrap().unwrap();
    assert_eq!((t.mode, t.timing.ticks), (Mode::Lockstep, 10));
    assert_eq!(t.timing.state_age_ns.max, 6);
    assert_eq!((t.timing.elapsed_s, t.timing.loop_rtt_ns), (0.0, None));
    assert_eq!(t.timing.phases, Phases::default());
    assert_eq!((t.delay, t.rt.asked.cpu_latency_us), (None, None));
    assert_eq!(t.rt.granted.cpus, [0, 1]);

    let log = r#"{"ticks": 10, "ticks_logged": 9, "ticks_lost": 1,
        "gaps": [{"first_tick": 9, "last_tick": 9, "count": 1}],
        "rows_incomplete": 0, "state_samples": 10, "state_lost": 0,
        "command_samples": 10, "out_of_order": 0, "beyond_last_tick": 0,
        "lost_after_stop": 1, "safe_stop_tick": null, "end": "signal"}"#;
    std::fs::write(dir.join(LOG_FILE), log).unwrap();
    let l = read_log(dir).unwrap().unwrap();
    assert_eq!(
        (l.ticks_lost, l.end, l.envelope),
        (1, EndReason::Signal, None)
    );
    assert_eq!(l.gaps[0].count, 1);

    let summary = r#"{"scenario": "paper", "controller": "pid", "mode": "sim",
        "ticks": 10, "metrics": {"force_settling_s": null, "force_max_err_n": 0.5,
        "track_tan_max_err_mm": null, "track_norm_max_err_mm": null,
        "reconv_x_s": null, "reconv_y_s": null, "reconv_force_s": null,
        "force_iae": 0.25, "track_iae": null}}"#;
    let path = dir.join(SUMMARY_FILE);
    std::fs::write(&path, summary).unwrap();
    let s = read_summary(&path).unwrap();
    let m = s.metrics.values.unwrap();
    assert_eq!((m.force_max_err_n, m.force_iae), (Some(0.5), 0.25));
    assert!(m.track_iae.is_nan());
    assert_eq!((s.timing, s.log, s.degraded.len()), (None, None, 0));
}

#[test]
fn an_absent_optional_file_is_none_and_a_broken_one_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    assert_eq!(read_timing(tmp.path()).unwrap(), None);
    std::fs::write(tmp.path().join(LOG_FILE), "{\"ticks\": ").unwrap();
    let e = read_log(tmp.path()).unwrap_err().to_string();
    assert!(e.contains("log.json"), "{e}");
}

#[test]
fn end_reason_names_are_its_json() {
    for e in [
        EndReason::LastTick,
        EndReason::Signal,
        EndReason::SafeStop,
        EndReason::ControllerGone,
    ] {
        assert_eq!(
            serde_json::to_string(&e).unwrap(),
            format!("\"{}\"", e.as_str())
        );
    }
}
