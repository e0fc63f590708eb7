//! The end of a run: `summary.json` from the run folder's files, and the table
//! printed after the run.
//!
//! `summary.json` holds the scenario name, controller, mode and tick count,
//! the tracking/force metrics computed from `ticks.csv` (with `incomplete`
//! saying why when they cover less than the run), and, merged in, the
//! controller's `timing.json` (`timing`, `delay`, `rt`, `outcome`, `degraded`) and the logger's
//! `log.json` (under `log`).

use std::path::Path;

use anyhow::Result;
use serde_json::Value;
use shared::Scenario;

use super::Mode;
use runfolder::metrics::{Metrics, MetricsError, RunMetrics};
use runfolder::{RunFolder, Summary, SummaryValue, TICKS_FILE};

fn read_json(path: &Path) -> Option<Value> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// Writes `summary.json` into `out` and returns it. `name` is the scenario's
/// name for reports.
pub fn write(out: &Path, name: &str, scenario: &Scenario, mode: Mode) -> Result<SummaryValue> {
    let folder = RunFolder::create(out)?;
    // The summary is written also when the metrics cannot be (a run stopped
    // early, a logger that failed), so the timing and the accounting are kept.
    let (ticks, metrics) = match Metrics::of_ticks_file(&out.join(TICKS_FILE), scenario) {
        Ok((rows, m)) => (rows, metrics_value(m)),
        Err(e) => (0, incomplete(format!("ticks.csv: {e}"))),
    };
    let timing = read_json(&out.join("timing.json"));
    let part = |key: &str| timing.as_ref().and_then(|t| t.get(key)).cloned();
    let degraded = part("degraded")
        .and_then(|d| serde_json::from_value::<Vec<String>>(d).ok())
        .unwrap_or_default();
    let summary = Summary {
        scenario: name.to_string(),
        controller: scenario.controller.kind.name().to_string(),
        mode: mode.as_str().to_string(),
        ticks,
        metrics,
        timing: part("timing"),
        delay: part("delay"),
        rt: part("rt"),
        outcome: part("outcome").and_then(|o| o.as_str().map(str::to_string)),
        log: read_json(&out.join("log.json")),
        degraded,
    };
    folder.write_summary(&summary)?;
    Ok(summary)
}

/// `metrics` of `summary.json`: the metrics' keys, plus `incomplete` (why
/// they cover less than the run) when they do; only `incomplete` when there
/// are none.
pub fn metrics_value(m: Result<RunMetrics, MetricsError>) -> Value {
    match m {
        Ok(run) => {
            let mut v = serde_json::to_value(&run.metrics).unwrap_or(Value::Null);
            if let (Some(obj), Some(why)) = (v.as_object_mut(), run.incomplete) {
                obj.insert("incomplete".to_string(), Value::String(why));
            }
            v
        }
        Err(e) => incomplete(format!("no metrics: {e}")),
    }
}

fn incomplete(why: String) -> Value {
    serde_json::json!({ "incomplete": why })
}

/// Prints the summary table.
pub fn print_table(summary: &SummaryValue, out: &Path) {
    for line in table(summary, out) {
        shared::outln!("{line}");
    }
}

/// The lines of the summary table.
pub fn table(summary: &SummaryValue, out: &Path) -> Vec<String> {
    let mut lines = Vec::new();
    let s = serde_json::to_value(summary).unwrap_or(Value::Null);
    let num = |v: &Value| v.as_u64().map_or("-".to_string(), |n| n.to_string());
    lines.push(format!("run folder     {}", out.display()));
    lines.push(format!(
        "scenario       {}  controller {}  mode {}  ticks {}",
        s["scenario"].as_str().unwrap_or(""),
        s["controller"].as_str().unwrap_or(""),
        s["mode"].as_str().unwrap_or(""),
        num(&s["ticks"])
    ));
    if let Some(m) = s["metrics"].as_object() {
        for (k, v) in m {
            lines.push(format!(
                "{k:<26} {}",
                crate::report::table::fmt_value(Some(v))
            ));
        }
    }
    let log = &s["log"];
    let mut notes = String::new();
    if let Some(n) = log["lost_after_stop"].as_u64().filter(|n| *n > 0) {
        notes.push_str(&format!(" ({n} after the stop, never run)"));
    }
    if let Some(n) = s["timing"]["skipped"].as_u64().filter(|n| *n > 0) {
        // Skipped releases are logged (rows flagged SKIPPED), not lost.
        notes.push_str(&format!(
            "; the controller skipped {n} releases (rows flagged SKIPPED)"
        ));
    }
    lines.push(format!(
        "logger         {} logged, {} lost{notes}",
        num(&log["ticks_logged"]),
        num(&log["ticks_lost"])
    ));
    if let Some(o) = s["outcome"].as_str() {
        lines.push(format!("outcome        {o}"));
    }
    let t = &s["timing"];
    if t["ticks"].as_u64() == Some(0) {
        lines.push("timing         no tick ran: nothing timed".to_string());
    } else if !t.is_null() {
        lines.push(format!(
            "timing         misses {}  max consecutive {}  stale {}  rejected {}",
            num(&t["misses"]),
            num(&t["max_consecutive_misses"]),
            num(&t["stale"]),
            num(&t["rejected"])
        ));
        lines.push(format!(
            "               {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
            "p50", "p90", "p99", "p99.9", "p99.99", "max"
        ));
        for key in ["lateness_ns", "compute_ns", "cycle_ns", "state_age_ns"] {
            let h = &t[key];
            let cell = |k: &str| h[k].as_i64().map_or("-".to_string(), |n| n.to_string());
            lines.push(format!(
                "{key:<14} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
                cell("p50"),
                cell("p90"),
                cell("p99"),
                cell("p999"),
                cell("p9999"),
                cell("max")
            ));
        }
    }
    let d = &s["delay"];
    if let Some(n) = d["measurements"].as_u64() {
        lines.push(format!(
            "loop delay     {n} measurements, p50 {} p99 {} max {} periods; declared ({}) on {} of {} steps",
            num(&d["p50"]),
            num(&d["p99"]),
            num(&d["max"]),
            num(&d["declared_periods"]),
            num(&d["steps_declared"]),
            num(&d["steps"])
        ));
    }
    if let Some(d) = s["degraded"].as_array() {
        for d in d {
            lines.push(format!("degraded:      {}", d.as_str().unwrap_or("")));
        }
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;
    use runfolder::record::TickRecord;

    fn scenario() -> Scenario {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
        Scenario::load(&path).expect("paper scenario")
    }

    fn write_ticks(dir: &Path, rows: &[TickRecord]) {
        let mut w = RunFolder::create(dir).unwrap().ticks_writer().unwrap();
        for r in rows {
            w.push(r).unwrap();
        }
        w.finish().unwrap();
    }

    fn row(tick: u64, state: bool) -> TickRecord {
        let nan = if state { 0.0 } else { f64::NAN };
        TickRecord {
            tick,
            t: tick as f64 * 1e-3,
            x: [0.7 + nan, 0.4 + nan],
            x_ref: [0.7, 0.4],
            x_cmd: [0.7, 0.4],
            f_n: 10.0 + nan,
            f_ref: 10.0,
            ..Default::default()
        }
    }

    #[test]
    fn summary_of_a_run_without_ticks_csv_says_why_there_are_no_metrics() {
        let dir = tempfile::tempdir().unwrap();
        let s = write(dir.path(), "x", &scenario(), Mode::Lockstep).unwrap();
        assert_eq!(s.ticks, 0);
        let why = s.metrics["incomplete"].as_str().unwrap();
        assert!(why.starts_with("ticks.csv"), "{why}");
        assert!(dir.path().join("summary.json").is_file());
    }

    #[test]
    fn summary_of_an_empty_or_stateless_run_has_no_metrics_and_says_why() {
        let dir = tempfile::tempdir().unwrap();
        write_ticks(dir.path(), &[]);
        let s = write(dir.path(), "x", &scenario(), Mode::Realtime).unwrap();
        assert_eq!(s.metrics["incomplete"], "no metrics: no tick was recorded");
        assert!(s.metrics.get("force_iae").is_none());
        write_ticks(dir.path(), &[row(0, false), row(1, false)]);
        let s = write(dir.path(), "x", &scenario(), Mode::Realtime).unwrap();
        let why = s.metrics["incomplete"].as_str().unwrap();
        assert!(why.contains("none of the 2 recorded ticks"), "{why}");
    }

    #[test]
    fn summary_of_a_run_stopped_early_has_partial_metrics() {
        let dir = tempfile::tempdir().unwrap();
        let rows: Vec<_> = (0..300).map(|k| row(k, k != 7)).collect();
        write_ticks(dir.path(), &rows);
        let s = write(dir.path(), "x", &scenario(), Mode::Triggered).unwrap();
        assert_eq!(s.ticks, 300);
        assert_eq!(s.mode, "triggered");
        assert!(s.metrics["force_iae"].is_number(), "{}", s.metrics);
        let why = s.metrics["incomplete"].as_str().unwrap();
        assert!(why.contains("299 of 10000 ticks"), "{why}");
        // Read back from disk the same.
        let back = runfolder::read_summary(&dir.path().join("summary.json")).unwrap();
        assert_eq!(back.metrics, s.metrics);
    }

    #[test]
    fn a_run_that_never_ticked_says_how_it_ended_and_shows_no_zero_percentiles() {
        // The controller gave up waiting for its plant: timing.json has its
        // outcome and zero ticks, log.json every tick after the stop.
        let dir = tempfile::tempdir().unwrap();
        let why = "error: no state from a plant on `p/state` within 1500 ms";
        let timing = serde_json::json!({
            "outcome": why,
            "timing": {"ticks": 0, "misses": 0, "lateness_ns": {"p50": 0, "max": 0}},
            "degraded": [],
        });
        std::fs::write(dir.path().join("timing.json"), timing.to_string()).unwrap();
        let log =
            serde_json::json!({"ticks_logged": 0, "ticks_lost": 10000, "lost_after_stop": 10000});
        std::fs::write(dir.path().join("log.json"), log.to_string()).unwrap();
        let s = write(dir.path(), "x", &scenario(), Mode::Realtime).unwrap();
        assert_eq!(s.outcome.as_deref(), Some(why));
        let back = runfolder::read_summary(&dir.path().join("summary.json")).unwrap();
        assert_eq!(back.outcome.as_deref(), Some(why));
        let lines = table(&s, dir.path()).join("\n");
        assert!(lines.contains(&format!("outcome        {why}")), "{lines}");
        assert!(lines.contains("no tick ran"), "{lines}");
        assert!(
            !lines.contains("lateness_ns"),
            "no table of zeros:\n{lines}"
        );
        assert!(lines.contains("10000 after the stop, never run"), "{lines}");
    }

    #[test]
    fn the_loop_delay_of_timing_json_is_merged_and_shown() {
        let dir = tempfile::tempdir().unwrap();
        let timing = serde_json::json!({
            "timing": {"ticks": 100},
            "delay": {"measurements": 99, "min": 1, "p50": 1, "p99": 2, "max": 2,
                      "counts": {"1": 97, "2": 2}, "steps": 100, "steps_declared": 1,
                      "declared_periods": 1},
        });
        std::fs::write(dir.path().join("timing.json"), timing.to_string()).unwrap();
        let s = write(dir.path(), "x", &scenario(), Mode::Realtime).unwrap();
        let back = runfolder::read_summary(&dir.path().join("summary.json")).unwrap();
        assert_eq!(back.delay, s.delay);
        assert_eq!(s.delay.as_ref().unwrap()["counts"]["2"], 2);
        let lines = table(&s, dir.path()).join("\n");
        assert!(
            lines.contains(
                "loop delay     99 measurements, p50 1 p99 2 max 2 periods; declared (1) on 1 of 100 steps"
            ),
            "{lines}"
        );
    }

    #[test]
    fn skipped_releases_are_told_apart_from_lost_rows() {
        let dir = tempfile::tempdir().unwrap();
        let timing = serde_json::json!({"timing": {"ticks": 100, "skipped": 7}});
        std::fs::write(dir.path().join("timing.json"), timing.to_string()).unwrap();
        let log = serde_json::json!({"ticks_logged": 100, "ticks_lost": 0});
        std::fs::write(dir.path().join("log.json"), log.to_string()).unwrap();
        let s = write(dir.path(), "x", &scenario(), Mode::Realtime).unwrap();
        let lines = table(&s, dir.path()).join("\n");
        assert!(
            lines.contains(
                "logger         100 logged, 0 lost; the controller skipped 7 releases (rows flagged SKIPPED)"
            ),
            "{lines}"
        );
    }
}
