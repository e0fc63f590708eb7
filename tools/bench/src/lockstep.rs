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

use std::collections::BTreeMap;
use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use shared::scenario::ControllerKind;
use shared::Scenario;

use super::ipc::{self, Transport};
use super::looprun::{self, Base, LoopRun};
use super::procs::ProcUsage;
use super::stats::{ratio, Percentiles};
use super::variant::Variant;
use tools::launch::placement::Placement;
use tools::launch::Mode;

/// What stage 4 measured.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LockstepReport {
    /// Ticks of the long run.
    pub ticks: u64,
    /// Ticks of the short run whose wall time is subtracted.
    pub short_ticks: u64,
    /// `fnnpid run --mode lockstep --no-report` (plant, controller, logger), ticks per
    /// second with start-up and shut-down taken out: the difference in ticks
    /// over the difference in wall time of a long and a short run.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub ticks_per_s: f64,
    /// The long run's ticks over its whole wall time (start-up, handshake,
    /// log flush and summary included; no plots): what a user of
    /// `fnnpid run --no-report` waits for.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub whole_run_ticks_per_s: f64,
    /// The long run's steady rate from the controller: 1 s / median cycle.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub steady_ticks_per_s: f64,
    /// In-process closed loop (the same calls as `tools::sim::run`, no
    /// files, construction not timed), ticks per second.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub inprocess_ticks_per_s: f64,
    /// `ticks_per_s / inprocess_ticks_per_s`.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub ratio: f64,
    /// `whole_run_ticks_per_s / inprocess_ticks_per_s`.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub whole_run_ratio: f64,
    /// `steady_ticks_per_s / inprocess_ticks_per_s`.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub steady_ratio: f64,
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
    /// one CPU can reach here (both operands are single measurements on a
    /// noisy machine; the steady ratio can come out above it).
    pub one_cpu_bound: Option<f64>,
    /// Why the floor could not be measured (the stage's other figures stand).
    pub floor_error: Option<String>,
    /// Samples the logger lost in the long run, if reported (must be 0 in lockstep).
    pub log_lost: Option<u64>,
    /// The same runs with `--lockstep-placement split --spin-us
    /// SPLIT_SPIN_US`; `None` below two CPUs.
    pub split: Option<SplitReport>,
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
    /// Ticks per second, long − short run (as `LockstepReport::ticks_per_s`).
    #[serde(deserialize_with = "crate::nan::f64")]
    pub ticks_per_s: f64,
    /// `ticks_per_s` over the in-process ticks per second.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub ratio: f64,
    /// The long run's ticks over its whole wall time, over the in-process rate.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub whole_run_ratio: f64,
    /// The controller's median cycle as a rate, over the in-process rate.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub steady_ratio: f64,
    /// Samples the logger lost in the long run, if reported.
    pub log_lost: Option<u64>,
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

/// What the long and the short run of stage 4 share.
struct Runs<'a> {
    base: &'a Base<'a>,
    dir: &'a Path,
    /// `fnnpid run` arguments beyond the base's (the placement).
    more: &'a [String],
    /// Run folders' and scenario files' name tag.
    tag: &'a str,
}

impl Runs<'_> {
    /// One `fnnpid run --mode lockstep` of `ticks` ticks.
    fn one(&self, ticks: u64, tick: &mut dyn FnMut()) -> Result<(LoopRun, Scenario)> {
        let Runs {
            base,
            dir,
            more,
            tag,
        } = *self;
        let given = base.scenario()?;
        // The logger's buffer must hold a whole lockstep run (it never blocks the loop).
        let buffer = (ticks as usize + 1024).max(given.runtime_logger_buffer_hint());
        let variant = Variant {
            duration_s: Some(ticks as f64 * given.timing.period_s),
            runtime: vec![(
                "logger_buffer".to_string(),
                toml::Value::Integer(buffer as i64),
            )],
            ..Variant::default()
        };
        std::fs::create_dir_all(dir)?;
        let scen_path = dir.join(format!("lockstep{tag}-{ticks}.toml"));
        let text = base.apply(&variant)?;
        std::fs::write(&scen_path, &text)
            .with_context(|| format!("cannot write {}", scen_path.display()))?;
        let scen =
            Scenario::parse(&text, "lockstep variant").map_err(|e| anyhow::anyhow!("{e}"))?;
        // No plots (`--no-report`): drawing every tick is post-processing
        // that grows with the run like the loop does, and the in-process
        // figure it is compared with writes nothing at all.
        let mut extra = base.controller_args();
        extra.push("--no-report".to_string());
        extra.extend_from_slice(more);
        let run = looprun::fnnpid_run(
            base.bins,
            &looprun::RunSpec {
                scenario: &scen_path,
                mode: "lockstep",
                dir: &dir.join(format!("run{tag}-{ticks}")),
                extra: &extra,
                timeout: Duration::from_secs(300),
            },
            tick,
        )?;
        Ok((run, scen))
    }
}

/// Ticks per second, long − short run.
fn differential(long: &LoopRun, short: &LoopRun) -> f64 {
    ratio(
        ticks_done(long).saturating_sub(ticks_done(short)) as f64,
        long.wall_s - short.wall_s,
    )
}

fn ticks_done(run: &LoopRun) -> u64 {
    match run.files.rows {
        t if t > 0 => t,
        _ => run.files.timing.ticks,
    }
}

/// Runs stage 4.
pub fn run(
    base: &Base<'_>,
    ticks: u64,
    dir: &Path,
    mut tick: impl FnMut(),
) -> Result<LockstepReport> {
    // The short run keeps two simulated seconds (a scenario's trajectory may
    // start at t = 1 s, and a shorter run would not validate).
    let period = base.scenario()?.timing.period_s;
    let short_ticks = (ticks / 10)
        .max((2.0 / period).ceil() as u64)
        .min(ticks / 2);
    let runs = Runs {
        base,
        dir,
        more: &[],
        tag: "",
    };
    let (short, _) = runs.one(short_ticks, &mut tick)?;
    let (long, scen) = runs.one(ticks, &mut tick)?;
    let inprocess = inprocess_ticks_per_s(&scen, base.controller)?;
    let (n_long, n_short) = (ticks_done(&long), ticks_done(&short));
    let per_s = differential(&long, &short);
    let whole = ratio(n_long as f64, long.wall_s);
    let cycle_p50 = long.files.timing.cycle_ns.p50 as f64;
    let steady = ratio(1e9, cycle_p50);
    let pair_cpu = Placement::choose(
        Mode::Lockstep,
        &super::procs::child_cpus(),
        scen.runtime.cpu,
    )
    .pair
    .and_then(|p| p.first().copied());
    // The floor is measured after the runs; its failure is its own, and
    // the throughput figures stand without it.
    let mut floor_error = None;
    let handover = match pair_cpu {
        Some(c) => match handover_floor(base, c, ticks, dir) {
            Ok(h) => {
                tick();
                Some(h)
            }
            Err(e) => {
                floor_error = Some(format!("{e:#}"));
                None
            }
        },
        None => None,
    };
    let one_cpu_bound = handover.as_ref().map(|h| {
        let t = ratio(1e9, inprocess);
        ratio(t, t + h.p50)
    });
    let split = if super::procs::child_cpus().len() >= 2 {
        let more = [
            "--lockstep-placement".to_string(),
            "split".to_string(),
            "--spin-us".to_string(),
            SPLIT_SPIN_US.to_string(),
        ];
        let runs = Runs {
            base,
            dir,
            more: &more,
            tag: "-split",
        };
        let (short, _) = runs.one(short_ticks, &mut tick)?;
        let (long, _) = runs.one(ticks, &mut tick)?;
        let per_s = differential(&long, &short);
        Some(SplitReport {
            spin_us: SPLIT_SPIN_US,
            ticks_per_s: per_s,
            ratio: ratio(per_s, inprocess),
            whole_run_ratio: ratio(ratio(ticks_done(&long) as f64, long.wall_s), inprocess),
            steady_ratio: ratio(ratio(1e9, long.files.timing.cycle_ns.p50 as f64), inprocess),
            log_lost: long.files.ticks_lost(),
        })
    } else {
        None
    };
    Ok(LockstepReport {
        split,
        ticks: n_long,
        short_ticks: n_short,
        ticks_per_s: per_s,
        whole_run_ticks_per_s: whole,
        steady_ticks_per_s: steady,
        inprocess_ticks_per_s: inprocess,
        ratio: ratio(per_s, inprocess),
        whole_run_ratio: ratio(whole, inprocess),
        steady_ratio: ratio(steady, inprocess),
        wall_s: [long.wall_s, short.wall_s],
        pair_cpu,
        handover_rtt_ns: handover,
        one_cpu_bound,
        floor_error,
        log_lost: long.files.ticks_lost(),
        usage: long.usage,
    })
}

/// The hand-over floor on CPU `cpu`: `pingpong` iceoryx2 peers pinned there,
/// yielding between polls; up to 100 000 round trips.
fn handover_floor(base: &Base<'_>, cpu: usize, ticks: u64, dir: &Path) -> Result<Percentiles> {
    let pingpong = base.bins.get("pingpong")?;
    let samples = (ticks / 2).clamp(1_000, 100_000);
    let peer = ["--cpu".to_string(), cpu.to_string(), "--yield".to_string()];
    ipc::measure(
        &pingpong,
        Transport::Iceoryx2,
        samples,
        samples / 10,
        dir,
        &peer,
    )
}

/// Logger buffer default, read from the scenario where the field exists.
trait LoggerBufferHint {
    fn runtime_logger_buffer_hint(&self) -> usize;
}

impl LoggerBufferHint for Scenario {
    fn runtime_logger_buffer_hint(&self) -> usize {
        toml::Value::try_from(&self.runtime)
            .ok()
            .and_then(|v| v.get("logger_buffer").and_then(toml::Value::as_integer))
            .map_or(0, |v| v as usize)
    }
}
