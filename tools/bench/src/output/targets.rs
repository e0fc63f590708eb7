//! The targets each figure of the bench is held against, and the verdicts
//! ([`BenchReport::evaluate`]).

use serde::Serialize;
use serde_json::Value;

use super::BenchReport;
use crate::rate::{CLEAN_CYCLICTEST_FACTOR, CLEAN_MISS_RATIO};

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

impl BenchReport {
    /// Fills [`BenchReport::targets`] from the figures present.
    pub fn evaluate(&mut self) {
        let mut t = Vec::new();
        if let Some(i) = &self.ipc {
            t.push(target(
                "loop RTT p50 / bare iceoryx2 RTT p50",
                "ipc.loop_over_iceoryx2.p50",
                i.loop_over_iceoryx2.p50,
                Rule::Le(1.3),
            ));
            t.push(target(
                "loop RTT minus the plant step p50 / bare iceoryx2 RTT p50",
                "ipc.loop_minus_plant_step_over_iceoryx2_p50",
                i.loop_minus_plant_step_over_iceoryx2_p50
                    .unwrap_or(f64::NAN),
                Rule::Le(1.2),
            ));
            t.push(target(
                "Unix-socket RTT p50 / loop RTT p50",
                "ipc.uds_over_loop.p50",
                i.uds_over_loop.p50,
                Rule::Ge(5.0),
            ));
        }
        if let Some(j) = &self.jitter {
            t.push(target(
                "lateness p99 sleep only, request held / cyclictest p99 (default)",
                "jitter.sleep_over_cyclictest.p99",
                j.sleep_over_cyclictest.p99,
                Rule::Le(1.2),
            ));
            t.push(target(
                "lateness p99 with spin, request held / cyclictest p99 (default)",
                "jitter.spin_over_cyclictest.p99",
                j.spin_over_cyclictest.p99,
                Rule::Le(0.2),
            ));
        }
        if let Some(r) = &self.rate {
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
        }
        if let Some(l) = &self.lockstep {
            t.push(target(
                "lockstep / in-process ticks/s",
                "lockstep.ratio",
                l.ratio,
                Rule::Ge(0.5),
            ));
        }
        if self.jitter.is_some() {
            t.push(target(
                "CPU latency granted to the controller (µs)",
                "rt_granted.granted.cpu_latency_us",
                self.rt_granted
                    .get("granted")
                    .and_then(|g| g.get("cpu_latency_us"))
                    .and_then(Value::as_f64)
                    .unwrap_or(f64::NAN),
                Rule::Eq(0.0),
            ));
        }
        if let Some(c) = &self.compute {
            let worst = c
                .share_pct
                .values()
                .filter_map(|m| m.get("10000"))
                .map(|s| s[0])
                .fold(f64::NAN, f64::max);
            t.push(target(
                "controller compute p50 at 10 kHz (% of period, worst law)",
                "compute.share_pct",
                worst,
                Rule::Le(5.0),
            ));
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
