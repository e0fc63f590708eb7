//! The rolling pieces of the view model: a time window of samples, lateness
//! statistics per second of run time, and a tick-rate estimate from stamps.
//! Pure data; no clock is read here (time comes in the samples).
//!
//! A second's lateness percentiles are HdrHistogram's, from a histogram made
//! and filled as the controller's `lateness` one (`controller::clock`: 1 ns
//! to [`HIST_MAX_NS`], [`HIST_SIGFIG`] significant digits, negative values
//! as 0, larger ones saturated), so the monitor's p99 is the estimator's
//! that `timing.json` reports.

use std::collections::VecDeque;

use hdrhistogram::Histogram;

/// Most samples one [`Window`] keeps, whatever its span (10 kHz for 5 s).
pub const WINDOW_CAP: usize = 50_000;
/// Seconds of lateness statistics kept.
pub const SECONDS_KEPT: usize = 10;
/// Largest lateness a second's histogram holds (ns; larger values count as
/// this): the controller's `controller::clock::HIST_MAX_NS`.
pub const HIST_MAX_NS: u64 = 10_000_000_000;
/// Significant digits of a second's histogram: the controller's.
pub const HIST_SIGFIG: u8 = 3;

/// Samples `(t, value)` over the last `span_s` seconds of `t`.
#[derive(Debug, Clone)]
pub struct Window {
    span_s: f64,
    points: VecDeque<(f64, f64)>,
}

impl Window {
    /// An empty window of `span_s` seconds.
    pub fn new(span_s: f64) -> Self {
        Self {
            span_s,
            points: VecDeque::new(),
        }
    }

    /// Adds a sample; drops those older than the span, and all of them when
    /// time went back (a new run under the same name). NaN is not kept.
    pub fn push(&mut self, t: f64, v: f64) {
        if !t.is_finite() || !v.is_finite() {
            return;
        }
        if self.points.back().is_some_and(|&(last, _)| t < last) {
            self.points.clear();
        }
        self.points.push_back((t, v));
        while self.points.len() > WINDOW_CAP
            || self
                .points
                .front()
                .is_some_and(|&(t0, _)| t0 < t - self.span_s)
        {
            self.points.pop_front();
        }
    }

    /// The newest sample.
    pub fn last(&self) -> Option<(f64, f64)> {
        self.points.back().copied()
    }

    /// How many samples it holds.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when it holds none.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The time span shown: `[newest − span, newest]`, or `[oldest, oldest +
    /// span]` while the window is filling (`[0, span]` when empty).
    pub fn bounds(&self) -> [f64; 2] {
        match (self.points.front(), self.points.back()) {
            (Some(&(t0, _)), Some(&(t, _))) if t - t0 < self.span_s => [t0, t0 + self.span_s],
            (_, Some(&(t, _))) => [t - self.span_s, t],
            _ => [0.0, self.span_s],
        }
    }

    /// Smallest and largest value held.
    pub fn range(&self) -> Option<[f64; 2]> {
        self.points.iter().fold(None, |acc, &(_, v)| match acc {
            None => Some([v, v]),
            Some([lo, hi]) => Some([lo.min(v), hi.max(v)]),
        })
    }

    /// At most `max` samples, evenly picked, oldest first, for a chart.
    pub fn sampled(&self, max: usize) -> Vec<(f64, f64)> {
        let n = self.points.len();
        let step = n.div_ceil(max.max(1)).max(1);
        let mut out: Vec<(f64, f64)> = self.points.iter().step_by(step).copied().collect();
        if let (Some(last), Some(shown)) = (self.points.back(), out.last()) {
            if shown != last {
                out.push(*last);
            }
        }
        out
    }
}

/// Lateness statistics of one second of run time (ns), as `timing.json`'s
/// percentiles are computed (`controller::clock::percentiles`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SecondStats {
    /// The second: `floor(t)` of the telemetry's state time.
    pub second: i64,
    /// Samples received in it.
    pub samples: u64,
    /// Median: the histogram's `value_at_quantile(0.5)`.
    pub p50: u64,
    /// 99th percentile: `value_at_quantile(0.99)`.
    pub p99: u64,
    /// Largest: the histogram's `max()`.
    pub max: u64,
}

impl SecondStats {
    fn of(second: i64, h: &Histogram<u64>) -> Self {
        let at = |q| {
            if h.is_empty() {
                0
            } else {
                h.value_at_quantile(q)
            }
        };
        Self {
            second,
            samples: h.len(),
            p50: at(0.5),
            p99: at(0.99),
            max: if h.is_empty() { 0 } else { h.max() },
        }
    }
}

/// A second's lateness histogram, made as the controller makes its own.
fn lateness_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, HIST_MAX_NS, HIST_SIGFIG)
        .expect("constant histogram bounds satisfy hdrhistogram's rules")
}

/// Lateness values grouped by second of run time, one histogram a second;
/// the last [`SECONDS_KEPT`]. A histogram's memory is fixed, so a fast run
/// keeps every value.
#[derive(Debug, Clone, Default)]
pub struct PerSecond {
    seconds: VecDeque<(i64, Histogram<u64>)>,
}

impl PerSecond {
    /// Adds one value at run time `t` (s), recorded as the controller
    /// records lateness (negative as 0, beyond [`HIST_MAX_NS`] saturated). A
    /// second older than the newest one kept starts over (a new run under
    /// the same name).
    pub fn push(&mut self, t: f64, value: i64) {
        if !t.is_finite() {
            return;
        }
        let s = t.floor() as i64;
        match self.seconds.back() {
            Some((last, _)) if *last == s => {}
            Some((last, _)) if *last > s => {
                self.seconds.clear();
                self.seconds.push_back((s, lateness_histogram()));
            }
            _ => {
                // The oldest second's histogram is reused once all are kept.
                let h = if self.seconds.len() >= SECONDS_KEPT {
                    self.seconds.pop_front().map(|(_, mut h)| {
                        h.reset();
                        h
                    })
                } else {
                    None
                };
                self.seconds
                    .push_back((s, h.unwrap_or_else(lateness_histogram)));
            }
        }
        if let Some((_, h)) = self.seconds.back_mut() {
            h.saturating_record(value.max(0) as u64);
        }
    }

    /// The statistics of each second kept, newest last (the newest may still
    /// be filling).
    pub fn stats(&self) -> Vec<SecondStats> {
        self.seconds
            .iter()
            .map(|(s, h)| SecondStats::of(*s, h))
            .collect()
    }
}

/// Ticks per second from `(tick, stamp_ns)` pairs over the last second of stamps.
#[derive(Debug, Clone, Default)]
pub struct Rate {
    pairs: VecDeque<(u64, u64)>,
}

impl Rate {
    /// Span of stamps the estimate covers (ns).
    pub const SPAN_NS: u64 = 1_000_000_000;

    /// Adds a stamped tick. A tick or stamp going back starts over.
    pub fn push(&mut self, tick: u64, stamp_ns: u64) {
        if self
            .pairs
            .back()
            .is_some_and(|&(k, s)| tick < k || stamp_ns < s)
        {
            self.pairs.clear();
        }
        self.pairs.push_back((tick, stamp_ns));
        while self.pairs.len() > 2
            && self
                .pairs
                .front()
                .is_some_and(|&(_, s)| s + Self::SPAN_NS < stamp_ns)
        {
            self.pairs.pop_front();
        }
    }

    /// Ticks per second, once two stamps apart are known.
    pub fn per_s(&self) -> Option<f64> {
        let (&(k0, s0), &(k1, s1)) = (self.pairs.front()?, self.pairs.back()?);
        (s1 > s0 && k1 > k0).then(|| (k1 - k0) as f64 * 1e9 / (s1 - s0) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_window_keeps_its_span_and_starts_over_when_time_goes_back() {
        let mut w = Window::new(1.0);
        for i in 0..=30 {
            w.push(f64::from(i) * 0.1, f64::from(i));
        }
        assert_eq!(w.last(), Some((3.0, 30.0)));
        assert_eq!(w.range(), Some([20.0, 30.0]));
        assert_eq!(w.bounds(), [2.0, 3.0]);
        let mut filling = Window::new(5.0);
        filling.push(1.0, 0.0);
        filling.push(2.0, 0.0);
        assert_eq!(filling.bounds(), [1.0, 6.0]);
        w.push(f64::NAN, 1.0);
        assert_eq!(w.len(), 11);
        w.push(0.5, -1.0);
        assert_eq!(w.len(), 1);
        assert_eq!(w.range(), Some([-1.0, -1.0]));
    }

    #[test]
    fn a_sampled_window_keeps_the_newest_point() {
        let mut w = Window::new(100.0);
        for i in 0..1000 {
            w.push(f64::from(i) * 0.01, f64::from(i));
        }
        let s = w.sampled(100);
        assert!(s.len() <= 101, "{}", s.len());
        assert_eq!(s.first(), Some(&(0.0, 0.0)));
        assert_eq!(s.last(), Some(&(9.99, 999.0)));
        assert_eq!(Window::new(1.0).sampled(10), Vec::new());
    }

    /// A histogram filled as the controller fills its `lateness` one
    /// (`controller::clock::HistSet`: `new_with_bounds(1, 10 s, 3)`, values
    /// below 0 as 0, `saturating_record`).
    fn controllers(values: &[i64]) -> Histogram<u64> {
        let mut h = Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3).expect("bounds");
        for &v in values {
            h.saturating_record(v.max(0) as u64);
        }
        h
    }

    #[test]
    fn a_seconds_p99_is_hdrhistograms_value_at_quantile() {
        // 1000 lateness values in one second: 20-60 µs, a tail to 2 ms, one
        // early wake-up (negative) and one beyond the histogram's range.
        let mut values: Vec<i64> = (0..990).map(|i| 20_000 + (i * 7919) % 40_000).collect();
        values.extend((1..=8).map(|i| i * 250_000 + 123));
        values.extend([-5_000, 12_000_000_000]);
        let mut p = PerSecond::default();
        for &v in &values {
            p.push(3.25, v);
        }
        let h = controllers(&values);
        let s = p.stats();
        assert_eq!(s.len(), 1);
        assert_eq!(
            s[0],
            SecondStats {
                second: 3,
                samples: 1000,
                p50: h.value_at_quantile(0.5),
                p99: h.value_at_quantile(0.99),
                max: h.max(),
            }
        );
        // The estimator, not the exact order statistic: 3 significant
        // digits, reported as the highest value equivalent to the rank's.
        let mut sorted = values.clone();
        sorted.sort_unstable();
        let exact_p99 = sorted[989] as u64;
        assert_ne!(s[0].p99, exact_p99);
        assert!(
            s[0].p99.abs_diff(exact_p99) * 1000 <= exact_p99,
            "{}",
            s[0].p99
        );
    }

    #[test]
    fn lateness_is_kept_for_the_last_seconds_and_starts_over_when_time_goes_back() {
        let mut p = PerSecond::default();
        for i in 1..=100 {
            p.push(0.5, i);
        }
        p.push(1.2, 7);
        let s = p.stats();
        assert_eq!(
            s[0],
            SecondStats {
                second: 0,
                samples: 100,
                p50: 50,
                p99: 99,
                max: 100
            }
        );
        assert_eq!((s[1].second, s[1].p50, s[1].p99, s[1].max), (1, 7, 7, 7));
        for k in 2..30 {
            p.push(f64::from(k), 1);
        }
        let s = p.stats();
        assert_eq!(s.len(), SECONDS_KEPT);
        // A reused histogram holds only its new second's values.
        assert_eq!((s[0].second, s[0].samples, s[0].max), (20, 1, 1));
        p.push(0.0, 3);
        assert_eq!(p.stats().len(), 1);
    }

    #[test]
    fn the_rate_comes_from_ticks_over_stamps() {
        let mut r = Rate::default();
        assert_eq!(r.per_s(), None);
        for k in 0..3000u64 {
            r.push(k, 5_000_000 + k * 1_000_000);
        }
        let hz = r.per_s().expect("rate");
        assert!((hz - 1000.0).abs() < 1e-6, "{hz}");
        // Ticks the reader missed do not change the rate.
        r.push(3100, 5_000_000 + 3100 * 1_000_000);
        assert!((r.per_s().expect("rate") - 1000.0).abs() < 1e-6);
        r.push(1, 1);
        assert_eq!(r.per_s(), None);
    }
}
