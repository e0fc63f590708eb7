//! Stage 3, highest clean rate: `fnnpid run --mode realtime` (plant,
//! controller and logger, the CPU latency request held) at each rate of a
//! sweep, beside cyclictest (default: the request held too) at the same
//! interval, CPU and priority for the same time. Each rate's time is split
//! over interleaved rounds, as the lateness stage's is: a round visits every
//! rate (in reverse order every other round), the loop and cyclictest of a
//! rate side by side (cyclictest first every other round), and a row pools
//! its rounds, so a drift of the shared machine falls on both sides of each
//! rate and on every rate. A run lasts `--rate-secs / --rounds`, or the
//! scenario's motion start plus one period of the slowest rate when that is
//! longer ([`run_s`]): a shorter run would not validate.
//!
//! A rate is clean when its run completed and its miss ratio is at most
//! `max(1e-3, 2 × cyclictest's late-slot share)`: the machine's own floor at
//! that rate, doubled, or 1e-3, whichever is larger. The late-slot share
//! ([`cyclictest::Outcome::late_share`]) is the share of release slots that
//! cyclictest's wake-ups later than one period covered, `⌊L / interval⌋` for a
//! wake-up `L` late: like the loop's miss ratio, which counts every release a
//! stall skips, where cyclictest records one late wake-up for the stall. The highest clean rate is the highest rate at which it and every
//! lower rate of the sweep are clean.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Result;
use serde::{Deserialize, Serialize};

use super::cyclictest;
use super::jitter::LoopSide;
use super::looprun::{self, Base};
use super::misses::MissCauses;
use super::procs::ProcUsage;
use super::variant::Variant;

mod row;

pub use row::max_clean_hz;
use row::{row_from, rows_with_verdict};

/// Largest miss ratio of a "clean" rate, whatever cyclictest gives.
pub const CLEAN_MISS_RATIO: f64 = 1e-3;

/// A rate's miss ratio may be this many times cyclictest's late-slot share.
pub const CLEAN_CYCLICTEST_FACTOR: f64 = 2.0;

/// The largest clean miss ratio at a rate where cyclictest's wake-ups later
/// than one period covered `late_share` of its release slots (NaN, no
/// cyclictest figure: [`CLEAN_MISS_RATIO`]).
pub fn miss_ratio_limit(late_share: f64) -> f64 {
    let ct = CLEAN_CYCLICTEST_FACTOR * late_share;
    if ct.is_finite() {
        CLEAN_MISS_RATIO.max(ct)
    } else {
        CLEAN_MISS_RATIO
    }
}

/// The phases of a tick reported under `timing.phases`, in order, and the
/// ports' connection update before the release (`connect`): the bench's one
/// list of them (its rate rows and bench.md's columns). They are the fields
/// of the controller's `clock::Phases`, which lives in the controller's binary
/// and cannot be linked; `tests/bench_quick.rs` checks them against a run.
pub const PHASES: [&str; 5] = ["wake", "drain", "compute", "send", "connect"];

/// One rate of the sweep; bench.json adds its verdict, `clean`
/// ([`RateRow::clean`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RateRow {
    /// Control rate (Hz).
    pub hz: u64,
    /// Release slots of the run.
    pub ticks: u64,
    /// Deadline misses.
    pub misses: u64,
    /// `misses / ticks`.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub miss_ratio: f64,
    /// Controller release lateness p99 (ns).
    #[serde(deserialize_with = "crate::nan::f64")]
    pub lateness_p99_ns: f64,
    /// Controller release lateness p99.9 (ns).
    #[serde(deserialize_with = "crate::nan::f64")]
    pub lateness_p999_ns: f64,
    /// Controller release lateness max (ns).
    #[serde(deserialize_with = "crate::nan::f64")]
    pub lateness_max_ns: f64,
    /// Bounded spin used (µs).
    pub spin_us: u64,
    /// CPU use of each process, % of one core over the run.
    #[serde(deserialize_with = "crate::nan::map")]
    pub cpu_pct: BTreeMap<String, f64>,
    /// Samples the logger lost (`log.ticks_lost`), if reported.
    pub log_lost: Option<u64>,
    /// cyclictest wake-ups later than one period at this interval.
    pub cyclictest_late: u64,
    /// cyclictest wake-ups.
    pub cyclictest_loops: u64,
    /// cyclictest wake-up latency p99 at this interval, same CPU and priority (ns).
    #[serde(deserialize_with = "crate::nan::f64")]
    pub cyclictest_p99_ns: f64,
    /// `lateness_p99_ns / cyclictest_p99_ns` (null when invalid).
    pub lateness_over_cyclictest_p99: Option<f64>,
    /// cyclictest's late-slot share: the release slots its wake-ups later
    /// than one period covered (`⌊L / interval⌋` each) over the slots of its
    /// run ([`cyclictest::Outcome::late_share`]; null without wake-ups).
    pub cyclictest_late_share: Option<f64>,
    /// Largest clean miss ratio at this rate ([`miss_ratio_limit`]).
    #[serde(deserialize_with = "crate::nan::f64")]
    pub miss_ratio_limit: f64,
    /// The late ticks of the row's runs by cause (none: no run wrote
    /// `misses.csv`).
    pub misses_by_cause: Option<MissCauses>,
    /// p99 of each phase of the tick (`timing.phases.<phase>.p99`, ns), when
    /// the controller reports them.
    #[serde(deserialize_with = "crate::nan::map")]
    pub phases_p99_ns: BTreeMap<String, f64>,
    /// The loop's runs the row pools: the rounds whose run completed.
    pub rounds: u32,
    /// Why a round's run failed, if one did (the row then counts as not
    /// clean; its figures are the other rounds').
    pub error: Option<String>,
    /// Peak memory and shared memory of each process.
    #[serde(skip)]
    pub usage: BTreeMap<String, ProcUsage>,
}

/// What stage 3 measured.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RateReport {
    /// One row per rate, each with its verdict `clean`.
    #[serde(serialize_with = "rows_with_verdict")]
    pub rows: Vec<RateRow>,
    /// Highest rate at which it and every lower rate are clean (0: none).
    #[serde(deserialize_with = "crate::nan::f64")]
    pub max_clean_hz: f64,
    /// Per round, the highest rate at which it and every lower rate are
    /// clean in that round alone (its run against its cyclictest): the
    /// spread the gate holds `max_clean_hz` against.
    #[serde(default)]
    pub round_max_clean_hz: Vec<f64>,
    /// Seconds per rate (the loop's, and cyclictest's), summed over the
    /// rounds, as asked (`--rate-secs`).
    #[serde(deserialize_with = "crate::nan::f64")]
    pub seconds: f64,
    /// Seconds of each run, the loop's and cyclictest's ([`run_s`]; null in
    /// a bench.json from before it was recorded).
    #[serde(default = "crate::nan::missing", deserialize_with = "crate::nan::f64")]
    pub run_s: f64,
    /// Interleaved rounds each rate's seconds are split over.
    pub rounds: u32,
}

/// Seconds of each run of the sweep: `seconds / rounds`, but never shorter
/// than the scenario's motion start plus one period of the sweep's slowest
/// rate ([`crate::variant::min_run_s`]), so that a run of any rate covers it.
pub fn run_s(scenario: &shared::Scenario, s: &RateSettings) -> f64 {
    let slowest = s.rates.iter().copied().min().unwrap_or(1).max(1);
    let per_round = s.seconds / f64::from(s.rounds.max(1));
    per_round.max(crate::variant::min_run_s(scenario, 1.0 / slowest as f64))
}

/// Settings of the sweep.
#[derive(Debug, Clone)]
pub struct RateSettings {
    /// Rates (Hz).
    pub rates: Vec<u64>,
    /// Seconds per rate, summed over the rounds.
    pub seconds: f64,
    /// Interleaved rounds (at least 1).
    pub rounds: u32,
    /// SCHED_FIFO priority.
    pub priority: u8,
    /// Controller CPU.
    pub cpu: usize,
    /// Bounded spin (µs) at 1 kHz; at higher rates at most a quarter period.
    pub spin_us: u64,
}

/// The wake-up interval (µs) of `hz`, and the spin of the sweep's
/// `spin_us` at it (at most a quarter period).
fn interval_and_spin(hz: u64, spin_us: u64) -> (u64, u64) {
    let interval_us = (1e6 / hz as f64).round().max(1.0) as u64;
    (interval_us, spin_us.min(interval_us / 4))
}

/// One rate's runs over the rounds.
#[derive(Default)]
struct RateRuns {
    /// The loop's runs that completed.
    side: LoopSide,
    /// cyclictest's wake-ups, merged.
    ct: Option<cyclictest::Outcome>,
    /// The first failed round's error.
    error: Option<String>,
}

/// The visits of round `r` (index into the rates, and whether cyclictest
/// runs before the loop): every rate, ascending in even rounds and
/// descending in odd ones, cyclictest first in odd ones.
fn round_order(rates: usize, r: u32) -> Vec<(usize, bool)> {
    let odd = r % 2 == 1;
    let mut v: Vec<(usize, bool)> = (0..rates).map(|i| (i, odd)).collect();
    if odd {
        v.reverse();
    }
    v
}

/// Runs stage 3; a round that fails is recorded with its error, not fatal.
pub fn run(
    base: &Base<'_>,
    cyclictest_exe: &Path,
    s: &RateSettings,
    dir: &Path,
    mut tick: impl FnMut(),
) -> Result<RateReport> {
    std::fs::create_dir_all(dir)?;
    let controller_args = base.controller_args();
    let rounds = s.rounds.max(1);
    let seconds = run_s(&base.scenario()?, s);
    let mut runs: Vec<RateRuns> = s.rates.iter().map(|_| RateRuns::default()).collect();
    let mut round_max_clean_hz = Vec::new();
    for r in 0..rounds {
        let rd = dir.join(format!("round{}", r + 1));
        std::fs::create_dir_all(&rd)?;
        // This round's own verdict of each rate: its run against its cyclictest.
        let mut alone: Vec<RateRow> = Vec::new();
        for (i, ct_first) in round_order(s.rates.len(), r) {
            let hz = s.rates[i];
            let at = &mut runs[i];
            let (interval_us, spin_us) = interval_and_spin(hz, s.spin_us);
            let mut own = RateRow::unmeasured(hz, spin_us);
            let loops = ((seconds * 1e6) / interval_us as f64).round().max(1.0) as u64;
            let cyclictest = || -> Result<cyclictest::Outcome> {
                super::procs::check_interrupt()?;
                cyclictest::run(
                    cyclictest_exe,
                    interval_us,
                    loops,
                    s.priority,
                    s.cpu,
                    false,
                    &rd.join(format!("cyclictest-{hz}hz.log")),
                )
            };
            let floor = |own: &mut RateRow, pooled: &mut Option<cyclictest::Outcome>| {
                let ct = cyclictest()?;
                own.miss_ratio_limit = miss_ratio_limit(ct.late_share());
                cyclictest::Outcome::merge_into(pooled, ct);
                anyhow::Ok(())
            };
            if ct_first {
                floor(&mut own, &mut at.ct)?;
            }
            super::procs::check_interrupt()?;
            let variant =
                Variant::timing_run(1.0 / hz as f64, seconds, s.priority, s.cpu, spin_us, true);
            let scen = rd.join(format!("{hz}hz.toml"));
            let timeout = looprun::run_timeout(seconds);
            let result = base.write(&variant, &scen).and_then(|()| {
                let run = looprun::RunSpec {
                    scenario: &scen,
                    mode: "realtime",
                    dir: &rd.join(format!("{hz}hz")),
                    extra: &controller_args,
                    timeout,
                };
                looprun::fnnpid_run(base.bins, &run, &mut tick)
            });
            match result {
                Ok(run) => {
                    own.set_run(run.files.timing.ticks, run.files.timing.misses);
                    at.side.runs.push(run);
                }
                Err(e) => {
                    super::procs::check_interrupt()?;
                    let e = format!("round {}: {e:#}", r + 1);
                    at.error.get_or_insert_with(|| e.clone());
                    own.error = Some(e);
                }
            }
            if !ct_first {
                floor(&mut own, &mut at.ct)?;
            }
            alone.push(own);
            tick();
        }
        round_max_clean_hz.push(max_clean_hz(&alone));
    }
    let rows: Vec<RateRow> = s
        .rates
        .iter()
        .zip(&runs)
        .map(|(&hz, at)| {
            let (_, spin_us) = interval_and_spin(hz, s.spin_us);
            let mut row = row_from(hz, &at.side, seconds * f64::from(rounds), spin_us);
            row.error.clone_from(&at.error);
            if let Some(ct) = &at.ct {
                row.set_cyclictest(ct);
            }
            row
        })
        .collect();
    Ok(RateReport {
        max_clean_hz: max_clean_hz(&rows),
        round_max_clean_hz,
        rows,
        seconds: s.seconds,
        run_s: seconds,
        rounds,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(hz: u64, ticks: u64, misses: u64) -> RateRow {
        let mut r = RateRow::unmeasured(hz, 0);
        r.ticks = ticks;
        r.misses = misses;
        r.miss_ratio = misses as f64 / ticks.max(1) as f64;
        r
    }

    #[test]
    fn highest_clean_rate_needs_every_lower_rate_clean() {
        let mut rows = vec![
            row(1000, 10_000, 0),
            row(2000, 20_000, 5),
            row(5000, 50_000, 100),
            row(10_000, 100_000, 0),
        ];
        // 5 kHz (2e-3) is dirty, so 10 kHz does not count though it is clean.
        assert_eq!(max_clean_hz(&rows), 2000.0);
        rows[1].error = Some("x".into());
        assert_eq!(max_clean_hz(&rows), 1000.0);
        rows[0].misses = 11;
        rows[0].miss_ratio = 1.1e-3;
        assert_eq!(max_clean_hz(&rows), 0.0);
        assert_eq!(max_clean_hz(&[]), 0.0);
        // Order of the sweep does not matter.
        let rows = vec![row(2000, 20_000, 0), row(1000, 10_000, 0)];
        assert_eq!(max_clean_hz(&rows), 2000.0);
    }

    #[test]
    fn a_run_covers_the_motion_start_however_many_rounds() {
        let text = include_str!("../../../scenarios/paper.toml");
        let paper = shared::Scenario::parse(text, "paper.toml").unwrap();
        let mut s = RateSettings {
            rates: vec![2000, 1000, 5000],
            seconds: 1.0,
            rounds: 2,
            priority: 80,
            cpu: 0,
            spin_us: 0,
        };
        // The paper's motion starts at 1 s; the slowest rate's period is 1 ms.
        assert!((run_s(&paper, &s) - 1.001).abs() < 1e-12);
        s.seconds = 10.0;
        assert_eq!(run_s(&paper, &s), 5.0);
    }

    #[test]
    fn rounds_visit_every_rate_reversing_the_order_and_the_pair() {
        assert_eq!(round_order(3, 0), vec![(0, false), (1, false), (2, false)]);
        assert_eq!(round_order(3, 1), vec![(2, true), (1, true), (0, true)]);
        assert_eq!(round_order(3, 2), round_order(3, 0));
        assert!(round_order(0, 1).is_empty());
    }

    #[test]
    fn a_row_without_runs_has_no_figures_and_is_not_clean() {
        let r = row_from(1000, &LoopSide::default(), 10.0, 0);
        assert_eq!((r.ticks, r.misses, r.rounds), (0, 0, 0));
        assert!(r.lateness_p99_ns.is_nan());
        assert_eq!(r.log_lost, None);
        assert!(!r.clean());
    }

    #[test]
    fn bench_json_carries_each_rows_verdict() {
        let report = RateReport {
            rows: vec![row(1000, 10_000, 0), row(2000, 20_000, 100)],
            max_clean_hz: 1000.0,
            round_max_clean_hz: vec![1000.0],
            seconds: 1.0,
            run_s: 1.0,
            rounds: 1,
        };
        let v = serde_json::to_value(&report).unwrap();
        assert_eq!(v["rows"][0]["clean"], serde_json::json!(true));
        assert_eq!(v["rows"][1]["clean"], serde_json::json!(false));
        assert_eq!(v["rows"][1]["misses"], serde_json::json!(100));
    }

    #[test]
    fn the_limit_follows_cyclictest_above_1e3() {
        assert_eq!(miss_ratio_limit(0.0), 1e-3);
        assert_eq!(miss_ratio_limit(1e-4), 1e-3);
        assert_eq!(miss_ratio_limit(2.3e-3), 4.6e-3);
        assert_eq!(miss_ratio_limit(f64::NAN), 1e-3);
    }

    #[test]
    fn cyclictest_side_sets_ratio_share_and_verdict() {
        let text = "000000 000000\n000050 000990\n002000 000010\n\
                    # Max Latencies: 02000\n# Histogram Overflows: 00000\n";
        let ct = cyclictest::parse(text, 1000).unwrap();
        // cyclictest: 1 % of wake-ups 2 ms late at 1 ms, i.e. 20 of 1010
        // release slots, so up to twice that share of misses is clean.
        let mut r = row(1000, 10_000, 150);
        r.lateness_p99_ns = 100_000.0;
        assert!(!r.clean());
        r.set_cyclictest(&ct);
        assert_eq!(r.cyclictest_loops, 1000);
        assert_eq!(r.cyclictest_late, 10);
        let share = 20.0 / 1010.0;
        assert!((r.cyclictest_late_share.unwrap() - share).abs() < 1e-12);
        assert!((r.miss_ratio_limit - 2.0 * share).abs() < 1e-12);
        assert!(r.clean());
        // 1 µs buckets, read back at HdrHistogram's 3 significant digits.
        assert!((r.cyclictest_p99_ns - 50_000.0).abs() < 50.0);
        let q = r.lateness_over_cyclictest_p99.unwrap();
        assert!((q - 2.0).abs() < 2e-3, "{q}");
        // A failed run has no ratio and is never clean.
        let mut f = RateRow::unmeasured(1000, 0);
        f.error = Some("boom".into());
        f.set_cyclictest(&ct);
        assert_eq!(f.lateness_over_cyclictest_p99, None);
        assert!(!f.clean());
    }
}
