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

use anyhow::Result;
use serde::{Deserialize, Serialize};

use super::ipc::{self, Transport};
use super::looprun::{self, Base, LoopRun};
use super::oneway::{self, OneWayReport};
use super::procs;
use super::stats::{Percentiles, Ratios};
use super::variant::Variant;

/// The lockstep wait's busy-poll before yielding in the round-trip run (ns):
/// measured 3.9 µs p50 against 4.1 µs with yielding at once
/// (`tools/scripts/ab.py`, docs/BENCHMARKS.md).
pub const RTT_POLL_SPIN_NS: i64 = 20_000;

/// What stage 1 measured.
#[derive(Debug, Clone, Serialize, Deserialize)]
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
    /// The plant's turnaround in the lockstep run (command k taken → state
    /// k+1 published: step, sample and publish), as `plant_sim` printed it at
    /// the end of the run (ns); none when its log has no such line.
    pub plant_turnaround_ns: Option<PlantTurnaround>,
    /// The loop's one-way hops against bare iceoryx2's, over the rounds
    /// ([`crate::oneway`]).
    pub one_way: OneWayReport,
    /// CPU and memory of plant_sim and controller in the lockstep run.
    #[serde(skip)]
    pub usage: std::collections::BTreeMap<String, super::procs::ProcUsage>,
}

/// The plant's turnaround percentiles of one lockstep run (ns).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlantTurnaround {
    /// Median.
    pub p50: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th percentile.
    pub p99: u64,
    /// Largest.
    pub max: u64,
    /// Turnarounds measured (the commands applied but the last, which has
    /// no state after it).
    pub count: u64,
}

/// The start of the line `plant_sim` prints at the end of a lockstep run.
const TURNAROUND_LINE: &str = "plant: turnaround_ns ";

/// Reads `plant: turnaround_ns p50=… p90=… p99=… max=… count=…` from a
/// `plant_sim` log (the last such line); none when there is no such line,
/// a figure is missing or not a whole number, or nothing was counted.
pub fn plant_turnaround(log: &str) -> Option<PlantTurnaround> {
    let line = log
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix(TURNAROUND_LINE))?;
    let get = |name: &str| {
        line.split_whitespace()
            .find_map(|kv| kv.strip_prefix(name)?.strip_prefix('='))
            .and_then(|v| v.parse::<u64>().ok())
    };
    let t = PlantTurnaround {
        p50: get("p50")?,
        p90: get("p90")?,
        p99: get("p99")?,
        max: get("max")?,
        count: get("count")?,
    };
    (t.count > 0).then_some(t)
}

/// The loop's round trip from a lockstep controller's `timing.json`.
pub fn loop_rtt(run: &LoopRun) -> (Percentiles, String) {
    let t = &run.files.timing;
    let of = |p: &runfolder::Percentiles| Percentiles::from_run(p, t.ticks);
    if let Some(p) = &t.loop_rtt_ns {
        return (of(p), "controller's loop_rtt_ns histogram".into());
    }
    let cycle = of(&t.cycle_ns);
    let age = of(&t.state_age_ns);
    let late = of(&t.lateness_ns);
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
    (
        p,
        format!(
            "estimated: lockstep cycle_ns minus the median release-to-publish time \
             (state_age p50 − lateness p50 = {before_publish:.0} ns)"
        ),
    )
}

/// Runs stage 1: the ping-pongs and the lockstep loop, then `rounds − 1`
/// more rounds of the bare iceoryx2 ping-pong and the loop for the spread
/// of the one-way figures.
pub fn run(
    base: &Base<'_>,
    samples: u64,
    loop_ticks: u64,
    rounds: u32,
    dir: &Path,
    mut tick: impl FnMut(),
) -> Result<RttReport> {
    std::fs::create_dir_all(dir)?;
    let pingpong = base.bins.get("pingpong")?;
    let warmup = (samples / 10).clamp(100, 10_000);
    let iox = ipc::measure(&pingpong, Transport::Iceoryx2, samples, warmup, dir, &[])?;
    tick();
    let uds = ipc::measure(&pingpong, Transport::Uds, samples, warmup, dir, &[])?;
    tick();
    let uds_spin = ipc::measure(&pingpong, Transport::UdsSpin, samples, warmup, dir, &[])?;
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
    let lockstep = |name: &str, tick: &mut dyn FnMut()| {
        let run = looprun::plant_and_controller(
            base.bins,
            &scen,
            "lockstep",
            &base.controller_args(),
            &dir.join(name),
            Duration::from_secs(120),
            tick,
            &procs::unique_prefix("loop"),
        )?;
        // A missing log is a missing line: the figure falls back.
        let log = std::fs::read_to_string(run.dir.join("plant_sim.log")).unwrap_or_default();
        anyhow::Ok((run, plant_turnaround(&log)))
    };
    let (run, turnaround) = lockstep("lockstep-rtt", &mut tick)?;
    let (loop_rtt_ns, loop_rtt_source) = loop_rtt(&run);
    let mut one_way = vec![oneway::round(&iox, &run, turnaround.as_ref())];
    for r in 2..=rounds {
        let rd = dir.join(format!("round{r}"));
        std::fs::create_dir_all(&rd)?;
        let iox_r = ipc::measure(&pingpong, Transport::Iceoryx2, samples, warmup, &rd, &[])?;
        tick();
        let (run_r, t_r) = lockstep(&format!("round{r}/lockstep-rtt"), &mut tick)?;
        one_way.push(oneway::round(&iox_r, &run_r, t_r.as_ref()));
    }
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
        plant_turnaround_ns: turnaround,
        one_way: OneWayReport::of(one_way),
        usage: run.usage.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn p(v: u64) -> runfolder::Percentiles {
        runfolder::Percentiles {
            p50: v,
            p90: v,
            p99: v * 2,
            p999: v * 3,
            p9999: v * 4,
            max: v * 5,
        }
    }

    fn run_with(timing: runfolder::Timing) -> LoopRun {
        LoopRun {
            files: crate::runfiles::RunFiles {
                timing,
                ..Default::default()
            },
            usage: BTreeMap::new(),
            wall_s: 1.0,
            dir: "/tmp".into(),
        }
    }

    #[test]
    fn prefers_the_controllers_own_histogram() {
        let r = run_with(runfolder::Timing {
            ticks: 10,
            loop_rtt_ns: Some(p(1000)),
            cycle_ns: p(9),
            ..Default::default()
        });
        let (rtt, src) = loop_rtt(&r);
        assert_eq!(rtt.p50, 1000.0);
        assert!(src.contains("loop_rtt_ns"));
    }

    #[test]
    fn derives_from_cycle_minus_release_to_publish() {
        let r = run_with(runfolder::Timing {
            ticks: 10,
            cycle_ns: p(5000),
            state_age_ns: p(1500),
            lateness_ns: p(500),
            ..Default::default()
        });
        let (rtt, src) = loop_rtt(&r);
        assert_eq!(rtt.p50, 4000.0);
        assert_eq!(rtt.p99, 9000.0);
        assert!(src.starts_with("estimated"));
    }

    #[test]
    fn the_command_hop_is_less_the_plants_turnaround() {
        let r = run_with(runfolder::Timing {
            ticks: 10,
            state_one_way_ns: Some(p(900)),
            command_to_state_ns: Some(p(3000)),
            ..Default::default()
        });
        let iox = crate::stats::Percentiles::from_run(&p(2000), 10);
        let t = plant_turnaround(LOG).unwrap();
        let w = oneway::round(&iox, &r, Some(&t));
        assert_eq!(w.command_ns.unwrap().p50, 3000.0 - 2310.0);
        assert_eq!(w.state_ns.unwrap().p50, 900.0);
        assert_eq!(w.iceoryx2_ns.p50, 1000.0);
        let w = oneway::round(&iox, &r, None);
        assert_eq!(w.command_source, oneway::CommandSource::UpperBound);
    }

    const LOG: &str = "\
plant: waiting for a controller on `p/command` (and 1 subscriber(s) on `p/state`) ...
plant: Lockstep mode, 30000 ticks of 0.001 s under prefix `p`
plant: 30000 states published, 30000 commands applied, 0 rejected, 0 ticks in safe mode
plant: turnaround_ns p50=2310 p90=2950 p99=4100 max=61000 count=29999
";

    #[test]
    fn reads_the_plants_turnaround_line() {
        let t = plant_turnaround(LOG).expect("the line is there");
        assert_eq!(
            t,
            PlantTurnaround {
                p50: 2310,
                p90: 2950,
                p99: 4100,
                max: 61000,
                count: 29999
            }
        );
    }

    #[test]
    fn a_log_without_the_line_has_no_turnaround() {
        let without: String = LOG.lines().take(3).map(|l| format!("{l}\n")).collect();
        assert_eq!(plant_turnaround(&without), None);
        assert_eq!(plant_turnaround(""), None);
        for bad in [
            "plant: turnaround_ns p50=2310 p90=2950 p99=4100 max=61000",
            "plant: turnaround_ns p50=2.3e3 p90=2950 p99=4100 max=61000 count=3",
            "plant: turnaround_ns p50=0 p90=0 p99=0 max=0 count=0",
        ] {
            assert_eq!(plant_turnaround(bad), None, "{bad}");
        }
    }
}
