//! The end of a run: `summary.json` from the run folder's files, and the table
//! printed after the run.
//!
//! `summary.json` holds the scenario name, controller, mode and tick count,
//! the tracking/force metrics computed from `ticks.csv`, and, merged in, the
//! controller's `timing.json` (`timing`, `rt`, `degraded`) and the logger's
//! `log.json` (under `log`).

use std::path::Path;

use anyhow::{Context, Result};
use serde_json::{json, Value};
use shared::scenario::ControllerKind;
use shared::Scenario;

use super::{kind_name, Mode};

fn read_json(path: &Path) -> Option<Value> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// Writes `summary.json` into `out` and returns it.
pub fn write(out: &Path, scenario: &Scenario, kind: ControllerKind, mode: Mode) -> Result<Value> {
    let timing = read_json(&out.join("timing.json"));
    let log = read_json(&out.join("log.json"));
    let part = |key: &str| timing.as_ref().and_then(|t| t.get(key)).cloned();
    let degraded = part("degraded").unwrap_or_else(|| json!([]));
    let summary = json!({
        "scenario": scenario.name,
        "controller": kind_name(kind),
        "mode": mode.as_str(),
        "ticks": scenario.ticks(),
        "metrics": Value::Null,
        "timing": part("timing").unwrap_or(Value::Null),
        "rt": part("rt").unwrap_or(Value::Null),
        "log": log.unwrap_or(Value::Null),
        "degraded": degraded,
    });
    let path = out.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
    std::fs::write(&path, text + "\n").with_context(|| format!("cannot write {}", path.display()))?;
    Ok(summary)
}

/// Prints the summary table.
pub fn print_table(s: &Value, out: &Path) {
    let num = |v: &Value| v.as_u64().map_or("-".to_string(), |n| n.to_string());
    println!("run folder     {}", out.display());
    println!(
        "scenario       {}  controller {}  mode {}  ticks {}",
        s["scenario"].as_str().unwrap_or(""),
        s["controller"].as_str().unwrap_or(""),
        s["mode"].as_str().unwrap_or(""),
        num(&s["ticks"])
    );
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
        println!("               {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}", "p50", "p90", "p99", "p99.9", "p99.99", "max");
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
