//! Stage 4, lockstep throughput: ticks per second of the three-process
//! lockstep run (`fnnpid run --mode lockstep`, logger on) against the
//! in-process closed loop (`tools::sim::run`'s calls) on the same scenario.
//!
//! Start-up (three processes, iceoryx2 nodes, handshake) and shut-down (log
//! drain) cost a fixed time that would swamp a short run, so the headline
//! figure is differential: a long and a short run, ticks over wall time of
//! the difference. The whole-run and the controller's steady figures are
//! reported beside it. The runs draw no plots (`--no-report`); they log
//! every tick and write their summary as any run does.
//!
//! Beside them, the floor: where `fnnpid run` puts the pair on one CPU (two
//! or three usable CPUs), a bare iceoryx2 ping-pong of the loop's payloads
//! on that CPU, both peers yielding between polls as the loop does. Its
//! round trip is the two hand-overs of every tick with nothing computed, so
//! the in-process tick over (the in-process tick plus that round trip)
//! estimates the best `ratio` a pair on one CPU can reach on this machine
//! (`one_cpu_bound`).
//!
//! Then the same long and short runs with `--lockstep-placement split`
//! (plant and controller a CPU each, polling up to `--spin-us` before they
//! block, docs/ARCHITECTURE.md): `split`, its ratio against the same
//! in-process figure.
//!
//! `--rounds` repeats all of it (odd rounds run the split placement first):
//! each round's ratios against that round's in-process rate and bound are in
//! `rounds`, and each headline figure is the median of its rounds', so the
//! gate knows their spread.

use std::collections::BTreeMap;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use serde::{Deserialize, Serialize};
use shared::scenario::ControllerKind;
use shared::Scenario;

use super::looprun::Base;
use super::procs::ProcUsage;
use super::stats::{median, ratio, valid_ratio, Percentiles};
use tools::launch::placement::Placement;
use tools::launch::Mode;

mod runs;

use runs::{handover_floor, median_of, sum_of, ticks_done, Runs};

/// One placement's long and short run against the in-process loop.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Throughput {
    /// Ticks per second with start-up and shut-down taken out: the
    /// difference in ticks over the difference in wall time of a long and
    /// a short run.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub ticks_per_s: f64,
    /// The long run's ticks over its whole wall time (start-up, handshake,
    /// log flush and summary included; no plots): what a user of
    /// `fnnpid run --no-report` waits for.
    #[serde(default = "crate::nan::missing", deserialize_with = "crate::nan::f64")]
    pub whole_run_ticks_per_s: f64,
    /// The long run's steady rate from the controller: 1 s / median cycle.
    #[serde(default = "crate::nan::missing", deserialize_with = "crate::nan::f64")]
    pub steady_ticks_per_s: f64,
    /// `ticks_per_s` over the in-process ticks per second.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub ratio: f64,
    /// `whole_run_ticks_per_s` over the in-process ticks per second.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub whole_run_ratio: f64,
    /// `steady_ticks_per_s` over the in-process ticks per second.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub steady_ratio: f64,
}

/// What stage 4 measured; over several rounds each figure is the median of
/// the rounds' (`rounds`), the runs' own figures (ticks, wall time, floor,
/// usage) the last round's.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LockstepReport {
    /// Ticks of the long run.
    pub ticks: u64,
    /// Ticks of the short run whose wall time is subtracted.
    pub short_ticks: u64,
    /// `fnnpid run --mode lockstep --no-report` (plant, controller, logger)
    /// against the in-process loop.
    #[serde(flatten)]
    pub pair: Throughput,
    /// In-process closed loop (the same calls as `tools::sim::run`, no
    /// files, construction not timed), ticks per second.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub inprocess_ticks_per_s: f64,
    /// Wall time of the long and the short run (s).
    #[serde(deserialize_with = "crate::nan::pair")]
    pub wall_s: [f64; 2],
    /// The CPU `fnnpid run` puts the plant and the controller on; `None`
    /// when it does not pin them (one CPU, or four and more).
    pub pair_cpu: Option<usize>,
    /// Round trip of a bare iceoryx2 ping-pong on `pair_cpu`, both peers
    /// yielding between polls (ns); `None` without a `pair_cpu`.
    pub handover_rtt_ns: Option<Percentiles>,
    /// The in-process tick over the in-process tick plus
    /// `handover_rtt_ns.p50`: an estimate of the best `ratio` a pair sharing
    /// one CPU can reach here (both operands are measurements on a noisy
    /// machine; the steady ratio can come out above it).
    pub one_cpu_bound: Option<f64>,
    /// `ratio / one_cpu_bound`, each round's against its own bound.
    #[serde(default)]
    pub ratio_over_bound: Option<f64>,
    /// Why the floor could not be measured (the stage's other figures stand).
    pub floor_error: Option<String>,
    /// Samples the logger lost in the long runs, if reported (must be 0 in lockstep).
    pub log_lost: Option<u64>,
    /// The same runs with `--lockstep-placement split --spin-us
    /// SPLIT_SPIN_US`; `None` below two CPUs.
    pub split: Option<SplitReport>,
    /// Each round's ratios (one entry per `--rounds`).
    #[serde(default)]
    pub rounds: Vec<LockstepRound>,
    /// Peak memory and shared memory of each process of the long run.
    #[serde(skip)]
    pub usage: BTreeMap<String, ProcUsage>,
}

/// `--spin-us` of the split runs (µs).
pub const SPLIT_SPIN_US: u64 = tools::launch::plan::DEFAULT_SPIN_US;

/// Stage 4's runs under `--lockstep-placement split`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SplitReport {
    /// `--spin-us` (µs).
    pub spin_us: u64,
    /// The split pair against the same in-process figure.
    #[serde(flatten)]
    pub pair: Throughput,
    /// Samples the logger lost in the long runs, if reported.
    pub log_lost: Option<u64>,
}

/// One round of stage 4, each ratio against the same round's in-process
/// rate (and bound).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct LockstepRound {
    /// In-process ticks per second.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub inprocess_ticks_per_s: f64,
    /// Lockstep (long − short) over in-process ticks per second.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub ratio: f64,
    /// The one-CPU bound of the round's floor.
    pub one_cpu_bound: Option<f64>,
    /// `ratio / one_cpu_bound`.
    pub ratio_over_bound: Option<f64>,
    /// The split placement's ratio.
    pub split_ratio: Option<f64>,
}

/// Ticks per second of the in-process closed loop over `scenario`: the calls
/// of `tools::sim::run` (sample, step, record, step), after construction.
pub fn inprocess_ticks_per_s(scenario: &Scenario, kind: ControllerKind) -> Result<f64> {
    let mut plant = plant_sim::Plant::new(scenario);
    let mut ctrl = controller::Controller::new(scenario, kind)
        .map_err(|e| anyhow::anyhow!("in-process loop: {e}"))?;
    let n = scenario.ticks();
    let start = Instant::now();
    for _ in 0..n {
        let s = plant.sample();
        let o = ctrl.step(&tools::sim::observe(&s));
        black_box(tools::sim::record(&s, &o, o.delay.measured.unwrap_or(0)));
        plant.step(o.tau);
    }
    Ok(n as f64 / start.elapsed().as_secs_f64().max(1e-9))
}

/// What one round measured.
struct Round {
    pair: Throughput,
    long: crate::looprun::LoopRun,
    short_ticks: u64,
    short_wall_s: f64,
    inprocess: f64,
    handover: Option<Percentiles>,
    bound: Option<f64>,
    floor_error: Option<String>,
    split: Option<(Throughput, Option<u64>)>,
}

/// Runs stage 4, `rounds` times.
pub fn run(
    base: &Base<'_>,
    ticks: u64,
    rounds: u32,
    dir: &Path,
    mut tick: impl FnMut(),
) -> Result<LockstepReport> {
    // The short run keeps two simulated seconds (a scenario's trajectory may
    // start at t = 1 s, and a shorter run would not validate).
    let given = base.scenario()?;
    let period = given.timing.period_s;
    let short_ticks = (ticks / 10)
        .max((2.0 / period).ceil() as u64)
        .min(ticks / 2);
    let cpus = super::procs::child_cpus();
    let pair_cpu = Placement::choose(Mode::Lockstep, &cpus, given.runtime.cpu)
        .pair
        .and_then(|p| p.first().copied());
    let split_more = [
        "--lockstep-placement".to_string(),
        "split".to_string(),
        "--spin-us".to_string(),
        SPLIT_SPIN_US.to_string(),
    ];
    let mut done: Vec<Round> = Vec::new();
    for r in 0..rounds.max(1) {
        let rd = dir.join(format!("round{}", r + 1));
        let pair_runs = Runs {
            base,
            dir: &rd,
            more: &[],
            tag: "",
        };
        let split_runs = Runs {
            more: &split_more,
            tag: "-split",
            ..pair_runs
        };
        let split_too = cpus.len() >= 2;
        let split_first = r % 2 == 1;
        let mut split = None;
        if split_too && split_first {
            split = Some(split_runs.pair(ticks, short_ticks, &mut tick)?);
        }
        let (long, short, scen) = pair_runs.pair(ticks, short_ticks, &mut tick)?;
        if split_too && !split_first {
            split = Some(split_runs.pair(ticks, short_ticks, &mut tick)?);
        }
        let inprocess = inprocess_ticks_per_s(&scen, base.controller)?;
        // The floor is measured after the runs; its failure is its own, and
        // the throughput figures stand without it.
        let (handover, floor_error) = match pair_cpu.map(|c| handover_floor(base, c, ticks, &rd)) {
            Some(Ok(h)) => {
                tick();
                (Some(h), None)
            }
            Some(Err(e)) => (None, Some(format!("round {}: {e:#}", r + 1))),
            None => (None, None),
        };
        let bound = handover.as_ref().map(|h| {
            let t = ratio(1e9, inprocess);
            ratio(t, t + h.p50)
        });
        done.push(Round {
            pair: Throughput::of(&long, &short, inprocess),
            short_ticks: ticks_done(&short),
            short_wall_s: short.wall_s,
            long,
            inprocess,
            handover,
            bound,
            floor_error,
            split: split.map(|(l, s, _)| (Throughput::of(&l, &s, inprocess), l.files.ticks_lost())),
        });
    }
    Ok(summary(done, pair_cpu))
}

/// The report of the rounds (at least one).
fn summary(done: Vec<Round>, pair_cpu: Option<usize>) -> LockstepReport {
    let rounds: Vec<LockstepRound> = done
        .iter()
        .map(|d| LockstepRound {
            inprocess_ticks_per_s: d.inprocess,
            ratio: d.pair.ratio,
            one_cpu_bound: d.bound,
            ratio_over_bound: d.bound.and_then(|b| valid_ratio(d.pair.ratio, b)),
            split_ratio: d.split.map(|(t, _)| t.ratio),
        })
        .collect();
    let splits: Vec<Throughput> = done.iter().filter_map(|d| d.split).map(|s| s.0).collect();
    let split = (!splits.is_empty()).then(|| SplitReport {
        spin_us: SPLIT_SPIN_US,
        pair: Throughput::median(&splits),
        log_lost: sum_of(done.iter().map(|d| d.split.and_then(|s| s.1))),
    });
    let pairs: Vec<Throughput> = done.iter().map(|d| d.pair).collect();
    let log_lost = sum_of(done.iter().map(|d| d.long.files.ticks_lost()));
    let floor_error = done.iter().find_map(|d| d.floor_error.clone());
    let handover = done.iter().rev().find_map(|d| d.handover);
    let last = done.into_iter().last();
    LockstepReport {
        ticks: last.as_ref().map_or(0, |d| ticks_done(&d.long)),
        short_ticks: last.as_ref().map_or(0, |d| d.short_ticks),
        pair: Throughput::median(&pairs),
        inprocess_ticks_per_s: median(rounds.iter().map(|r| r.inprocess_ticks_per_s).collect()),
        wall_s: last
            .as_ref()
            .map_or([f64::NAN; 2], |d| [d.long.wall_s, d.short_wall_s]),
        pair_cpu,
        handover_rtt_ns: handover,
        one_cpu_bound: median_of(rounds.iter().map(|r| r.one_cpu_bound)),
        ratio_over_bound: median_of(rounds.iter().map(|r| r.ratio_over_bound)),
        floor_error,
        log_lost,
        split,
        rounds,
        usage: last.map(|d| d.long.usage).unwrap_or_default(),
    }
}
