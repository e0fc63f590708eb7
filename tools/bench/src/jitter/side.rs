//! One controller condition over the rounds: its runs' ticks, misses and
//! lateness, merged from each run's `timing.hlog`.

use std::path::Path;

use anyhow::Result;
use hdrhistogram::Histogram;
use runfolder::hist::percentile_points;

use crate::looprun::LoopRun;
use crate::stats::{self, Percentiles};

/// Merges the `lateness` intervals of a controller's `timing.hlog` (none
/// when the log is missing, unreadable or has no lateness).
pub fn lateness_from_hlog(path: &Path) -> Option<Histogram<u64>> {
    tools::report::hlog::read(path, Some("lateness"))
        .ok()
        .flatten()
        .filter(|h| !h.is_empty())
}

/// One controller condition over every round: its runs, merged.
#[derive(Default)]
pub(crate) struct LoopSide {
    pub(crate) runs: Vec<LoopRun>,
}

impl LoopSide {
    pub(crate) fn ticks(&self) -> u64 {
        self.runs.iter().map(|r| r.files.timing.ticks).sum()
    }

    pub(crate) fn misses(&self) -> u64 {
        self.runs.iter().map(|r| r.files.timing.misses).sum()
    }

    /// The lateness of every run, merged from their `timing.hlog` (none
    /// when a run's log is missing).
    pub(crate) fn merged(&self) -> Option<Histogram<u64>> {
        let hists: Option<Vec<Histogram<u64>>> = self
            .runs
            .iter()
            .map(|r| lateness_from_hlog(&r.dir.join(runfolder::TIMING_HLOG_FILE)))
            .collect();
        hists.map(|hs| {
            let mut total = stats::new_histogram();
            for h in &hs {
                let _ = total.add(h);
            }
            total
        })
    }

    /// Lateness percentiles and distribution over the rounds: one round's
    /// `timing.lateness_ns` as the controller wrote it; several rounds merged
    /// from their `timing.hlog` (or, if a log is missing, the worst of the
    /// rounds per percentile, a conservative stand-in).
    pub(crate) fn lateness(&self) -> Result<(Percentiles, Vec<(f64, f64)>)> {
        // No run: no lateness (an empty merge would read as all zeros).
        anyhow::ensure!(!self.runs.is_empty(), "no run completed");
        let mut from_json = Vec::new();
        for run in &self.runs {
            let t = &run.files.timing;
            from_json.push(Percentiles::from_run(&t.lateness_ns, t.ticks));
        }
        let merged = self.merged();
        let p = match (from_json.as_slice(), &merged) {
            ([one], _) => *one,
            (_, Some(h)) => Percentiles::of(h),
            (all, None) => worst_of(all),
        };
        let dist = match &merged {
            Some(h) => percentile_points(h),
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
}

/// Per percentile, the largest of several runs' (counts summed).
fn worst_of(all: &[Percentiles]) -> Percentiles {
    let mut w = Percentiles {
        p50: f64::NAN,
        p90: f64::NAN,
        p99: f64::NAN,
        p999: f64::NAN,
        p9999: f64::NAN,
        max: f64::NAN,
        count: 0,
    };
    for p in all {
        w.count += p.count;
        w.p50 = w.p50.max(p.p50);
        w.p90 = w.p90.max(p.p90);
        w.p99 = w.p99.max(p.p99);
        w.p999 = w.p999.max(p.p999);
        w.p9999 = w.p9999.max(p.p9999);
        w.max = w.max.max(p.max);
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn worst_of_takes_each_percentile_s_largest() {
        let p = |x: f64| Percentiles {
            count: 10,
            p50: x,
            p90: x,
            p99: 10.0 - x,
            p999: x,
            p9999: x,
            max: x,
        };
        let w = worst_of(&[p(1.0), p(3.0)]);
        assert_eq!(w.count, 20);
        assert_eq!(w.p50, 3.0);
        assert_eq!(w.p99, 9.0);
        assert!(w.is_finite());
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
