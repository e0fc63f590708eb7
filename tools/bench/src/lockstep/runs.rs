//! The runs of stage 4: one `fnnpid run --mode lockstep` of a given length
//! ([`Runs::one`]), the long-minus-short figures of a pair of them
//! ([`Throughput::of`]), and the one-CPU hand-over floor
//! ([`handover_floor`]).

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result};
use shared::Scenario;

use super::Throughput;
use crate::ipc::{self, Transport};
use crate::looprun::{self, Base, LoopRun};
use crate::stats::{median, ratio, Percentiles};
use crate::variant::Variant;

/// What the long and the short run of stage 4 share.
pub(super) struct Runs<'a> {
    pub(super) base: &'a Base<'a>,
    pub(super) dir: &'a Path,
    /// `fnnpid run` arguments beyond the base's (the placement).
    pub(super) more: &'a [String],
    /// Run folders' and scenario files' name tag.
    pub(super) tag: &'a str,
}

impl Runs<'_> {
    /// One `fnnpid run --mode lockstep` of `ticks` ticks.
    pub(super) fn one(&self, ticks: u64, tick: &mut dyn FnMut()) -> Result<(LoopRun, Scenario)> {
        let Runs {
            base,
            dir,
            more,
            tag,
        } = *self;
        let given = base.scenario()?;
        // The logger's buffer must hold a whole lockstep run (it never blocks the loop).
        let buffer = (ticks as usize + 1024).max(given.runtime_logger_buffer_hint());
        let variant = Variant {
            duration_s: Some(ticks as f64 * given.timing.period_s),
            runtime: vec![(
                "logger_buffer".to_string(),
                toml::Value::Integer(buffer as i64),
            )],
            ..Variant::default()
        };
        std::fs::create_dir_all(dir)?;
        let scen_path = dir.join(format!("lockstep{tag}-{ticks}.toml"));
        let text = base.apply(&variant)?;
        std::fs::write(&scen_path, &text)
            .with_context(|| format!("cannot write {}", scen_path.display()))?;
        let scen =
            Scenario::parse(&text, "lockstep variant").map_err(|e| anyhow::anyhow!("{e}"))?;
        // No plots (`--no-report`): drawing every tick is post-processing
        // that grows with the run like the loop does, and the in-process
        // figure it is compared with writes nothing at all.
        let mut extra = base.controller_args();
        extra.push("--no-report".to_string());
        extra.extend_from_slice(more);
        let run = looprun::fnnpid_run(
            base.bins,
            &looprun::RunSpec {
                scenario: &scen_path,
                mode: "lockstep",
                dir: &dir.join(format!("run{tag}-{ticks}")),
                extra: &extra,
                timeout: Duration::from_secs(300),
            },
            tick,
        )?;
        Ok((run, scen))
    }

    /// The short and then the long run: (long, short, the long run's scenario).
    pub(super) fn pair(
        &self,
        ticks: u64,
        short_ticks: u64,
        tick: &mut dyn FnMut(),
    ) -> Result<(LoopRun, LoopRun, Scenario)> {
        let (short, _) = self.one(short_ticks, tick)?;
        let (long, scen) = self.one(ticks, tick)?;
        Ok((long, short, scen))
    }
}

/// The ticks a run did (the log's rows, else the controller's count).
pub(super) fn ticks_done(run: &LoopRun) -> u64 {
    match run.files.rows {
        t if t > 0 => t,
        _ => run.files.timing.ticks,
    }
}

impl Throughput {
    /// The figures of a long and a short run against `inprocess` ticks/s.
    pub(super) fn of(long: &LoopRun, short: &LoopRun, inprocess: f64) -> Self {
        let per_s = ratio(
            ticks_done(long).saturating_sub(ticks_done(short)) as f64,
            long.wall_s - short.wall_s,
        );
        let whole = ratio(ticks_done(long) as f64, long.wall_s);
        let steady = ratio(1e9, long.files.timing.cycle_ns.p50 as f64);
        Self {
            ticks_per_s: per_s,
            whole_run_ticks_per_s: whole,
            steady_ticks_per_s: steady,
            ratio: ratio(per_s, inprocess),
            whole_run_ratio: ratio(whole, inprocess),
            steady_ratio: ratio(steady, inprocess),
        }
    }

    /// Each figure the median of the rounds' (NaN: none).
    pub(super) fn median(all: &[Throughput]) -> Self {
        let m = |f: fn(&Throughput) -> f64| median(all.iter().map(f).collect());
        Self {
            ticks_per_s: m(|t| t.ticks_per_s),
            whole_run_ticks_per_s: m(|t| t.whole_run_ticks_per_s),
            steady_ticks_per_s: m(|t| t.steady_ticks_per_s),
            ratio: m(|t| t.ratio),
            whole_run_ratio: m(|t| t.whole_run_ratio),
            steady_ratio: m(|t| t.steady_ratio),
        }
    }
}

/// The median of the values present and finite (`None`: none).
pub(super) fn median_of(values: impl IntoIterator<Item = Option<f64>>) -> Option<f64> {
    Some(median(values.into_iter().flatten().collect())).filter(|m| m.is_finite())
}

/// The sum of the values present (`None`: none).
pub(super) fn sum_of(values: impl IntoIterator<Item = Option<u64>>) -> Option<u64> {
    values
        .into_iter()
        .flatten()
        .fold(None, |a, v| Some(a.unwrap_or(0) + v))
}

/// The hand-over floor on CPU `cpu`: `pingpong` iceoryx2 peers pinned there,
/// yielding between polls; up to 100 000 round trips.
pub(super) fn handover_floor(
    base: &Base<'_>,
    cpu: usize,
    ticks: u64,
    dir: &Path,
) -> Result<Percentiles> {
    let pingpong = base.bins.get("pingpong")?;
    let samples = (ticks / 2).clamp(1_000, 100_000);
    let peer = ["--cpu".to_string(), cpu.to_string(), "--yield".to_string()];
    ipc::measure(
        &pingpong,
        Transport::Iceoryx2,
        samples,
        samples / 10,
        dir,
        &peer,
    )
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians_and_sums_skip_what_is_missing() {
        assert_eq!(median_of([Some(1.0), None, Some(3.0)]), Some(2.0));
        assert_eq!(median_of([None, Some(f64::NAN)]), None);
        assert_eq!(sum_of([Some(1), None, Some(2)]), Some(3));
        assert_eq!(sum_of([None]), None);
    }
}
