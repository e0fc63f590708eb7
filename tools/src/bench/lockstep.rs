//! Stage 4, lockstep throughput: ticks per second of the three-process
//! lockstep run (`fnnpid run --mode lockstep`, logger on) against the
//! in-process closed loop (`tools::sim::run`) on the same scenario.

use std::collections::BTreeMap;
use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use serde::Serialize;
use shared::scenario::ControllerKind;
use shared::Scenario;

use super::looprun::{self, Bins};
use super::procs::ProcUsage;
use super::stats::ratio;
use super::variant::Variant;

/// What stage 4 measured.
#[derive(Debug, Clone, Serialize)]
pub struct LockstepReport {
    /// Ticks of each run.
    pub ticks: u64,
    /// `fnnpid run --mode lockstep`: ticks over the whole run's wall time
    /// (start-up, handshake and log flush included).
    pub ticks_per_s: f64,
    /// The same run's steady rate: 1 s / median controller cycle.
    pub steady_ticks_per_s: f64,
    /// In-process loop (`tools::sim::run`, no files), ticks per second.
    pub inprocess_ticks_per_s: f64,
    /// `ticks_per_s / inprocess_ticks_per_s`.
    pub ratio: f64,
    /// `steady_ticks_per_s / inprocess_ticks_per_s`.
    pub steady_ratio: f64,
    /// Wall time of the three-process run (s).
    pub wall_s: f64,
    /// Samples the logger lost, if reported (must be 0 in lockstep).
    pub log_lost: Option<u64>,
    /// Peak memory and shared memory of each process of the run.
    #[serde(skip)]
    pub usage: BTreeMap<String, ProcUsage>,
}

/// Ticks per second of the in-process loop over `scenario`.
pub fn inprocess_ticks_per_s(scenario: &Scenario, kind: ControllerKind) -> Result<f64> {
    let start = Instant::now();
    let mut n = 0u64;
    crate::sim::run(scenario, kind, |r| {
        black_box(r);
        n += 1;
    })
    .map_err(|e| anyhow::anyhow!("in-process loop failed: {e}"))?;
    Ok(n as f64 / start.elapsed().as_secs_f64().max(1e-9))
}

/// Runs stage 4.
pub fn run(
    bins: &Bins,
    scenario_text: &str,
    origin: &str,
    kind: ControllerKind,
    ticks: u64,
    dir: &Path,
    tick: impl FnMut(),
) -> Result<LockstepReport> {
    std::fs::create_dir_all(dir)?;
    let base = Scenario::parse(scenario_text, origin).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut runtime = Vec::new();
    // The logger's buffer must hold a whole lockstep run (it never blocks the loop).
    let buffer = (ticks as usize + 1024).max(base.runtime_logger_buffer_hint());
    runtime.push((
        "logger_buffer".to_string(),
        toml::Value::Integer(buffer as i64),
    ));
    let variant = Variant {
        duration_s: Some(ticks as f64 * base.timing.period_s),
        runtime,
        ..Variant::default()
    };
    let scen_path = dir.join("lockstep.toml");
    let text = variant.apply(scenario_text, origin)?;
    std::fs::write(&scen_path, &text)
        .with_context(|| format!("cannot write {}", scen_path.display()))?;
    let scen = Scenario::parse(&text, "lockstep variant").map_err(|e| anyhow::anyhow!("{e}"))?;

    let inprocess = inprocess_ticks_per_s(&scen, kind)?;
    let run = looprun::fnnpid_run(
        bins,
        &scen_path,
        "lockstep",
        &dir.join("run"),
        &["--controller".to_string(), kind_name(kind)],
        Duration::from_secs(300),
        tick,
    )?;
    let done = run
        .summary
        .get("ticks")
        .and_then(serde_json::Value::as_u64)
        .unwrap_or(0);
    let done = if done == 0 {
        run.timing_f64("ticks").unwrap_or(0.0) as u64
    } else {
        done
    };
    let per_s = done as f64 / run.wall_s.max(1e-9);
    let cycle_p50 = run
        .timing("cycle_ns")
        .and_then(|c| c.get("p50"))
        .and_then(serde_json::Value::as_f64)
        .unwrap_or(0.0);
    let steady = ratio(1e9, cycle_p50);
    Ok(LockstepReport {
        ticks: done,
        ticks_per_s: per_s,
        steady_ticks_per_s: steady,
        inprocess_ticks_per_s: inprocess,
        ratio: ratio(per_s, inprocess),
        steady_ratio: ratio(steady, inprocess),
        wall_s: run.wall_s,
        log_lost: run
            .summary
            .get("log")
            .and_then(|l| l.get("ticks_lost"))
            .and_then(serde_json::Value::as_u64),
        usage: run.usage,
    })
}

/// The command-line name of a controller kind (`fnn-pid`, …).
pub fn kind_name(kind: ControllerKind) -> String {
    serde_json::to_value(kind)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| "fnn-pid".into())
}

/// Logger buffer default, read from the scenario where the field exists.
trait LoggerBufferHint {
    fn runtime_logger_buffer_hint(&self) -> usize;
}

impl LoggerBufferHint for Scenario {
    fn runtime_logger_buffer_hint(&self) -> usize {
        toml::Value::try_from(&self.runtime)
            .ok()
            .and_then(|v| v.get("logger_buffer").and_then(toml::Value::as_integer))
            .map_or(0, |v| v as usize)
    }
}
