//! Stage 3, highest clean rate: `fnnpid run --mode realtime` (plant,
//! controller and logger) at each rate of a sweep, beside cyclictest at the
//! same interval for the same time.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use anyhow::Result;
use serde::Serialize;

use super::cyclictest;
use super::looprun::{self, Bins, LoopRun};
use super::procs::ProcUsage;
use super::variant::Variant;

/// Largest miss ratio of a "clean" rate.
pub const CLEAN_MISS_RATIO: f64 = 1e-3;

/// One rate of the sweep.
#[derive(Debug, Clone, Serialize)]
pub struct RateRow {
    /// Control rate (Hz).
    pub hz: u64,
    /// Release slots of the run.
    pub ticks: u64,
    /// Deadline misses.
    pub misses: u64,
    /// `misses / ticks`.
    pub miss_ratio: f64,
    /// Controller release lateness p99.9 (ns).
    pub lateness_p999_ns: f64,
    /// Controller release lateness max (ns).
    pub lateness_max_ns: f64,
    /// Bounded spin used (µs).
    pub spin_us: u64,
    /// CPU use of each process, % of one core over the run.
    pub cpu_pct: BTreeMap<String, f64>,
    /// Samples the logger lost (`log.ticks_lost`), if reported.
    pub log_lost: Option<u64>,
    /// cyclictest wake-ups later than one period at this interval.
    pub cyclictest_late: u64,
    /// cyclictest wake-ups.
    pub cyclictest_loops: u64,
    /// Why the run failed, if it did (the row then counts as not clean).
    pub error: Option<String>,
    /// Peak memory and shared memory of each process.
    #[serde(skip)]
    pub usage: BTreeMap<String, ProcUsage>,
}

/// What stage 3 measured.
#[derive(Debug, Clone, Serialize)]
pub struct RateReport {
    /// One row per rate.
    pub rows: Vec<RateRow>,
    /// Highest rate whose miss ratio stayed below [`CLEAN_MISS_RATIO`] (0: none).
    pub max_clean_hz: f64,
    /// Seconds per rate.
    pub seconds: f64,
}

/// Settings of the sweep.
#[derive(Debug, Clone)]
pub struct RateSettings {
    /// Rates (Hz).
    pub rates: Vec<u64>,
    /// Seconds per rate.
    pub seconds: f64,
    /// SCHED_FIFO priority.
    pub priority: u8,
    /// Controller CPU.
    pub cpu: usize,
    /// Bounded spin (µs) at 1 kHz; at higher rates at most a quarter period.
    pub spin_us: u64,
    /// Extra arguments of `fnnpid run` (the controller kind).
    pub controller_args: Vec<String>,
}

fn row_from(hz: u64, run: &LoopRun, seconds: f64, spin_us: u64) -> RateRow {
    let ticks = run.timing_f64("ticks").unwrap_or(0.0) as u64;
    let misses = run.timing_f64("misses").unwrap_or(0.0) as u64;
    let late = |k: &str| {
        run.timing("lateness_ns")
            .and_then(|v| v.get(k))
            .and_then(serde_json::Value::as_f64)
            .unwrap_or(f64::NAN)
    };
    let cpu_pct = run
        .usage
        .iter()
        .map(|(k, u)| (k.clone(), 100.0 * u.cpu_s / seconds.max(1e-9)))
        .collect();
    let log_lost = run
        .summary
        .get("log")
        .and_then(|l| l.get("ticks_lost"))
        .and_then(serde_json::Value::as_u64);
    RateRow {
        hz,
        ticks,
        misses,
        miss_ratio: if ticks == 0 {
            1.0
        } else {
            misses as f64 / ticks as f64
        },
        lateness_p999_ns: late("p999"),
        lateness_max_ns: late("max"),
        spin_us,
        cpu_pct,
        log_lost,
        cyclictest_late: 0,
        cyclictest_loops: 0,
        error: None,
        usage: run.usage.clone(),
    }
}

/// Highest clean rate of a sweep.
pub fn max_clean_hz(rows: &[RateRow]) -> f64 {
    rows.iter()
        .filter(|r| r.error.is_none() && r.ticks > 0 && r.miss_ratio < CLEAN_MISS_RATIO)
        .map(|r| r.hz as f64)
        .fold(0.0, f64::max)
}

/// Runs stage 3; a rate that fails is recorded with its error, not fatal.
pub fn run(
    bins: &Bins,
    cyclictest_exe: &Path,
    scenario_text: &str,
    origin: &str,
    s: &RateSettings,
    dir: &Path,
    mut tick: impl FnMut(),
) -> Result<RateReport> {
    std::fs::create_dir_all(dir)?;
    let mut rows = Vec::new();
    for &hz in &s.rates {
        super::procs::check_interrupt()?;
        let interval_us = (1e6 / hz as f64).round().max(1.0) as u64;
        let spin_us = s.spin_us.min(interval_us / 4);
        let variant = Variant {
            period_s: Some(1.0 / hz as f64),
            duration_s: Some(s.seconds),
            priority: Some(s.priority),
            cpu: Some(s.cpu),
            runtime: super::variant::timing_run_keys(spin_us),
        };
        let scen = dir.join(format!("{hz}hz.toml"));
        let timeout = Duration::from_secs_f64(s.seconds * 3.0 + 60.0);
        let result = variant.write(scenario_text, origin, &scen).and_then(|()| {
            looprun::fnnpid_run(
                bins,
                &scen,
                "realtime",
                &dir.join(format!("{hz}hz")),
                &s.controller_args,
                timeout,
                &mut tick,
            )
        });
        let mut row = match result {
            Ok(run) => row_from(hz, &run, s.seconds, spin_us),
            Err(e) => {
                super::procs::check_interrupt()?;
                RateRow {
                    hz,
                    ticks: 0,
                    misses: 0,
                    miss_ratio: 1.0,
                    lateness_p999_ns: f64::NAN,
                    lateness_max_ns: f64::NAN,
                    spin_us,
                    cpu_pct: BTreeMap::new(),
                    log_lost: None,
                    cyclictest_late: 0,
                    cyclictest_loops: 0,
                    error: Some(format!("{e:#}")),
                    usage: BTreeMap::new(),
                }
            }
        };
        let loops = ((s.seconds * 1e6) / interval_us as f64).round().max(1.0) as u64;
        let ct = cyclictest::run(
            cyclictest_exe,
            interval_us,
            loops,
            s.priority,
            s.cpu,
            &dir.join(format!("cyclictest-{hz}hz.log")),
        )?;
        row.cyclictest_late = ct.late_by_period;
        row.cyclictest_loops = loops;
        tick();
        rows.push(row);
    }
    Ok(RateReport {
        max_clean_hz: max_clean_hz(&rows),
        rows,
        seconds: s.seconds,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(hz: u64, ticks: u64, misses: u64) -> RateRow {
        RateRow {
            hz,
            ticks,
            misses,
            miss_ratio: misses as f64 / ticks.max(1) as f64,
            lateness_p999_ns: 0.0,
            lateness_max_ns: 0.0,
            spin_us: 0,
            cpu_pct: BTreeMap::new(),
            log_lost: None,
            cyclictest_late: 0,
            cyclictest_loops: 0,
            error: None,
            usage: BTreeMap::new(),
        }
    }

    #[test]
    fn highest_clean_rate_ignores_dirty_and_failed_rows() {
        let mut rows = vec![
            row(1000, 10_000, 0),
            row(2000, 20_000, 5),
            row(5000, 50_000, 100),
        ];
        assert_eq!(max_clean_hz(&rows), 2000.0);
        rows[1].error = Some("x".into());
        assert_eq!(max_clean_hz(&rows), 1000.0);
        assert_eq!(max_clean_hz(&[]), 0.0);
    }
}
