//! The end of a run: `summary.json` from the run folder's files, and the table
//! printed after the run.
//!
//! `summary.json` holds the scenario name, controller, mode and tick count,
//! the tracking/force metrics computed from `ticks.csv`, and, merged in, the
//! controller's `timing.json` (`timing`, `rt`, `degraded`) and the logger's
//! `log.json` (under `log`).

use std::path::Path;

use anyhow::{Context, Result};
use serde_json::Value;
use shared::Scenario;

use super::Mode;
use crate::metrics::Metrics;
use crate::results::kind_name;
use crate::runfolder::{self, RunFolder, Summary, SummaryValue, TICKS_FILE};

fn read_json(path: &Path) -> Option<Value> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// Writes `summary.json` into `out` and returns it. `name` is the scenario's
/// name for reports.
pub fn write(out: &Path, name: &str, scenario: &Scenario, mode: Mode) -> Result<SummaryValue> {
    let folder = RunFolder::create(out)?;
    let ticks = runfolder::read_ticks(&out.join(TICKS_FILE)).context("reading ticks.csv")?;
    // Metrics of an incomplete run may not be computable; the summary is still
    // written so the timing and the accounting are not lost.
    let metrics = std::panic::catch_unwind(|| Metrics::compute(&ticks, scenario))
        .ok()
        .and_then(|m| serde_json::to_value(m).ok())
        .unwrap_or(Value::Null);
    let timing = read_json(&out.join("timing.json"));
    let part = |key: &str| timing.as_ref().and_then(|t| t.get(key)).cloned();
    let degraded = part("degraded")
        .and_then(|d| serde_json::from_value::<Vec<String>>(d).ok())
        .unwrap_or_default();
    let summary = Summary {
        scenario: name.to_string(),
        controller: kind_name(scenario.controller.kind).to_string(),
        mode: mode.as_str().to_string(),
        ticks: ticks.len() as u64,
        metrics,
        timing: part("timing"),
        rt: part("rt"),
        log: read_json(&out.join("log.json")),
        degraded,
    };
    folder.write_summary(&summary)?;
    Ok(summary)
}

/// Prints the summary table.
pub fn print_table(summary: &SummaryValue, out: &Path) {
    let s = serde_json::to_value(summary).unwrap_or(Value::Null);
    let num = |v: &Value| v.as_u64().map_or("-".to_string(), |n| n.to_string());
    println!("run folder     {}", out.display());
    println!(
        "scenario       {}  controller {}  mode {}  ticks {}",
        s["scenario"].as_str().unwrap_or(""),
        s["controller"].as_str().unwrap_or(""),
        s["mode"].as_str().unwrap_or(""),
        num(&s["ticks"])
    );
    if let Some(m) = s["metrics"].as_object() {
        for (k, v) in m {
            println!("{k:<26} {}", crate::report::table::fmt_value(Some(v)));
        }
    }
    let log = &s["log"];
    println!(
        "logger         {} logged, {} lost",
        num(&log["ticks_logged"]),
        num(&log["ticks_lost"])
    );
    let t = &s["timing"];
    if !t.is_null() {
        println!(
            "timing         misses {}  max consecutive {}  stale {}  rejected {}",
            num(&t["misses"]),
            num(&t["max_consecutive_misses"]),
            num(&t["stale"]),
            num(&t["rejected"])
        );
        println!(
            "               {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
            "p50", "p90", "p99", "p99.9", "p99.99", "max"
        );
        for key in ["lateness_ns", "compute_ns", "cycle_ns", "state_age_ns"] {
            let h = &t[key];
            let cell = |k: &str| h[k].as_i64().map_or("-".to_string(), |n| n.to_string());
            println!(
                "{key:<14} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
                cell("p50"),
                cell("p90"),
                cell("p99"),
                cell("p999"),
                cell("p9999"),
                cell("max")
            );
        }
    }
    if let Some(d) = s["degraded"].as_array() {
        for d in d {
            println!("degraded:      {}", d.as_str().unwrap_or(""));
        }
    }
}
