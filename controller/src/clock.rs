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

use controller::misses::{MissLog, MISS_CAPACITY};
use hdrhistogram::Histogram;
use runfolder::{Percentiles, Phases, Timing};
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

/// The percentiles of `h` as `timing.json` holds them (all 0 when empty).
pub fn percentiles(h: &Histogram<u64>) -> Percentiles {
    if h.is_empty() {
        return Percentiles::default();
    }
    Percentiles {
        p50: h.value_at_quantile(0.5),
        p90: h.value_at_quantile(0.9),
        p99: h.value_at_quantile(0.99),
        p999: h.value_at_quantile(0.999),
        p9999: h.value_at_quantile(0.9999),
        max: h.max(),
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
    /// The late ticks (`misses.csv`), recording ticks later than the deadline
    /// until [`Stats::with_miss_threshold`] says otherwise.
    pub late: MissLog,
    /// Lockstep only: state stamp to the state received by the loop (ns):
    /// the state's one-way trip (docs/BENCHMARKS.md).
    pub state_one_way: Histogram<u64>,
    /// Lockstep only: command k published to state k+1 stamped (ns): the
    /// command's one-way trip plus the plant's step.
    pub command_to_state: Histogram<u64>,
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
            late: MissLog::new(MISS_CAPACITY, u64::MAX),
            state_one_way: ns_histogram(),
            command_to_state: ns_histogram(),
        }
    }

    /// The same, recording in [`Stats::late`] every tick whose command is
    /// more than `threshold_ns` after its release.
    pub fn with_miss_threshold(mut self, threshold_ns: u64) -> Self {
        self.late.threshold_ns = threshold_ns;
        self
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
    pub fn summary(&self) -> Timing {
        Timing {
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
            lateness_ns: percentiles(&self.hist.lateness),
            compute_ns: percentiles(&self.hist.compute),
            cycle_ns: percentiles(&self.hist.cycle),
            state_age_ns: percentiles(&self.hist.state_age),
            loop_rtt_ns: (!self.loop_rtt.is_empty()).then(|| percentiles(&self.loop_rtt)),
            state_one_way_ns: (!self.state_one_way.is_empty())
                .then(|| percentiles(&self.state_one_way)),
            command_to_state_ns: (!self.command_to_state.is_empty())
                .then(|| percentiles(&self.command_to_state)),
            phases: Phases {
                wake: percentiles(&self.hist.lateness),
                drain: percentiles(&self.drain),
                compute: percentiles(&self.hist.compute),
                send: percentiles(&self.send),
                connect: percentiles(&self.connect),
            },
        }
    }
}

impl Default for Stats {
    fn default() -> Self {
        Self::new()
    }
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
