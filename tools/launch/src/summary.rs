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
use shared::Scenario;

use super::Mode;
use report::table::fmt_opt;
use runfolder::metrics::{Metrics, MetricsError, RunMetrics};
use runfolder::recording::{add_attachment, ReadError};
use runfolder::{
    MissSummary, RunFolder, RunFolderError, Summary, SummaryMetrics, MCAP_FILE, SUMMARY_FILE,
    TICKS_FILE,
};

/// An optional file of the run folder: `None` when absent, and when it cannot
/// be read (a process killed mid-write), with a warning: the summary is
/// written all the same.
fn optional<T>(read: Result<Option<T>, RunFolderError>) -> Option<T> {
    read.unwrap_or_else(|e| {
        shared::errln!("fnnpid run: warning: {e}");
        None
    })
}

/// Writes `summary.json` into `out` (with `misses`, the misses explained,
/// when there are) and returns it; then attaches it to `run.mcap` when the
/// run has one ([`attach`]). `name` is the scenario's name for reports.
pub fn write(
    out: &Path,
    name: &str,
    scenario: &Scenario,
    mode: Mode,
    misses: Option<MissSummary>,
) -> Result<Summary> {
    let folder = RunFolder::create(out)?;
    // The summary is written also when the metrics cannot be (a run stopped
    // early, a logger that failed), so the timing and the accounting are kept.
    let (ticks, metrics) = match Metrics::of_ticks_file(&out.join(TICKS_FILE), scenario) {
        Ok((rows, m)) => (rows, summary_metrics(m)),
        Err(e) => (0, SummaryMetrics::none(format!("{TICKS_FILE}: {e}"))),
    };
    let timing = optional(runfolder::read_timing(out));
    let summary = Summary {
        scenario: name.to_string(),
        controller: scenario.controller.kind.name().to_string(),
        mode: mode.as_str().to_string(),
        ticks,
        metrics,
        degraded: timing
            .as_ref()
            .map(|t| t.degraded.clone())
            .unwrap_or_default(),
        outcome: timing.as_ref().map(|t| t.outcome.clone()),
        rt: timing.as_ref().map(|t| t.rt.clone()),
        delay: timing.as_ref().and_then(|t| t.delay.clone()),
        timing: timing.map(|t| t.timing),
        log: optional(runfolder::read_log(out)),
        misses,
    };
    folder.write_summary(&summary)?;
    if let Err(e) = attach(out) {
        shared::errln!("fnnpid run: warning: {SUMMARY_FILE} not attached to {MCAP_FILE}: {e}");
    }
    Ok(summary)
}

/// Adds `summary.json` to the run's `run.mcap` as an attachment (the logger
/// wrote the recording and ended before the summary existed): the file is
/// rewritten ([`runfolder::recording::add_attachment`]), after the run, never
/// during it. Nothing to do without a recording (`--no-mcap`); returns
/// whether it attached.
pub fn attach(out: &Path) -> Result<bool, ReadError> {
    let mcap = out.join(MCAP_FILE);
    if !mcap.is_file() {
        return Ok(false);
    }
    let path = out.join(SUMMARY_FILE);
    let data = std::fs::read(&path).map_err(|source| ReadError::Io { path, source })?;
    add_attachment(&mcap, SUMMARY_FILE, "application/json", &data)?;
    Ok(true)
}

/// `metrics` of `summary.json`: the metrics, plus why they cover less than
/// the run when they do; only why when there are none.
pub fn summary_metrics(m: Result<RunMetrics, MetricsError>) -> SummaryMetrics {
    match m {
        Ok(run) => SummaryMetrics {
            values: Some(run.metrics),
            incomplete: run.incomplete,
        },
        Err(e) => SummaryMetrics::none(format!("no metrics: {e}")),
    }
}

/// Writes the loop's release lateness in `cyclictest -h`'s format
/// (`lateness.hist`, [`runfolder::hist`]) from the controller's
/// `timing.hlog`, so cyclictest's plotting scripts draw the run beside the
/// machine's floor. Returns whether it wrote one: a lockstep run (no clock,
/// no lateness) or a run without the log has none.
pub fn write_lateness_hist(out: &Path) -> Result<bool> {
    use runfolder::hist::{CyclicHist, LATENESS_HIST_BUCKETS, LATENESS_HIST_FILE};
    let log = out.join(runfolder::TIMING_HLOG_FILE);
    if !log.is_file() {
        return Ok(false);
    }
    let h = match report::hlog::read(&log, Some("lateness")) {
        Ok(Some(h)) if !h.is_empty() => h,
        Ok(_) => return Ok(false),
        Err(e) => anyhow::bail!("{}: {e}", log.display()),
    };
    let note = "fnnpid run: controller release lateness (timing.hlog, tag lateness), 1 µs buckets";
    CyclicHist::of_histogram(&h, LATENESS_HIST_BUCKETS, &[note])
        .write(&out.join(LATENESS_HIST_FILE))?;
    Ok(true)
}

/// Prints the summary table.
pub fn print_table(summary: &Summary, out: &Path) {
    for line in table(summary, out) {
        shared::outln!("{line}");
    }
}

/// The metrics' lines of the summary table, by key in alphabetical order,
/// `incomplete` among them.
fn metric_lines(m: &SummaryMetrics) -> Vec<String> {
    let mut cells: Vec<(&str, String)> = match &m.values {
        Some(v) => v.values().iter().map(|(k, v)| (*k, fmt_opt(*v))).collect(),
        None => Vec::new(),
    };
    if let Some(why) = &m.incomplete {
        cells.push(("incomplete", why.clone()));
    }
    cells.sort_by(|a, b| a.0.cmp(b.0));
    cells
        .into_iter()
        .map(|(k, v)| format!("{k:<26} {v}"))
        .collect()
}

/// The lines of the summary table.
pub fn table(s: &Summary, out: &Path) -> Vec<String> {
    let mut lines = Vec::new();
    let num = |v: Option<u64>| v.map_or("-".to_string(), |n| n.to_string());
    lines.push(format!("run folder     {}", out.display()));
    lines.push(format!(
        "scenario       {}  controller {}  mode {}  ticks {}",
        s.scenario, s.controller, s.mode, s.ticks
    ));
    lines.extend(metric_lines(&s.metrics));
    let log = s.log.as_ref();
    let mut notes = String::new();
    if let Some(n) = log.map(|l| l.lost_after_stop).filter(|n| *n > 0) {
        notes.push_str(&format!(" ({n} after the stop, never run)"));
    }
    if let Some(n) = s.timing.as_ref().map(|t| t.skipped).filter(|n| *n > 0) {
        // Skipped releases are logged (rows flagged SKIPPED), not lost.
        notes.push_str(&format!(
            "; the controller skipped {n} releases (rows flagged SKIPPED)"
        ));
    }
    lines.push(format!(
        "logger         {} logged, {} lost{notes}",
        num(log.map(|l| l.ticks_logged)),
        num(log.map(|l| l.ticks_lost))
    ));
    if let Some(o) = &s.outcome {
        lines.push(format!("outcome        {o}"));
    }
    match &s.timing {
        Some(t) if t.ticks == 0 => {
            lines.push("timing         no tick ran: nothing timed".to_string())
        }
        Some(t) => {
            lines.push(format!(
                "timing         misses {}  max consecutive {}  stale {}  rejected {}",
                t.misses, t.max_consecutive_misses, t.stale, t.rejected
            ));
            lines.push(format!(
                "               {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
                "p50", "p90", "p99", "p99.9", "p99.99", "max"
            ));
            for (key, h) in t.histograms() {
                lines.push(format!(
                    "{key:<14} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
                    h.p50, h.p90, h.p99, h.p999, h.p9999, h.max
                ));
            }
        }
        None => {}
    }
    if let Some(d) = &s.delay {
        lines.push(format!(
            "loop delay     {}",
            runfolder::delay_line(d, false)
        ));
    }
    for d in &s.degraded {
        lines.push(format!("degraded:      {d}"));
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;
    use runfolder::record::TickRecord;
    use runfolder::{LogFile, Timing, TimingFile};
    use shared::delay::DelaySummary;

    fn timing_file(timing: Timing) -> TimingFile {
        TimingFile {
            mode: Mode::Realtime,
            prefix: "p".into(),
            outcome: "completed".into(),
            timing,
            delay: None,
            rt: Default::default(),
            degraded: Vec::new(),
        }
    }

    fn write_timing(dir: &Path, t: &TimingFile) {
        runfolder::write_json(&dir.join(runfolder::TIMING_FILE), t).unwrap();
    }

    fn write_log(dir: &Path, logged: u64, lost: u64, after_stop: u64) {
        let log = LogFile {
            ticks: logged + lost,
            ticks_logged: logged,
            ticks_lost: lost,
            lost_after_stop: after_stop,
            ..LogFile::default()
        };
        runfolder::write_json(&dir.join(runfolder::LOG_FILE), &log).unwrap();
    }

    fn scenario() -> Scenario {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml");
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
        let s = write(dir.path(), "x", &scenario(), Mode::Lockstep, None).unwrap();
        assert_eq!(s.ticks, 0);
        let why = s.metrics.incomplete.as_deref().unwrap();
        assert!(why.starts_with("ticks.csv"), "{why}");
        assert!(dir.path().join(runfolder::SUMMARY_FILE).is_file());
        // No run.mcap (`--no-mcap`): nothing attached, none made.
        assert!(!attach(dir.path()).unwrap());
        assert!(!dir.path().join(MCAP_FILE).exists());
        // A run.mcap that is not one: a warning, the summary written all the same.
        std::fs::write(dir.path().join(MCAP_FILE), b"not an mcap").unwrap();
        let e = attach(dir.path()).unwrap_err().to_string();
        assert!(e.contains("run.mcap"), "{e}");
        assert!(write(dir.path(), "x", &scenario(), Mode::Lockstep, None).is_ok());
    }

    #[test]
    fn summary_of_an_empty_or_stateless_run_has_no_metrics_and_says_why() {
        let dir = tempfile::tempdir().unwrap();
        write_ticks(dir.path(), &[]);
        let s = write(dir.path(), "x", &scenario(), Mode::Realtime, None).unwrap();
        assert_eq!(
            s.metrics,
            SummaryMetrics::none("no metrics: no tick was recorded".into())
        );
        write_ticks(dir.path(), &[row(0, false), row(1, false)]);
        let s = write(dir.path(), "x", &scenario(), Mode::Realtime, None).unwrap();
        let why = s.metrics.incomplete.as_deref().unwrap();
        assert!(why.contains("none of the 2 recorded ticks"), "{why}");
    }

    #[test]
    fn summary_of_a_run_stopped_early_has_partial_metrics() {
        let dir = tempfile::tempdir().unwrap();
        let rows: Vec<_> = (0..300).map(|k| row(k, k != 7)).collect();
        write_ticks(dir.path(), &rows);
        let s = write(dir.path(), "x", &scenario(), Mode::Triggered, None).unwrap();
        assert_eq!(s.ticks, 300);
        assert_eq!(s.mode, "triggered");
        assert!(s.metrics.values.as_ref().unwrap().force_iae.is_finite());
        let why = s.metrics.incomplete.as_deref().unwrap();
        assert!(why.contains("299 of 10000 ticks"), "{why}");
        // Read back from disk the same.
        let back = runfolder::read_summary(&dir.path().join(runfolder::SUMMARY_FILE)).unwrap();
        assert_eq!(back.metrics, s.metrics);
    }

    #[test]
    fn a_run_that_never_ticked_says_how_it_ended_and_shows_no_zero_percentiles() {
        // The controller gave up waiting for its plant: timing.json has its
        // outcome and zero ticks, log.json every tick after the stop.
        let dir = tempfile::tempdir().unwrap();
        let why = "error: no state from a plant on `p/state` within 1500 ms";
        let mut timing = timing_file(Timing::default());
        timing.outcome = why.into();
        write_timing(dir.path(), &timing);
        write_log(dir.path(), 0, 10000, 10000);
        let s = write(dir.path(), "x", &scenario(), Mode::Realtime, None).unwrap();
        assert_eq!(s.outcome.as_deref(), Some(why));
        let back = runfolder::read_summary(&dir.path().join(runfolder::SUMMARY_FILE)).unwrap();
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
        let mut timing = timing_file(Timing {
            ticks: 100,
            ..Timing::default()
        });
        timing.delay = Some(DelaySummary {
            measurements: 99,
            min: Some(1),
            p50: Some(1),
            p99: Some(2),
            max: Some(2),
            counts: [(1, 97), (2, 2)].into(),
            beyond: 0,
            steps: 100,
            steps_declared: 1,
            declared_periods: 1,
        });
        write_timing(dir.path(), &timing);
        let s = write(dir.path(), "x", &scenario(), Mode::Realtime, None).unwrap();
        let back = runfolder::read_summary(&dir.path().join(runfolder::SUMMARY_FILE)).unwrap();
        assert_eq!(back.delay, s.delay);
        assert_eq!(s.delay.as_ref().unwrap().counts[&2], 2);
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
        write_timing(
            dir.path(),
            &timing_file(Timing {
                ticks: 100,
                skipped: 7,
                ..Timing::default()
            }),
        );
        write_log(dir.path(), 100, 0, 0);
        let s = write(dir.path(), "x", &scenario(), Mode::Realtime, None).unwrap();
        let lines = table(&s, dir.path()).join("\n");
        assert!(
            lines.contains(
                "logger         100 logged, 0 lost; the controller skipped 7 releases (rows flagged SKIPPED)"
            ),
            "{lines}"
        );
    }
}
