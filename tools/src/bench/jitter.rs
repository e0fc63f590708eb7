//! Stage 2, wake-up lateness: cyclictest, then the controller in realtime mode
//! at the same interval, priority and CPU for the same number of wake-ups,
//! once sleeping only and once with the bounded spin before each release.

use std::path::Path;
use std::time::Duration;

use anyhow::Result;
use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
use hdrhistogram::serialization::Deserializer;
use hdrhistogram::Histogram;
use serde::Serialize;
use serde_json::Value;

use super::cyclictest;
use super::looprun::{self, Bins, LoopRun};
use super::stats::{self, Percentiles, Ratios};
use super::variant::Variant;

/// Settings shared by cyclictest and the controller.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct JitterSettings {
    /// Wake-up interval (µs).
    pub interval_us: u64,
    /// SCHED_FIFO priority.
    pub priority: u8,
    /// CPU both are pinned to.
    pub cpu: usize,
    /// Seconds per run.
    pub seconds: f64,
    /// Bounded spin before each release in the spin run (µs).
    pub spin_us: u64,
}

/// What stage 2 measured.
#[derive(Debug, Clone, Serialize)]
pub struct JitterReport {
    /// The settings.
    pub settings: JitterSettings,
    /// Controller release lateness, sleeping only (ns).
    pub sleep_ns: Percentiles,
    /// Controller release lateness with the bounded spin (ns).
    pub spin_ns: Percentiles,
    /// cyclictest wake-up latency (ns, 1 µs resolution).
    pub cyclictest_ns: Percentiles,
    /// Sleep-only / cyclictest, per percentile.
    pub sleep_over_cyclictest: Ratios,
    /// With spin / cyclictest, per percentile.
    pub spin_over_cyclictest: Ratios,
    /// Deadline misses of the controller (sleep only, with spin).
    pub misses: [u64; 2],
    /// The cyclictest command line.
    pub cyclictest_command: String,
    /// Real-time settings the controller reported (asked and granted), sleep run.
    pub rt: Value,
    /// "degraded: …" notes of the controller, if any.
    pub degraded: Value,
    /// Percentile distributions `(percentile %, ns)` for the plot: sleep, spin, cyclictest.
    pub distribution: Distributions,
    /// CPU and memory of plant_sim and controller in the sleep-only run.
    #[serde(skip)]
    pub usage: std::collections::BTreeMap<String, super::procs::ProcUsage>,
}

/// HdrHistogram-style percentile distributions of the three runs.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Distributions {
    /// Controller, sleep only.
    pub sleep: Vec<(f64, f64)>,
    /// Controller, with spin.
    pub spin: Vec<(f64, f64)>,
    /// cyclictest.
    pub cyclictest: Vec<(f64, f64)>,
}

/// Merges the `lateness` intervals of a controller's `timing.hlog`.
pub fn lateness_from_hlog(path: &Path) -> Option<Histogram<u64>> {
    let bytes = std::fs::read(path).ok()?;
    let mut total = stats::new_histogram();
    let mut de = Deserializer::new();
    for entry in IntervalLogIterator::new(&bytes) {
        let Ok(LogEntry::Interval(h)) = entry else {
            continue;
        };
        if h.tag().map(|t| t.as_str()) != Some("lateness") {
            continue;
        }
        let Ok(raw) = base64_decode(h.encoded_histogram()) else {
            continue;
        };
        let Ok(one): Result<Histogram<u64>, _> = de.deserialize(&mut raw.as_slice()) else {
            continue;
        };
        let _ = total.add(&one);
    }
    (!total.is_empty()).then_some(total)
}

/// Standard base64 (the interval log's encoding), without a crate of its own.
fn base64_decode(s: &str) -> Result<Vec<u8>, ()> {
    let val = |c: u8| -> Result<u32, ()> {
        Ok(match c {
            b'A'..=b'Z' => u32::from(c - b'A'),
            b'a'..=b'z' => u32::from(c - b'a') + 26,
            b'0'..=b'9' => u32::from(c - b'0') + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return Err(()),
        })
    };
    let bytes: Vec<u8> = s
        .bytes()
        .filter(|c| !c.is_ascii_whitespace() && *c != b'=')
        .collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let mut acc = 0u32;
        for (i, c) in chunk.iter().enumerate() {
            acc |= val(*c)? << (18 - 6 * i);
        }
        let n = chunk.len();
        if n < 2 {
            return Err(());
        }
        out.push((acc >> 16) as u8);
        if n > 2 {
            out.push((acc >> 8) as u8);
        }
        if n > 3 {
            out.push(acc as u8);
        }
    }
    Ok(out)
}

/// Lateness percentiles and distribution of one realtime controller run.
fn lateness(run: &LoopRun) -> Result<(Percentiles, Vec<(f64, f64)>)> {
    let ticks = run.timing_f64("ticks").unwrap_or(0.0) as u64;
    let p = run
        .timing("lateness_ns")
        .and_then(|v| Percentiles::from_json(v, ticks))
        .ok_or_else(|| {
            anyhow::anyhow!(
                "timing.json of {} has no timing.lateness_ns",
                run.dir.display()
            )
        })?;
    let dist = match lateness_from_hlog(&run.dir.join("timing.hlog")) {
        Some(h) => stats::distribution(&h),
        None => vec![
            (50.0, p.p50),
            (90.0, p.p90),
            (99.0, p.p99),
            (99.9, p.p999),
            (99.99, p.p9999),
            (100.0, p.max),
        ],
    };
    Ok((p, dist))
}

/// One realtime controller run at the jitter settings, spinning `spin_us`.
fn controller_run(
    bins: &Bins,
    scenario_text: &str,
    origin: &str,
    s: &JitterSettings,
    spin_us: u64,
    dir: &Path,
    tick: &mut dyn FnMut(),
) -> Result<LoopRun> {
    std::fs::create_dir_all(dir)?;
    let variant = Variant {
        period_s: Some(s.interval_us as f64 * 1e-6),
        duration_s: Some(s.seconds),
        priority: Some(s.priority),
        cpu: Some(s.cpu),
        runtime: super::variant::timing_run_keys(spin_us),
    };
    let scen = dir.join("scenario.toml");
    variant.write(scenario_text, origin, &scen)?;
    let timeout = Duration::from_secs_f64(s.seconds * 3.0 + 60.0);
    looprun::plant_and_controller(bins, &scen, "realtime", &[], dir, timeout, tick)
}

/// Runs stage 2.
pub fn run(
    bins: &Bins,
    cyclictest_exe: &Path,
    scenario_text: &str,
    origin: &str,
    s: JitterSettings,
    dir: &Path,
    mut tick: impl FnMut(),
) -> Result<JitterReport> {
    std::fs::create_dir_all(dir)?;
    let loops = ((s.seconds * 1e6) / s.interval_us as f64).round().max(1.0) as u64;
    let ct = cyclictest::run(
        cyclictest_exe,
        s.interval_us,
        loops,
        s.priority,
        s.cpu,
        &dir.join("cyclictest.log"),
    )?;
    tick();
    let sleep = controller_run(
        bins,
        scenario_text,
        origin,
        &s,
        0,
        &dir.join("sleep"),
        &mut tick,
    )?;
    let spin = controller_run(
        bins,
        scenario_text,
        origin,
        &s,
        s.spin_us,
        &dir.join("spin"),
        &mut tick,
    )?;
    let (sleep_ns, sleep_dist) = lateness(&sleep)?;
    let (spin_ns, spin_dist) = lateness(&spin)?;
    let mut cyclictest_ns = Percentiles::of(&ct.hist);
    cyclictest_ns.max = ct.max_ns as f64;
    let misses = |r: &LoopRun| r.timing_f64("misses").unwrap_or(0.0) as u64;
    Ok(JitterReport {
        settings: s,
        sleep_over_cyclictest: Ratios::of(&sleep_ns, &cyclictest_ns),
        spin_over_cyclictest: Ratios::of(&spin_ns, &cyclictest_ns),
        misses: [misses(&sleep), misses(&spin)],
        cyclictest_command: ct.command.clone(),
        rt: sleep.summary.get("rt").cloned().unwrap_or(Value::Null),
        degraded: sleep
            .summary
            .get("degraded")
            .cloned()
            .unwrap_or(Value::Null),
        distribution: Distributions {
            sleep: sleep_dist,
            spin: spin_dist,
            cyclictest: stats::distribution(&ct.hist),
        },
        usage: sleep.usage.clone(),
        sleep_ns,
        spin_ns,
        cyclictest_ns,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trip_of_known_text() {
        assert_eq!(base64_decode("aGVsbG8=").unwrap(), b"hello");
        assert_eq!(base64_decode("aGk=").unwrap(), b"hi");
        assert!(base64_decode("a$==").is_err());
    }

    #[test]
    fn hlog_lateness_intervals_are_merged() {
        use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
        use hdrhistogram::serialization::V2Serializer;
        let mut a = stats::new_histogram();
        a.record(1000).unwrap();
        let mut b = stats::new_histogram();
        b.record(3000).unwrap();
        let mut buf = Vec::new();
        {
            let mut ser = V2Serializer::new();
            let mut w = IntervalLogWriterBuilder::new()
                .begin_log_with(&mut buf, &mut ser)
                .unwrap();
            let d = Duration::from_secs(1);
            w.write_histogram(&a, Duration::ZERO, d, Tag::new("lateness"))
                .unwrap();
            w.write_histogram(&b, d, d, Tag::new("compute")).unwrap();
            w.write_histogram(&b, d, d, Tag::new("lateness")).unwrap();
        }
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.hlog");
        std::fs::write(&p, buf).unwrap();
        let h = lateness_from_hlog(&p).unwrap();
        assert_eq!(h.len(), 2);
        assert!(h.max() >= 3000 && h.max() < 3010);
    }
}
