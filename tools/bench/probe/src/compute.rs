//! Stage 5, per-tick compute: one `Controller::step` of each law and one
//! `Plant::step`, timed in this process over a closed-loop run of the
//! scenario (the same calls the processes make), and the controller's share
//! of the period at 1 kHz and 10 kHz.
//!
//! Each call is timed between two `Instant::now()` reads, which adds about
//! one read's cost (tens of ns, reported as `clock_overhead_ns`) to every sample;
//! the criterion benches of `controller/` and `plant_sim/` give the
//! overhead-free figures.

use std::collections::BTreeMap;
use std::hint::black_box;
use std::time::Instant;

use anyhow::Result;
use controller::Controller;
use plant_sim::Plant;
use serde::{Deserialize, Serialize};
use shared::scenario::ControllerKind;
use shared::Scenario;

use super::stats::{self, Percentiles};

/// Rates (Hz) at which the controller's share of the period is reported.
pub const SHARE_RATES: [u64; 2] = [1_000, 10_000];

/// What stage 5 measured.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ComputeReport {
    /// `Controller::step`, per law (ns).
    pub compute_ns: BTreeMap<String, Percentiles>,
    /// `Plant::step` (ns), with the scenario's substeps.
    pub plant_step_ns: Percentiles,
    /// Per law and rate: `{"p50_pct", "p99_pct"}` of the period.
    #[serde(deserialize_with = "crate::nan::map_pairs")]
    pub share_pct: BTreeMap<String, BTreeMap<String, [f64; 2]>>,
    /// Cost of one `Instant::now()` read (ns), included in every sample.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub clock_overhead_ns: f64,
    /// Ticks timed per law.
    pub ticks: u64,
}

fn clock_overhead() -> f64 {
    let n = 100_000u32;
    let start = Instant::now();
    for _ in 0..n {
        black_box(Instant::now());
    }
    start.elapsed().as_nanos() as f64 / f64::from(n)
}

/// Times `ticks` closed-loop ticks with law `kind`; returns (controller, plant).
fn time_law(
    scenario: &Scenario,
    kind: ControllerKind,
    ticks: u64,
) -> Result<(Percentiles, Percentiles)> {
    let mut plant = Plant::new(scenario);
    let mut ctrl = Controller::new(scenario, kind).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut hc = stats::new_histogram();
    let mut hp = stats::new_histogram();
    for _ in 0..ticks {
        let s = plant.sample();
        let obs = sim::observe(&s);
        let t0 = Instant::now();
        let o = ctrl.step(black_box(&obs));
        let t1 = Instant::now();
        plant.step(black_box(o.tau));
        let t2 = Instant::now();
        stats::record(&mut hc, (t1 - t0).as_nanos() as u64);
        stats::record(&mut hp, (t2 - t1).as_nanos() as u64);
    }
    Ok((Percentiles::of(&hc), Percentiles::of(&hp)))
}

/// Runs stage 5 over `ticks` ticks per law (at most the scenario's length).
pub fn run(scenario: &Scenario, ticks: u64) -> Result<ComputeReport> {
    let ticks = ticks.min(scenario.ticks()).max(1);
    let clock_overhead_ns = clock_overhead();
    let mut compute_ns = BTreeMap::new();
    let mut share_pct = BTreeMap::new();
    let mut plant_step_ns = None;
    for kind in [
        ControllerKind::Pid,
        ControllerKind::FuzzyPid,
        ControllerKind::FnnPid,
    ] {
        let name = kind.to_string();
        // A law that panics (an unfinished stub) is reported, not fatal.
        let timed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            time_law(scenario, kind, ticks)
        }))
        .map_err(|_| anyhow::anyhow!("`{name}` panicked while being timed"))??;
        let (c, p) = timed;
        let mut shares = BTreeMap::new();
        for hz in SHARE_RATES {
            let period_ns = 1e9 / hz as f64;
            shares.insert(
                hz.to_string(),
                [100.0 * c.p50 / period_ns, 100.0 * c.p99 / period_ns],
            );
        }
        share_pct.insert(name.clone(), shares);
        compute_ns.insert(name, c);
        plant_step_ns.get_or_insert(p);
    }
    Ok(ComputeReport {
        compute_ns,
        plant_step_ns: plant_step_ns.unwrap_or_default(),
        share_pct,
        clock_overhead_ns,
        ticks,
    })
}
