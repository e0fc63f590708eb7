//! The targets each figure of the bench is held against, and the verdicts
//! ([`BenchReport::evaluate`]).

use serde::{Deserialize, Serialize};

use super::BenchReport;
use crate::compute::ComputeReport;
use crate::rate::{RateReport, CLEAN_CYCLICTEST_FACTOR, CLEAN_MISS_RATIO};

/// One target, and whether this run met it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Target {
    /// What is compared.
    pub figure: String,
    /// Where the value is in bench.json.
    pub key: String,
    /// The value measured (null in bench.json when missing or invalid).
    #[serde(deserialize_with = "crate::nan::f64")]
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

/// A target whose value stands in bench.json at its key: (whether the stage
/// it needs ran, what is compared, the key, its value, the rule).
type AtKey = (
    fn(&BenchReport) -> bool,
    &'static str,
    &'static str,
    fn(&BenchReport) -> Option<f64>,
    Rule,
);

/// The stage `key` failed (`errors` names it): its targets are listed, not
/// met, rather than left out as those of a stage not asked for.
fn failed(r: &BenchReport, key: &str) -> bool {
    r.errors.contains_key(key)
}
fn ipc(r: &BenchReport) -> bool {
    r.ipc.is_some() || failed(r, "ipc")
}
fn jitter(r: &BenchReport) -> bool {
    r.jitter.is_some() || failed(r, "jitter")
}
fn rate(r: &BenchReport) -> bool {
    r.rate.is_some() || failed(r, "rate")
}
fn lockstep(r: &BenchReport) -> bool {
    r.lockstep.is_some() || failed(r, "lockstep")
}
/// The lockstep pair is pinned to one CPU here (its bound is measured),
/// or its floor failed.
fn lockstep_bound(r: &BenchReport) -> bool {
    r.lockstep.as_ref().is_some_and(|l| l.pair_cpu.is_some()) || failed(r, "lockstep.floor")
}
/// The split placement ran (two CPUs or more).
fn lockstep_split(r: &BenchReport) -> bool {
    r.lockstep.as_ref().is_some_and(|l| l.split.is_some())
}

/// The [`AtKey`] targets before the rate sweep's in the targets table.
#[rustfmt::skip]
const BEFORE_RATE: [AtKey; 8] = [
    (ipc, "loop RTT p50 / bare iceoryx2 RTT p50", "ipc.loop_over_iceoryx2.p50", |r| Some(r.ipc.as_ref()?.loop_over_iceoryx2.p50), Rule::Le(1.3)),
    (ipc, "command publish → plant receive p50 / bare iceoryx2 one-way p50 (median of the rounds)", "ipc.one_way.command_over_iceoryx2.p50", |r| Some(r.ipc.as_ref()?.one_way.command_over_iceoryx2.p50), Rule::Le(1.2)),
    (ipc, "command publish → plant receive p99 / bare iceoryx2 one-way p99 (median of the rounds)", "ipc.one_way.command_over_iceoryx2.p99", |r| Some(r.ipc.as_ref()?.one_way.command_over_iceoryx2.p99), Rule::Le(1.2)),
    (ipc, "state publish → controller receive p50 / bare iceoryx2 one-way p50 (median of the rounds)", "ipc.one_way.state_over_iceoryx2.p50", |r| Some(r.ipc.as_ref()?.one_way.state_over_iceoryx2.p50), Rule::Le(1.2)),
    (ipc, "state publish → controller receive p99 / bare iceoryx2 one-way p99 (median of the rounds)", "ipc.one_way.state_over_iceoryx2.p99", |r| Some(r.ipc.as_ref()?.one_way.state_over_iceoryx2.p99), Rule::Le(1.2)),
    (ipc, "Unix-socket RTT p50 / loop RTT p50", "ipc.uds_over_loop.p50", |r| Some(r.ipc.as_ref()?.uds_over_loop.p50), Rule::Ge(5.0)),
    (jitter, "lateness p99 sleep only, request held / cyclictest p99 (default)", "jitter.sleep_over_cyclictest.p99", |r| Some(r.jitter.as_ref()?.sleep_over_cyclictest.p99), Rule::Le(1.2)),
    (jitter, "lateness p99 with spin, request held / cyclictest p99 (default)", "jitter.spin_over_cyclictest.p99", |r| Some(r.jitter.as_ref()?.spin_over_cyclictest.p99), Rule::Le(0.2)),
];

/// The [`AtKey`] targets after the rate sweep's, before the compute share.
#[rustfmt::skip]
const AFTER_RATE: [AtKey; 5] = [
    (rate, "misses of the rate sweep put down to a cause (share)", "misses.attributed_share", |r| Some(r.misses.as_ref()?.attributed_share), Rule::Ge(0.95)),
    (lockstep, "lockstep / in-process ticks/s", "lockstep.ratio", |r| Some(r.lockstep.as_ref()?.pair.ratio), Rule::Ge(0.5)),
    (lockstep_bound, "lockstep / in-process ticks/s over the one-CPU bound (each round's own)", "lockstep.ratio_over_bound", |r| r.lockstep.as_ref()?.ratio_over_bound, Rule::Ge(0.9)),
    (lockstep_split, "lockstep / in-process ticks/s, `--lockstep-placement split`", "lockstep.split.ratio", |r| Some(r.lockstep.as_ref()?.split.as_ref()?.pair.ratio), Rule::Ge(0.7)),
    (jitter, "CPU latency granted to the controller (µs)", "rt_granted.granted.cpu_latency_us", |r| r.rt_granted.as_ref()?.granted.cpu_latency_us.map(f64::from), Rule::Eq(0.0)),
];

/// The targets of `rows` whose stage ran.
fn targets_at_key(report: &BenchReport, rows: &[AtKey]) -> Vec<Target> {
    rows.iter()
        .filter(|(ran, ..)| ran(report))
        .map(|&(_, figure, key, get, rule)| {
            target(figure, key, get(report).unwrap_or(f64::NAN), rule)
        })
        .collect()
}

/// The rate sweep's targets: lateness against cyclictest at 1 and 10 kHz,
/// and the highest clean rate (all not met when the sweep failed: `None`).
fn rate_targets(r: Option<&RateReport>) -> Vec<Target> {
    let rows = r.map_or(&[][..], |r| &r.rows);
    let mut t = Vec::new();
    for hz in [1000u64, 10_000] {
        let i = rows.iter().position(|row| row.hz == hz);
        let v = i
            .and_then(|i| rows[i].lateness_over_cyclictest_p99)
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
        r.map_or(f64::NAN, |r| r.max_clean_hz),
        Rule::Ge(10_000.0),
    ));
    t
}

/// The worst law's compute p50 at 10 kHz, as a share of the period (not
/// met when the stage failed: `None`).
fn compute_target(c: Option<&ComputeReport>) -> Target {
    let worst = c
        .iter()
        .flat_map(|c| c.share_pct.values())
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
        let mut t = targets_at_key(self, &BEFORE_RATE);
        if rate(self) {
            t.extend(rate_targets(self.rate.as_ref()));
        }
        t.extend(targets_at_key(self, &AFTER_RATE));
        if self.compute.is_some() || failed(self, "compute") {
            t.push(compute_target(self.compute.as_ref()));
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
