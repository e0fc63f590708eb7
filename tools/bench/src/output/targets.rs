//! The targets each figure of the bench is held against, and the verdicts
//! ([`BenchReport::evaluate`]).

use serde::Serialize;
use serde_json::Value;

use super::BenchReport;
use crate::compute::ComputeReport;
use crate::rate::{RateReport, CLEAN_CYCLICTEST_FACTOR, CLEAN_MISS_RATIO};

/// One target, and whether this run met it.
#[derive(Debug, Clone, Serialize)]
pub struct Target {
    /// What is compared.
    pub figure: String,
    /// Where the value is in bench.json.
    pub key: String,
    /// The value measured (null in bench.json when missing or invalid).
    pub value: f64,
    /// The rule, e.g. `≤ 1.3`.
    pub target: String,
    /// The value meets the rule; never for a missing or invalid value.
    pub met: bool,
}

/// How a target compares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule {
    /// At most.
    Le(f64),
    /// At least.
    Ge(f64),
    /// Exactly.
    Eq(f64),
}

/// A target; a value that is not finite (missing, or an invalid ratio) is
/// never met.
pub fn target(figure: &str, key: &str, value: f64, rule: Rule) -> Target {
    let (met, text) = match rule {
        Rule::Le(b) => (value <= b, format!("≤ {b}")),
        Rule::Ge(b) => (value >= b, format!("≥ {b}")),
        Rule::Eq(b) => (value == b, format!("= {b}")),
    };
    Target {
        figure: figure.to_string(),
        key: key.to_string(),
        value,
        target: text,
        met: value.is_finite() && met,
    }
}

/// A target whose value stands in bench.json at its key: (the top-level key
/// of the stage it needs, what is compared, the key, the rule).
type AtKey = (&'static str, &'static str, &'static str, Rule);

/// The [`AtKey`] targets before the rate sweep's in the targets table.
#[rustfmt::skip]
const BEFORE_RATE: [AtKey; 5] = [
    ("ipc", "loop RTT p50 / bare iceoryx2 RTT p50", "ipc.loop_over_iceoryx2.p50", Rule::Le(1.3)),
    ("ipc", "loop RTT minus the plant's own time p50 / bare iceoryx2 RTT p50", "ipc.loop_minus_plant_step_over_iceoryx2_p50", Rule::Le(1.2)),
    ("ipc", "Unix-socket RTT p50 / loop RTT p50", "ipc.uds_over_loop.p50", Rule::Ge(5.0)),
    ("jitter", "lateness p99 sleep only, request held / cyclictest p99 (default)", "jitter.sleep_over_cyclictest.p99", Rule::Le(1.2)),
    ("jitter", "lateness p99 with spin, request held / cyclictest p99 (default)", "jitter.spin_over_cyclictest.p99", Rule::Le(0.2)),
];

/// The [`AtKey`] targets after the rate sweep's, before the compute share.
#[rustfmt::skip]
const AFTER_RATE: [AtKey; 2] = [
    ("lockstep", "lockstep / in-process ticks/s", "lockstep.ratio", Rule::Ge(0.5)),
    ("jitter", "CPU latency granted to the controller (µs)", "rt_granted.granted.cpu_latency_us", Rule::Eq(0.0)),
];

/// The number at the dotted `key` of `json` (NaN when missing or null).
fn at_key(json: &Value, key: &str) -> f64 {
    json.pointer(&format!("/{}", key.replace('.', "/")))
        .and_then(Value::as_f64)
        .unwrap_or(f64::NAN)
}

/// The targets of `rows` whose stage ran, read from `json` (bench.json).
fn targets_at_key(json: &Value, rows: &[AtKey]) -> Vec<Target> {
    rows.iter()
        .filter(|(stage, ..)| json.get(stage).is_some_and(|v| !v.is_null()))
        .map(|&(_, figure, key, rule)| target(figure, key, at_key(json, key), rule))
        .collect()
}

/// The rate sweep's targets: lateness against cyclictest at 1 and 10 kHz,
/// and the highest clean rate.
fn rate_targets(r: &RateReport) -> Vec<Target> {
    let mut t = Vec::new();
    for hz in [1000u64, 10_000] {
        let i = r.rows.iter().position(|row| row.hz == hz);
        let v = i
            .and_then(|i| r.rows[i].lateness_over_cyclictest_p99)
            .unwrap_or(f64::NAN);
        t.push(target(
            &format!(
                "lateness p99 / cyclictest p99 at {} kHz (rate sweep)",
                hz / 1000
            ),
            &format!(
                "rate.rows[{}].lateness_over_cyclictest_p99",
                i.map_or("absent".into(), |i| i.to_string())
            ),
            v,
            Rule::Le(1.2),
        ));
    }
    t.push(target(
        &format!(
            "highest rate at which it and every lower rate have miss ratio ≤ \
             max({CLEAN_MISS_RATIO:e}, {CLEAN_CYCLICTEST_FACTOR} × cyclictest's late-slot share) (Hz)"
        ),
        "rate.max_clean_hz",
        r.max_clean_hz,
        Rule::Ge(10_000.0),
    ));
    t
}

/// The worst law's compute p50 at 10 kHz, as a share of the period.
fn compute_target(c: &ComputeReport) -> Target {
    let worst = c
        .share_pct
        .values()
        .filter_map(|m| m.get("10000"))
        .map(|s| s[0])
        .fold(f64::NAN, f64::max);
    target(
        "controller compute p50 at 10 kHz (% of period, worst law)",
        "compute.share_pct",
        worst,
        Rule::Le(5.0),
    )
}

impl BenchReport {
    /// Fills [`BenchReport::targets`] from the figures present.
    pub fn evaluate(&mut self) {
        let json = serde_json::to_value(&*self).unwrap_or(Value::Null);
        let mut t = targets_at_key(&json, &BEFORE_RATE);
        if let Some(r) = &self.rate {
            t.extend(rate_targets(r));
        }
        t.extend(targets_at_key(&json, &AFTER_RATE));
        if let Some(c) = &self.compute {
            t.push(compute_target(c));
        }
        self.targets = t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::cells::ratio_text;

    #[test]
    fn targets_compare_in_the_right_direction() {
        assert!(target("a", "k", 1.0, Rule::Le(1.3)).met);
        assert!(!target("a", "k", 1.4, Rule::Le(1.3)).met);
        assert!(target("b", "k", 6.0, Rule::Ge(5.0)).met);
        assert!(!target("b", "k", f64::NAN, Rule::Ge(5.0)).met);
        assert!(target("c", "k", 0.0, Rule::Eq(0.0)).met);
        assert!(!target("c", "k", 1.0, Rule::Eq(0.0)).met);
        assert!(!target("c", "k", f64::NAN, Rule::Eq(0.0)).met);
    }

    #[test]
    fn an_invalid_ratio_never_meets_a_target() {
        use crate::stats::ratio;
        for (a, b) in [
            (0.0, 5.0),
            (5.0, 0.0),
            (f64::NAN, 1.0),
            (f64::INFINITY, 1.0),
        ] {
            let t = target("r", "k", ratio(a, b), Rule::Le(1.2));
            assert!(!t.met, "{a} / {b} met a ≤ target");
            let t = target("r", "k", ratio(a, b), Rule::Ge(0.0));
            assert!(!t.met, "{a} / {b} met a ≥ target");
            let v = serde_json::to_value(&t).unwrap();
            assert!(
                v["value"].is_null(),
                "invalid ratios are null in bench.json"
            );
        }
        assert_eq!(ratio_text(ratio(0.0, 5.0)), "invalid");
        assert_eq!(ratio_text(1.234), "1.23");
    }
}
