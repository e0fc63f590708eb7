//! Stage 1, IPC round trip: the lockstep loop's own round trip against a bare
//! iceoryx2 ping-pong and a Unix-socket ping-pong, same payloads, same run.
//!
//! The loop's round trip is "command published → plant step → state received"
//! as the controller sees it. When `timing.json` carries `loop_rtt_ns` it is
//! taken as is; otherwise it is derived from the lockstep controller's own
//! histograms: in lockstep a release is the arrival of the state, so
//! `cycle = (release → command publish) + round trip`, and
//! `release → publish = state_age − lateness` (lateness being stamp → release).
//! The derivation subtracts medians from each percentile of `cycle`; it is an
//! estimate, and bench.json says which source was used.

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result};
use serde::Serialize;

use super::ipc::{self, Transport};
use super::looprun::{self, Base, LoopRun};
use super::procs;
use super::stats::{Percentiles, Ratios};
use super::variant::Variant;

/// The lockstep wait's busy-poll before yielding in the round-trip run (ns):
/// measured 3.9 µs p50 against 4.1 µs with yielding at once
/// (`tools/scripts/ab.py`, docs/BENCHMARKS.md).
pub const RTT_POLL_SPIN_NS: i64 = 20_000;

/// What stage 1 measured.
#[derive(Debug, Clone, Serialize)]
pub struct RttReport {
    /// The lockstep loop's round trip (ns).
    pub loop_rtt_ns: Percentiles,
    /// Where `loop_rtt_ns` came from.
    pub loop_rtt_source: String,
    /// Bare iceoryx2 ping-pong, busy-polled (ns).
    pub iceoryx2_rtt_ns: Percentiles,
    /// Unix-domain socket ping-pong, blocking reads (ns).
    pub uds_rtt_ns: Percentiles,
    /// Unix-domain socket ping-pong, non-blocking and busy-polled (ns).
    pub uds_spin_rtt_ns: Percentiles,
    /// Loop / bare iceoryx2, per percentile.
    pub loop_over_iceoryx2: Ratios,
    /// Unix socket (blocking) / loop, per percentile.
    pub uds_over_loop: Ratios,
    /// Unix socket (busy-polled) / loop, per percentile.
    pub uds_spin_over_loop: Ratios,
    /// Bytes of the command (ping) and the state (pong).
    pub payload_bytes: [usize; 2],
    /// Round trips per ping-pong.
    pub samples: u64,
    /// Ticks of the lockstep run.
    pub loop_ticks: u64,
    /// Loop round trip p50 minus one `Plant::step` p50 (stage 5): the part
    /// of the round trip that is IPC and process overhead (ns).
    pub loop_minus_plant_step_p50_ns: Option<f64>,
    /// `loop_minus_plant_step_p50_ns / iceoryx2_rtt_ns.p50`.
    pub loop_minus_plant_step_over_iceoryx2_p50: Option<f64>,
    /// CPU and memory of plant_sim and controller in the lockstep run.
    #[serde(skip)]
    pub usage: std::collections::BTreeMap<String, super::procs::ProcUsage>,
}

impl RttReport {
    /// Records the loop's round trip without the plant's own compute.
    pub fn subtract_plant_step(&mut self, plant_step_p50_ns: f64) {
        let ipc_only = (self.loop_rtt_ns.p50 - plant_step_p50_ns).max(0.0);
        self.loop_minus_plant_step_p50_ns = Some(ipc_only);
        self.loop_minus_plant_step_over_iceoryx2_p50 =
            Some(super::stats::ratio(ipc_only, self.iceoryx2_rtt_ns.p50));
    }
}

/// The loop's round trip from a lockstep controller's `timing.json`.
pub fn loop_rtt(run: &LoopRun) -> Result<(Percentiles, String)> {
    let ticks = run.timing_f64("ticks").unwrap_or(0.0) as u64;
    if let Some(p) = run
        .timing("loop_rtt_ns")
        .and_then(|v| Percentiles::from_json(v, ticks))
    {
        return Ok((p, "controller's loop_rtt_ns histogram".into()));
    }
    let get = |k: &str| {
        run.timing(k)
            .and_then(|v| Percentiles::from_json(v, ticks))
            .with_context(|| format!("timing.json has no timing.{k}"))
    };
    let cycle = get("cycle_ns")?;
    let age = get("state_age_ns")?;
    let late = get("lateness_ns")?;
    let before_publish = (age.p50 - late.p50).max(0.0);
    let sub = |x: f64| (x - before_publish).max(0.0);
    let p = Percentiles {
        count: cycle.count,
        p50: sub(cycle.p50),
        p90: sub(cycle.p90),
        p99: sub(cycle.p99),
        p999: sub(cycle.p999),
        p9999: sub(cycle.p9999),
        max: sub(cycle.max),
    };
    Ok((
        p,
        format!(
            "estimated: lockstep cycle_ns minus the median release-to-publish time \
             (state_age p50 − lateness p50 = {before_publish:.0} ns)"
        ),
    ))
}

/// Runs stage 1.
pub fn run(
    base: &Base<'_>,
    samples: u64,
    loop_ticks: u64,
    dir: &Path,
    mut tick: impl FnMut(),
) -> Result<RttReport> {
    std::fs::create_dir_all(dir)?;
    let pingpong = base.bins.get("pingpong")?;
    let warmup = (samples / 10).clamp(100, 10_000);
    let iox = ipc::measure(&pingpong, Transport::Iceoryx2, samples, warmup, dir)?;
    tick();
    let uds = ipc::measure(&pingpong, Transport::Uds, samples, warmup, dir)?;
    tick();
    let uds_spin = ipc::measure(&pingpong, Transport::UdsSpin, samples, warmup, dir)?;
    tick();

    // The lockstep loop: plant_sim and controller only (no logger), so that
    // the round trip is the loop's alone. Like the bare ping-pong, each side
    // busy-polls before it yields (`poll_spin_ns`, RTT_POLL_SPIN_NS): two
    // processes on two cores, nothing else needs the CPU.
    let period = base.scenario()?.timing.period_s;
    let variant = Variant {
        duration_s: Some(loop_ticks as f64 * period),
        runtime: vec![(
            "poll_spin_ns".into(),
            toml::Value::Integer(RTT_POLL_SPIN_NS),
        )],
        ..Variant::default()
    };
    let scen = dir.join("lockstep-rtt.toml");
    base.write(&variant, &scen)?;
    let run = looprun::plant_and_controller(
        base.bins,
        &scen,
        "lockstep",
        &base.controller_args(),
        &dir.join("lockstep-rtt"),
        Duration::from_secs(120),
        &mut tick,
        &procs::unique_prefix("loop"),
    )?;
    let (loop_rtt_ns, loop_rtt_source) = loop_rtt(&run)?;
    Ok(RttReport {
        loop_over_iceoryx2: Ratios::of(&loop_rtt_ns, &iox),
        uds_over_loop: Ratios::of(&uds, &loop_rtt_ns),
        uds_spin_over_loop: Ratios::of(&uds_spin, &loop_rtt_ns),
        loop_rtt_ns,
        loop_rtt_source,
        iceoryx2_rtt_ns: iox,
        uds_rtt_ns: uds,
        uds_spin_rtt_ns: uds_spin,
        payload_bytes: [
            std::mem::size_of::<shared::msg::JointCommand>(),
            std::mem::size_of::<shared::msg::PlantState>(),
        ],
        samples,
        loop_ticks,
        loop_minus_plant_step_p50_ns: None,
        loop_minus_plant_step_over_iceoryx2_p50: None,
        usage: run.usage.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn p(v: f64) -> serde_json::Value {
        serde_json::json!({"p50": v, "p90": v, "p99": v * 2.0, "p999": v * 3.0, "p9999": v * 4.0, "max": v * 5.0})
    }

    fn run_with(timing: serde_json::Value) -> LoopRun {
        LoopRun {
            summary: serde_json::json!({ "timing": timing }),
            usage: BTreeMap::new(),
            wall_s: 1.0,
            dir: "/tmp".into(),
        }
    }

    #[test]
    fn prefers_the_controllers_own_histogram() {
        let r = run_with(
            serde_json::json!({"ticks": 10, "loop_rtt_ns": p(1000.0), "cycle_ns": p(9.0)}),
        );
        let (rtt, src) = loop_rtt(&r).unwrap();
        assert_eq!(rtt.p50, 1000.0);
        assert!(src.contains("loop_rtt_ns"));
    }

    #[test]
    fn derives_from_cycle_minus_release_to_publish() {
        let r = run_with(serde_json::json!({
            "ticks": 10, "cycle_ns": p(5000.0), "state_age_ns": p(1500.0), "lateness_ns": p(500.0)
        }));
        let (rtt, src) = loop_rtt(&r).unwrap();
        assert_eq!(rtt.p50, 4000.0);
        assert_eq!(rtt.p99, 9000.0);
        assert!(src.starts_with("estimated"));
    }
}
