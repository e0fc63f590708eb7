//! Time keeping of the control loop: absolute release times on
//! `CLOCK_MONOTONIC`, skip-forward on overrun, and the per-tick timing
//! measurements (HdrHistograms and the interval log).
//!
//! * [`Schedule`] is pure arithmetic (release `k` = `start + k·period`), so the
//!   skip-forward rule is unit-tested without a clock.
//! * [`Metronome`] sleeps until each release with
//!   `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`, optionally spinning the
//!   last `spin_ns` before it.
//! * [`Stats`] holds pre-sized histograms (recording never allocates) and the
//!   counters of `timing.json`; the interval log (`timing.hlog`) is
//!   [`crate::hlog`].

use std::path::Path;

use hdrhistogram::Histogram;
use serde::Serialize;
use shared::delay::DelayLog;

pub use crate::hlog::IntervalLog;

/// Largest value a histogram tracks (ns); larger values are saturated to it.
pub const HIST_MAX_NS: u64 = 10_000_000_000;

pub use shared::clock::{now_ns, sleep_until};

/// Release times `start + k·period` and the skip-forward rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schedule {
    /// Release 0 (ns, CLOCK_MONOTONIC).
    pub start_ns: u64,
    /// Period (ns, > 0).
    pub period_ns: u64,
}

impl Schedule {
    /// Planned release of tick `k`.
    pub fn release(&self, k: u64) -> u64 {
        self.start_ns + k * self.period_ns
    }

    /// The tick to run after tick `done` finished at `now_ns`: `done + 1`, or,
    /// if that release has already passed by a whole period or more (an
    /// overrun), the first tick whose release is still ahead of `now` minus
    /// one period — never a burst of catch-up ticks. Returns the next tick and
    /// how many releases were skipped.
    pub fn next_after(&self, done: u64, now_ns: u64) -> (u64, u64) {
        let next = done + 1;
        let planned = self.release(next);
        if now_ns < planned + self.period_ns {
            return (next, 0);
        }
        // The latest release at or before `now`.
        let latest = (now_ns - self.start_ns) / self.period_ns;
        (latest, latest - next)
    }
}

/// Wakes the loop at each release of a [`Schedule`].
#[derive(Debug)]
pub struct Metronome {
    /// The release times.
    pub schedule: Schedule,
    /// Spin this long before the release instead of sleeping through it.
    pub spin_ns: u64,
}

impl Metronome {
    /// Waits for release `k`; returns the wake-up time (ns). With a
    /// `lead_ns`, wakes that long before the release first and runs `prepare`
    /// (the ports' connection update), then waits on to the release.
    pub fn wait(&self, k: u64, lead_ns: u64, prepare: impl FnOnce()) -> u64 {
        let planned = self.schedule.release(k);
        if lead_ns > self.spin_ns {
            sleep_until(planned.saturating_sub(lead_ns));
            prepare();
        } else if lead_ns > 0 {
            sleep_until(planned.saturating_sub(self.spin_ns));
            prepare();
        }
        if self.spin_ns == 0 {
            sleep_until(planned);
            return now_ns();
        }
        sleep_until(planned.saturating_sub(self.spin_ns));
        loop {
            let now = now_ns();
            if now >= planned {
                return now;
            }
            std::hint::spin_loop();
        }
    }
}

/// The four measured quantities, one histogram each (ns).
pub struct HistSet {
    /// Actual release minus planned release.
    pub lateness: Histogram<u64>,
    /// Control step compute time.
    pub compute: Histogram<u64>,
    /// Release to release.
    pub cycle: Histogram<u64>,
    /// State sample stamp to command publish.
    pub state_age: Histogram<u64>,
}

impl HistSet {
    /// Pre-sized histograms (1 ns to [`HIST_MAX_NS`], 3 significant digits).
    pub fn new() -> Self {
        let h = ns_histogram;
        Self {
            lateness: h(),
            compute: h(),
            cycle: h(),
            state_age: h(),
        }
    }

    /// Records one tick; never allocates (values beyond the range saturate).
    pub fn record(&mut self, s: &TickTiming) {
        self.lateness.saturating_record(s.lateness_ns.max(0) as u64);
        if let Some(c) = s.cycle_ns {
            self.cycle.saturating_record(c);
        }
        // Compute time and state age describe control steps on a fresh state;
        // a stale tick (held or safe command) has neither.
        if s.fresh {
            self.compute.saturating_record(s.compute_ns);
            self.state_age.saturating_record(s.state_age_ns);
        }
    }

    pub(crate) fn reset(&mut self) {
        self.lateness.reset();
        self.compute.reset();
        self.cycle.reset();
        self.state_age.reset();
    }

    pub(crate) fn tagged(&self) -> [(&'static str, &Histogram<u64>); 4] {
        [
            ("lateness", &self.lateness),
            ("compute", &self.compute),
            ("cycle", &self.cycle),
            ("state_age", &self.state_age),
        ]
    }
}

impl Default for HistSet {
    fn default() -> Self {
        Self::new()
    }
}

/// What one tick measured.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TickTiming {
    /// Release lateness (ns).
    pub lateness_ns: i64,
    /// Compute time (ns).
    pub compute_ns: u64,
    /// Release to release (ns); none on the first tick.
    pub cycle_ns: Option<u64>,
    /// State stamp to command publish (ns).
    pub state_age_ns: u64,
    /// The tick ran the control law on a new valid state.
    pub fresh: bool,
}

/// Percentiles of one histogram, as in `timing.json`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// 99.99th percentile.
    pub p9999: u64,
    /// Largest value.
    pub max: u64,
}

impl Percentiles {
    /// Reads the percentiles of `h`.
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        Self {
            p50: h.value_at_quantile(0.5),
            p90: h.value_at_quantile(0.9),
            p99: h.value_at_quantile(0.99),
            p999: h.value_at_quantile(0.999),
            p9999: h.value_at_quantile(0.9999),
            max: h.max(),
        }
    }
}

fn ns_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, HIST_MAX_NS, 3)
        .expect("constant histogram bounds satisfy hdrhistogram's rules")
}

/// Counters and histograms of a whole run.
pub struct Stats {
    /// Whole-run histograms.
    pub hist: HistSet,
    /// Release slots elapsed (executed plus skipped).
    pub ticks: u64,
    /// Ticks whose command was late, plus the releases this loop skipped
    /// for being late (not the device ticks a triggered run jumped over).
    pub misses: u64,
    /// Releases skipped: forward after overruns or at start-up (realtime),
    /// device cycles jumped over or windows closed while off the CPU
    /// (triggered).
    pub skipped: u64,
    /// Current run of consecutive misses.
    pub consecutive_misses: u32,
    /// Longest run of consecutive misses.
    pub max_consecutive_misses: u32,
    /// Ticks without a new valid state.
    pub stale: u64,
    /// Samples rejected by validation.
    pub rejected: u64,
    /// Ticks that commanded the safe output.
    pub safe: u64,
    /// Wall time of the loop, first release to last publish (ns).
    pub elapsed_ns: u64,
    /// Lockstep only: command k published to state k+1 received (ns), i.e. the
    /// loop's real round trip through the plant. Empty in other modes.
    pub loop_rtt: Histogram<u64>,
    /// Phase of a tick: wake-up to the input decided, ns (see
    /// [`Phases::drain`]; 0 for every lockstep tick).
    pub drain: Histogram<u64>,
    /// Phase of a tick: command publish to telemetry published, ns.
    pub send: Histogram<u64>,
    /// The ports' connection updates, ns (see [`Phases::connect`]; empty in
    /// lockstep).
    pub connect: Histogram<u64>,
    /// The loop delay the law measured, per step (`timing.json` `delay`).
    pub delay: DelayLog,
}

impl Stats {
    /// Empty statistics with pre-sized histograms.
    pub fn new() -> Self {
        Self {
            hist: HistSet::new(),
            ticks: 0,
            misses: 0,
            skipped: 0,
            consecutive_misses: 0,
            max_consecutive_misses: 0,
            stale: 0,
            rejected: 0,
            safe: 0,
            elapsed_ns: 0,
            loop_rtt: ns_histogram(),
            drain: ns_histogram(),
            send: ns_histogram(),
            connect: ns_histogram(),
            delay: DelayLog::new(1),
        }
    }

    /// The same, for a run whose declared loop delay is `periods`
    /// (`controller.delay.declared_periods`).
    pub fn with_declared_delay(mut self, periods: u32) -> Self {
        self.delay = DelayLog::new(periods);
        self
    }

    /// Counts `n` missed release slots (skipped or late).
    pub fn miss(&mut self, n: u64) {
        self.misses += n;
        self.consecutive_misses = self
            .consecutive_misses
            .saturating_add(n.min(u64::from(u32::MAX)) as u32);
        self.max_consecutive_misses = self.max_consecutive_misses.max(self.consecutive_misses);
    }

    /// A slot met its deadline.
    pub fn hit(&mut self) {
        self.consecutive_misses = 0;
    }

    /// The `timing` object of `timing.json` / `summary.json`.
    pub fn summary(&self) -> TimingSummary {
        TimingSummary {
            ticks: self.ticks,
            misses: self.misses,
            miss_ratio: if self.ticks == 0 {
                0.0
            } else {
                self.misses as f64 / self.ticks as f64
            },
            max_consecutive_misses: self.max_consecutive_misses,
            skipped: self.skipped,
            stale: self.stale,
            rejected: self.rejected,
            safe: self.safe,
            elapsed_s: self.elapsed_ns as f64 * 1e-9,
            ticks_per_s: if self.elapsed_ns == 0 {
                0.0
            } else {
                self.ticks as f64 / (self.elapsed_ns as f64 * 1e-9)
            },
            lateness_ns: Percentiles::of(&self.hist.lateness),
            compute_ns: Percentiles::of(&self.hist.compute),
            cycle_ns: Percentiles::of(&self.hist.cycle),
            state_age_ns: Percentiles::of(&self.hist.state_age),
            loop_rtt_ns: (!self.loop_rtt.is_empty()).then(|| Percentiles::of(&self.loop_rtt)),
            phases: Phases {
                wake: Percentiles::of(&self.hist.lateness),
                drain: Percentiles::of(&self.drain),
                compute: Percentiles::of(&self.hist.compute),
                send: Percentiles::of(&self.send),
                connect: Percentiles::of(&self.connect),
            },
        }
    }
}

impl Default for Stats {
    fn default() -> Self {
        Self::new()
    }
}

/// The `timing` object written at the end of a run.
#[derive(Debug, Clone, Serialize)]
pub struct TimingSummary {
    /// Release slots of the run.
    pub ticks: u64,
    /// Deadline misses (late commands plus skipped releases).
    pub misses: u64,
    /// `misses / ticks`.
    pub miss_ratio: f64,
    /// Longest run of consecutive misses.
    pub max_consecutive_misses: u32,
    /// Releases skipped (overruns, start-up, device jumps); see [`Stats::skipped`].
    pub skipped: u64,
    /// Ticks without a new valid state.
    pub stale: u64,
    /// Rejected samples.
    pub rejected: u64,
    /// Ticks that commanded the safe output.
    pub safe: u64,
    /// Wall time of the loop (s).
    pub elapsed_s: f64,
    /// Loop rate (ticks per wall-clock second): the lockstep speed.
    pub ticks_per_s: f64,
    /// Release lateness.
    pub lateness_ns: Percentiles,
    /// Compute time.
    pub compute_ns: Percentiles,
    /// Cycle time.
    pub cycle_ns: Percentiles,
    /// State age at command publish.
    pub state_age_ns: Percentiles,
    /// Lockstep round trip: command published → plant step → next state
    /// received (absent outside lockstep).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub loop_rtt_ns: Option<Percentiles>,
    /// One tick split into its phases, to find where a late command comes
    /// from.
    pub phases: Phases,
}

/// The phases of a tick (ns): wake-up lateness, drain, compute, send; and the
/// ports' connection updates between ticks.
#[derive(Debug, Clone, Serialize)]
pub struct Phases {
    /// Wake-up minus planned release: the same histogram as `lateness_ns`,
    /// repeated so that the phases read as one list.
    pub wake: Percentiles,
    /// Wake-up to the input decided. Realtime: draining the state
    /// subscription and checking the newest sample; triggered: checking the
    /// state the loop woke on. Lockstep: 0, since the loop wakes on the
    /// state itself (the wait drains and checks; it is part of the round
    /// trip, `loop_rtt_ns`).
    pub drain: Percentiles,
    /// The control law's step (fresh ticks): the same histogram as
    /// `compute_ns`.
    pub compute: Percentiles,
    /// Command publish to telemetry published.
    pub send: Percentiles,
    /// Realtime and triggered: every update of the ports' connections, both
    /// the one right after each tick's sends and, when `connection_lead_ns`
    /// is not 0, the one at the lead wake-up before a release (two samples
    /// per tick then). Empty (all 0) in lockstep, which updates none.
    pub connect: Percentiles,
}

/// Writes `timing.json`-style JSON to `path`.
pub fn write_json(path: &Path, value: &impl Serialize) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(std::io::Error::other)?;
    std::fs::write(path, text + "\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: Schedule = Schedule {
        start_ns: 1_000,
        period_ns: 100,
    };

    #[test]
    fn releases_are_absolute() {
        assert_eq!(S.release(0), 1_000);
        assert_eq!(S.release(7), 1_700);
    }

    #[test]
    fn on_time_goes_to_the_next_tick() {
        // tick 3 done at 1350: next release 1400 is ahead
        assert_eq!(S.next_after(3, 1_350), (4, 0));
        // done after release 4 but within its period: run 4 late, no skip
        assert_eq!(S.next_after(3, 1_450), (4, 0));
    }

    #[test]
    fn overrun_skips_forward_and_counts() {
        // tick 3 done at 1_720: releases 4, 5, 6 are a period or more in the
        // past; run 7 (release 1700, the latest passed) and count 3 skipped
        assert_eq!(S.next_after(3, 1_720), (7, 3));
        // exactly one period late: 4 is skipped, 5 runs
        assert_eq!(S.next_after(3, 1_500), (5, 1));
    }

    #[test]
    fn misses_track_the_longest_run() {
        let mut s = Stats::new();
        s.miss(1);
        s.miss(2);
        s.hit();
        s.miss(1);
        assert_eq!(s.misses, 4);
        assert_eq!(s.max_consecutive_misses, 3);
        assert_eq!(s.consecutive_misses, 1);
    }

    #[test]
    fn recording_saturates_instead_of_growing() {
        let mut h = HistSet::new();
        let len = h.lateness.distinct_values();
        h.record(&TickTiming {
            lateness_ns: i64::MAX,
            compute_ns: u64::MAX,
            cycle_ns: Some(5),
            state_age_ns: 7,
            fresh: true,
        });
        assert_eq!(h.lateness.distinct_values(), len);
        assert_eq!(h.lateness.len(), 1);
        assert!(h.lateness.max() >= HIST_MAX_NS / 2);
    }
}
