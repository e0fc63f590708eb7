//! Percentile summaries shared by every sub-benchmark, and the ratios between them.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// Highest value a benchmark histogram records (10 s in nanoseconds); larger
/// values are clamped so that one absurd sample cannot lose the whole run.
pub const MAX_NS: u64 = 10_000_000_000;

/// Percentiles of one distribution, in nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Percentiles {
    /// Number of samples.
    pub count: u64,
    /// Median.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub p50: f64,
    /// 90th percentile.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub p90: f64,
    /// 99th percentile.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub p99: f64,
    /// 99.9th percentile.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub p999: f64,
    /// 99.99th percentile.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub p9999: f64,
    /// Largest sample.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub max: f64,
}

impl Percentiles {
    /// Reads the percentiles of a histogram of nanoseconds.
    pub fn of(h: &Histogram<u64>) -> Self {
        Self {
            count: h.len(),
            p50: h.value_at_quantile(0.5) as f64,
            p90: h.value_at_quantile(0.9) as f64,
            p99: h.value_at_quantile(0.99) as f64,
            p999: h.value_at_quantile(0.999) as f64,
            p9999: h.value_at_quantile(0.9999) as f64,
            max: h.max() as f64,
        }
    }

    /// The percentiles of a run file (`timing.json`'s layout) over `count`
    /// values.
    pub fn from_run(p: &runfolder::Percentiles, count: u64) -> Self {
        Self {
            count,
            p50: p.p50 as f64,
            p90: p.p90 as f64,
            p99: p.p99 as f64,
            p999: p.p999 as f64,
            p9999: p.p9999 as f64,
            max: p.max as f64,
        }
    }

    /// The four figures every table shows: p50, p99, p99.9, max.
    pub fn headline(&self) -> [f64; 4] {
        [self.p50, self.p99, self.p999, self.max]
    }

    /// Every figure is a finite number.
    pub fn is_finite(&self) -> bool {
        [
            self.p50, self.p90, self.p99, self.p999, self.p9999, self.max,
        ]
        .iter()
        .all(|x| x.is_finite())
    }
}

/// Ratio of `a` to `b` per percentile (p50, p99, p99.9, max).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Ratios {
    /// Ratio of the medians.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub p50: f64,
    /// Ratio of the 99th percentiles.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub p99: f64,
    /// Ratio of the 99.9th percentiles.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub p999: f64,
    /// Ratio of the maxima.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub max: f64,
}

impl Ratios {
    /// `a / b` per percentile; each is [`ratio`], so an operand that is 0 or
    /// not finite gives NaN (null in bench.json, "invalid" in bench.md).
    pub fn of(a: &Percentiles, b: &Percentiles) -> Self {
        Self {
            p50: ratio(a.p50, b.p50),
            p99: ratio(a.p99, b.p99),
            p999: ratio(a.p999, b.p999),
            max: ratio(a.max, b.max),
        }
    }
}

/// `a / b`, or NaN (invalid) unless both are finite and positive: a figure
/// of 0 is a measurement that did not happen (no samples, a failed run), and
/// a ratio built on it must never count as meeting a target. serde_json writes
/// NaN as `null`.
pub fn ratio(a: f64, b: f64) -> f64 {
    if a > 0.0 && b > 0.0 && a.is_finite() && b.is_finite() {
        a / b
    } else {
        f64::NAN
    }
}

/// The median of the finite values of `v` (NaN: none).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// [`ratio`] as an `Option`: `None` when invalid.
pub fn valid_ratio(a: f64, b: f64) -> Option<f64> {
    Some(ratio(a, b)).filter(|r| r.is_finite())
}

/// A histogram of nanoseconds from 1 ns to [`MAX_NS`], 3 significant digits.
pub fn new_histogram() -> Histogram<u64> {
    // The bounds are constants that hdrhistogram accepts (low >= 1, high >= 2·low).
    Histogram::new_with_bounds(1, MAX_NS, 3).expect("constant histogram bounds are valid")
}

/// Records one sample, clamped to the histogram's range.
pub fn record(h: &mut Histogram<u64>, ns: u64) {
    let _ = h.record(ns.clamp(1, MAX_NS));
}

/// Percentile-distribution points of a histogram, HdrHistogram style:
/// `(percentile in %, value in ns)`, for the log-percentile plot
/// (`report::plot_percentiles`).
pub fn distribution(h: &Histogram<u64>) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    if h.is_empty() {
        return out;
    }
    let mut q = 0.0_f64;
    // Halve the distance to 100 % at each step, as HdrHistogram's
    // percentile output does, down to one sample's worth.
    let floor = 1.0 / h.len() as f64;
    loop {
        out.push((q * 100.0, h.value_at_quantile(q) as f64));
        let rest = 1.0 - q;
        if rest <= floor {
            break;
        }
        q += rest / 4.0;
        if out.len() > 200 {
            break;
        }
    }
    out.push((100.0, h.max() as f64));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_uniform_samples() {
        let mut h = new_histogram();
        for v in 1..=1000u64 {
            record(&mut h, v * 1000);
        }
        let p = Percentiles::of(&h);
        assert_eq!(p.count, 1000);
        assert!((p.p50 - 500_000.0).abs() <= 500.0);
        assert!((p.max - 1_000_000.0).abs() <= 1000.0);
        assert!(p.is_finite());
    }

    #[test]
    fn ratio_of_zero_or_non_finite_operands_is_invalid() {
        assert_eq!(ratio(3.0, 2.0), 1.5);
        for (a, b) in [
            (1.0, 0.0),
            (0.0, 1.0),
            (0.0, 0.0),
            (-1.0, 2.0),
            (f64::NAN, 1.0),
            (1.0, f64::NAN),
            (f64::INFINITY, 1.0),
            (1.0, f64::INFINITY),
        ] {
            assert!(ratio(a, b).is_nan(), "ratio({a}, {b}) must be invalid");
            assert_eq!(valid_ratio(a, b), None);
        }
        assert_eq!(valid_ratio(3.0, 2.0), Some(1.5));
    }

    #[test]
    fn invalid_ratios_are_null_in_json() {
        let r = Ratios::of(
            &Percentiles {
                p50: 1.0,
                p99: 2.0,
                ..Percentiles::default()
            },
            &Percentiles {
                p50: 2.0,
                ..Percentiles::default()
            },
        );
        assert_eq!(r.p50, 0.5);
        let v = serde_json::to_value(r).unwrap();
        assert_eq!(v["p50"], serde_json::json!(0.5));
        assert!(v["p99"].is_null());
        assert!(v["max"].is_null());
    }

    #[test]
    fn from_run_reads_timing_layout() {
        let v = runfolder::Percentiles {
            p50: 1,
            p90: 2,
            p99: 3,
            p999: 4,
            p9999: 5,
            max: 6,
        };
        let p = Percentiles::from_run(&v, 7);
        assert_eq!(p.headline(), [1.0, 3.0, 4.0, 6.0]);
        assert_eq!(p.count, 7);
    }

    #[test]
    fn distribution_ends_at_max() {
        let mut h = new_histogram();
        for v in 1..=10_000u64 {
            record(&mut h, v);
        }
        let d = distribution(&h);
        assert_eq!(d.first().map(|p| p.0), Some(0.0));
        assert_eq!(d.last().map(|p| p.0), Some(100.0));
        assert!(d.windows(2).all(|w| w[0].1 <= w[1].1));
    }
}
