//! A rate's row of stage 3: built from the loop's runs of its rounds
//! ([`row_from`]), with cyclictest's side beside it, and its verdict
//! ([`RateRow::clean`], [`max_clean_hz`]).

use std::collections::BTreeMap;

use serde::Serialize;

use super::{miss_ratio_limit, RateRow, CLEAN_MISS_RATIO, PHASES};
use crate::cyclictest;
use crate::jitter::LoopSide;
use crate::misses::MissCauses;
use crate::stats::{self, Percentiles};

/// The row of `hz` from the loop's runs of every round that completed (`seconds` in all).
pub(super) fn row_from(hz: u64, side: &LoopSide, seconds: f64, spin_us: u64) -> RateRow {
    let ticks = side.ticks();
    let misses = side.misses();
    let lateness = side.lateness().ok().map(|(p, _)| p);
    let late = |f: fn(&Percentiles) -> f64| lateness.as_ref().map_or(f64::NAN, f);
    let mut cpu_pct: BTreeMap<String, f64> = BTreeMap::new();
    for run in &side.runs {
        for (k, u) in &run.usage {
            *cpu_pct.entry(k.clone()).or_default() += 100.0 * u.cpu_s / seconds.max(1e-9);
        }
    }
    // Per phase, the worst round's p99: the controller reports percentiles
    // of each phase, not their histograms.
    let mut phases_p99_ns: BTreeMap<String, f64> = BTreeMap::new();
    for run in &side.runs {
        let p = &run.files.timing.phases;
        for (ph, v) in PHASES
            .into_iter()
            .zip([&p.wake, &p.drain, &p.compute, &p.send, &p.connect])
        {
            let v = v.p99 as f64;
            let e = phases_p99_ns.entry(ph.to_string()).or_insert(v);
            *e = e.max(v);
        }
    }
    let lost: Vec<u64> = side
        .runs
        .iter()
        .filter_map(|run| run.files.ticks_lost())
        .collect();
    let mut row = RateRow {
        lateness_p99_ns: late(|p| p.p99),
        lateness_p999_ns: late(|p| p.p999),
        lateness_max_ns: late(|p| p.max),
        cpu_pct,
        log_lost: (!lost.is_empty()).then(|| lost.iter().sum()),
        usage: side
            .runs
            .first()
            .map(|r| r.usage.clone())
            .unwrap_or_default(),
        phases_p99_ns,
        misses_by_cause: MissCauses::of(side.runs.iter().filter_map(|r| r.files.misses.as_ref())),
        rounds: side.runs.len() as u32,
        ..RateRow::unmeasured(hz, spin_us)
    };
    row.set_run(ticks, misses);
    row
}

/// Serializes each row with its verdict: `clean` is derived from the row, so
/// it is computed when written, never stored beside the figures it follows.
pub(super) fn rows_with_verdict<S: serde::Serializer>(
    rows: &[RateRow],
    s: S,
) -> Result<S::Ok, S::Error> {
    #[derive(Serialize)]
    struct Judged<'a> {
        #[serde(flatten)]
        row: &'a RateRow,
        clean: bool,
    }
    s.collect_seq(rows.iter().map(|row| Judged {
        row,
        clean: row.clean(),
    }))
}

impl RateRow {
    /// A row of `hz` with nothing measured yet: no run, no cyclictest (the
    /// limit then is [`CLEAN_MISS_RATIO`]).
    pub(super) fn unmeasured(hz: u64, spin_us: u64) -> Self {
        RateRow {
            hz,
            ticks: 0,
            misses: 0,
            miss_ratio: 1.0,
            lateness_p99_ns: f64::NAN,
            lateness_p999_ns: f64::NAN,
            lateness_max_ns: f64::NAN,
            spin_us,
            cpu_pct: BTreeMap::new(),
            log_lost: None,
            cyclictest_late: 0,
            cyclictest_loops: 0,
            cyclictest_p99_ns: f64::NAN,
            lateness_over_cyclictest_p99: None,
            cyclictest_late_share: None,
            miss_ratio_limit: CLEAN_MISS_RATIO,
            phases_p99_ns: BTreeMap::new(),
            misses_by_cause: None,
            rounds: 0,
            error: None,
            usage: BTreeMap::new(),
        }
    }

    /// Sets the loop's ticks and misses of one run (`ticks` 0: ratio 1).
    pub(super) fn set_run(&mut self, ticks: u64, misses: u64) {
        self.ticks = ticks;
        self.misses = misses;
        self.miss_ratio = if ticks == 0 {
            1.0
        } else {
            misses as f64 / ticks as f64
        };
    }

    /// Fills in the cyclictest side of the row.
    pub(super) fn set_cyclictest(&mut self, ct: &cyclictest::Outcome) {
        self.cyclictest_late = ct.late_by_period;
        self.cyclictest_loops = ct.hist.len();
        self.cyclictest_p99_ns = ct.percentiles().p99;
        self.lateness_over_cyclictest_p99 =
            stats::valid_ratio(self.lateness_p99_ns, self.cyclictest_p99_ns);
        let share = ct.late_share();
        self.cyclictest_late_share = share.is_finite().then_some(share);
        self.miss_ratio_limit = miss_ratio_limit(share);
    }

    /// The run completed and its miss ratio is within the limit.
    pub fn clean(&self) -> bool {
        self.error.is_none()
            && self.ticks > 0
            && self.miss_ratio.is_finite()
            && self.miss_ratio <= self.miss_ratio_limit
    }
}

/// Highest rate of a sweep at which it and every lower rate are clean (0: none).
pub fn max_clean_hz(rows: &[RateRow]) -> f64 {
    let mut by_rate: Vec<&RateRow> = rows.iter().collect();
    by_rate.sort_by_key(|r| r.hz);
    by_rate
        .iter()
        .take_while(|r| r.clean())
        .map(|r| r.hz as f64)
        .fold(0.0, f64::max)
}
