//! `fnnpid bench`: the service measured against the floors it cannot beat, in
//! one run, with honest ratios.
//!
//! Six stages, each a module:
//!
//! 1. [`rtt`]: the lockstep loop's round trip against a bare iceoryx2
//!    ping-pong ([`ipc`]) and a Unix-socket ping-pong ([`uds`]), two processes
//!    each (the `pingpong` binary), the loop's own payloads;
//! 2. [`jitter`]: the controller's release lateness against [`cyclictest`] at
//!    the same interval, priority and CPU, sleeping only and with the spin,
//!    each with and without the CPU latency request, against cyclictest by
//!    default and with `--laptop`, interleaved over rounds; plus cyclictest
//!    on the controller's CPU while the rest of the loop runs (loaded floor);
//! 3. [`rate`]: a realtime sweep of control rates with the logger on, each
//!    rate beside cyclictest at its interval;
//! 4. [`lockstep`]: three-process lockstep ticks/s against the in-process loop,
//!    and the floor of a pair sharing one CPU (a yielding ping-pong there);
//! 5. [`compute`]: per-tick compute of each law and of the plant;
//! 6. footprint: peak RSS and shared memory of every process ([`procs`]);
//! 7. [`zenoh_hop`]: the controller's publish to a Zenoh subscriber through
//!    `fnnpid bridge` beside the iceoryx2 hop, and the loop with and without
//!    a bridge attached (interleaved A/B).
//!
//! [`output`] writes `bench.json` and `bench.md`. A stage that fails is
//! recorded in `errors` and the others still run; the exit code is then 1.
//! Every child runs under a [`procs::Guard`] with a prefix of its own.
//!
//! The measurements the stages are built from (stats, child processes, the
//! floors, the loop run, stage 1's [`rtt`] and stage 5's [`compute`]) are the
//! `probe` crate (`tools/bench/probe`), re-exported here under their old paths.

pub use probe::{
    compute, cyclictest, ipc, looprun, machine, misses, nan, oneway, procs, rtt, runfiles, stats,
    uds, variant,
};

pub mod gate;
pub mod jitter;
pub mod lockstep;
pub mod output;
pub mod rate;
pub mod zenoh_hop;

mod plan;
mod stages;

use std::cell::OnceCell;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use shared::process::Usage;
use shared::scenario::ControllerKind;
use shared::Scenario;

use self::looprun::{Base, Bins};
use self::output::BenchReport;
use self::plan::{Plan, Progress};
use self::stages::Stages;

/// Arguments of `fnnpid bench`.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Example:\n  fnnpid bench --quick --out runs/bench-quick\n  \
    fnnpid bench --out runs/bench   # full run, about 8 minutes"
)]
pub struct BenchArgs {
    /// A first look in under a minute (short runs, fewer samples).
    #[arg(long)]
    pub quick: bool,
    /// Folder for bench.json, bench.md and every run's files.
    #[arg(long, value_name = "DIR", default_value = "runs/bench")]
    pub out: PathBuf,
    /// Scenario the loop runs (its rate, length and runtime settings are overridden per stage).
    #[arg(long, value_name = "FILE", default_value = "scenarios/paper.toml")]
    pub scenario: PathBuf,
    /// Control law of the process runs.
    #[arg(long, value_enum, value_name = "KIND", default_value_t = ControllerKind::FnnPid)]
    pub controller: ControllerKind,
    /// Directory of the built binaries (plant_sim, controller, logger, fnnpid,
    /// pingpong); default: beside this executable.
    #[arg(long, value_name = "DIR")]
    pub bin_dir: Option<PathBuf>,
    /// CPU the controller and cyclictest are pinned to (default: the last one).
    #[arg(long)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority of the controller and cyclictest.
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(u8).range(1..=99))]
    pub priority: u8,
    /// Wake-up interval of the lateness comparison (µs).
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(20..=1_000_000))]
    pub interval_us: u64,
    /// Bounded spin before each release in the lateness stage's spin runs (µs; at most half the interval; the rate sweep uses `--rate-spin-us`).
    #[arg(long, default_value_t = 250)]
    pub spin_us: u64,
    /// Seconds of each lateness condition (cyclictest with and without
    /// --laptop, sleep and spin with and without the CPU latency request, the
    /// loaded floor), summed over the rounds; default 30, quick 2.
    #[arg(long, value_name = "S")]
    pub jitter_secs: Option<f64>,
    /// Interleaved rounds of the lateness conditions, of the rate sweep and
    /// of the lockstep stage (a lateness run lasts jitter-secs / rounds, a
    /// rate run rate-secs / rounds but at least the scenario's motion start
    /// plus one period of the slowest rate, a lockstep round repeats all its
    /// runs; the order is reversed every other round); default 3, quick 1.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100))]
    pub rounds: Option<u32>,
    /// Bounded spin before each release in the rate sweep (µs; at most a
    /// quarter period). Default 0: the loop sleeps, like the cyclictest it is
    /// compared with at each rate.
    #[arg(long, default_value_t = 0)]
    pub rate_spin_us: u64,
    /// Seconds of each rate of the sweep, the loop's and cyclictest's each,
    /// summed over the rounds; each run lasts at least the scenario's motion
    /// start (`trajectory.t_start_s`) plus one period of the slowest rate,
    /// however many rounds; default 10, quick 1.
    #[arg(long, value_name = "S")]
    pub rate_secs: Option<f64>,
    /// Rates of the sweep (Hz).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1000,2000,5000,10000,20000"
    )]
    pub rates: Vec<u64>,
    /// Round trips per ping-pong; default 100000, quick 10000.
    #[arg(long)]
    pub samples: Option<u64>,
    /// Ticks of the lockstep runs (at least 2 s of simulated time); default 100000, quick 30000.
    #[arg(long)]
    pub lockstep_ticks: Option<u64>,
    /// Seconds of the Zenoh bridge's hop run, and of each side of its A/B
    /// (summed over the rounds); default 20, quick 2.
    #[arg(long, value_name = "S")]
    pub bridge_secs: Option<f64>,
    /// Run only these stages (comma-separated; default: all, in the order
    /// compute, ipc, jitter, rate, lockstep, bridge). The targets of the
    /// stages left out are not evaluated. Without `compute`, `ipc` has no
    /// fallback for the plant's step when `plant_sim` reports no turnaround.
    #[arg(long, value_enum, value_delimiter = ',', value_name = "STAGE")]
    pub stages: Vec<Stage>,
    /// An earlier run's bench.json: every target figure of this run is set
    /// beside it, as a ratio, and judged against the spread of its rounds
    /// ([`gate`]); the table goes to stdout and DIR/baseline.md.
    #[arg(long, value_name = "FILE")]
    pub baseline: Option<PathBuf>,
    /// With `--baseline`: exit 1 when a figure is worse than the baseline's
    /// by more than its measured spread.
    #[arg(long, requires = "baseline")]
    pub check: bool,
    /// With `--baseline`: compare this bench.json instead of running the
    /// bench.
    #[arg(long, value_name = "FILE", requires = "baseline")]
    pub compare: Option<PathBuf>,
}

/// Runs `fnnpid bench`; writes DIR/bench.json and DIR/bench.md.
pub fn run(args: &BenchArgs) -> Result<ExitCode> {
    let baseline = match &args.baseline {
        Some(p) => Some(BenchReport::read(p).map_err(|e| Usage(format!("--baseline: {e:#}")))?),
        None => None,
    };
    if let (Some(old), Some(new)) = (&baseline, &args.compare) {
        let new = BenchReport::read(new).map_err(|e| Usage(format!("--compare: {e:#}")))?;
        return Ok(gate::verdict(old, &new, args, None));
    }
    let started = Instant::now();
    procs::catch_interrupts();
    let kind = args.controller;
    let bins = args
        .bin_dir
        .clone()
        .map_or_else(Bins::beside_current_exe, |dir| Bins { dir });
    let origin = args.scenario.display().to_string();
    // Bad input is a `Usage` error (exit 2), found before anything runs.
    let text = std::fs::read_to_string(&args.scenario)
        .map_err(|e| Usage(format!("cannot read scenario {origin}: {e}")))?;
    let scenario = Scenario::parse(&text, &origin).map_err(|e| Usage(e.to_string()))?;
    if let Some(cpu) = args.cpu {
        shared::affinity::check_cpu(cpu).map_err(|e| Usage(format!("--cpu {cpu}: {e}")))?;
    }
    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;

    let machine = machine::Machine::detect();
    let plan = Plan::of(args, machine.cores);
    // Held to the end of the run: the caller's thread gets its CPUs back.
    let _off = match procs::keep_off(plan.cpu, &shared::affinity::usable_cpus()) {
        Ok(Some(off)) => {
            shared::errln!(
                "bench: on CPU {}, off the controller's and cyclictest's CPU {} (its children start on every CPU)",
                shared::affinity::cpu_list(&off.others),
                plan.cpu
            );
            Some(off)
        }
        Ok(None) => None,
        Err(e) => {
            shared::errln!("bench: {e}; sampling from any CPU");
            None
        }
    };
    let chosen = |s: &Stage| args.stages.is_empty() || args.stages.contains(s);
    let est: Vec<(Stage, f64)> = Stage::ORDER
        .into_iter()
        .zip(plan.estimates(args.rates.len()))
        .filter(|(s, _)| chosen(s))
        .collect();
    let total: f64 = est.iter().map(|(_, e)| e).sum();
    shared::errln!(
        "bench: {} run, about {:.0} s ({:.1} min); writing {}",
        if args.quick { "quick" } else { "full" },
        total,
        total / 60.0,
        out.display()
    );
    let mut report = BenchReport {
        command: std::env::args().collect::<Vec<_>>().join(" "),
        quick: args.quick,
        started_unix_s: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
        elapsed_s: 0.0,
        scenario: origin.clone(),
        controller: kind.to_string(),
        rt_probe: machine::RtProbe::probe(args.priority),
        machine,
        rt_granted: None,
        degraded: None,
        ipc: None,
        jitter: None,
        rate: None,
        lockstep: None,
        misses: None,
        compute_ns: BTreeMap::new(),
        compute: None,
        bridge: None,
        footprint: BTreeMap::new(),
        targets: Vec::new(),
        errors: BTreeMap::new(),
    };
    let base = Base {
        bins: &bins,
        scenario_text: &text,
        origin: &origin,
        controller: kind,
    };
    let stages = Stages {
        args,
        plan: &plan,
        base: &base,
        scenario: &scenario,
        out,
        cyclictest: OnceCell::new(),
    };
    let mut progress = Progress::new(total);
    for (stage, est) in est {
        progress.stage(stage.title(), est);
        if let Err(e) = stages.run(stage, &mut report, &progress) {
            fail(&mut report, &stage.key(), e);
        }
        if checkpoint(&report, out) {
            break;
        }
    }
    let code = finish(&mut report, out, started, progress)?;
    Ok(match &baseline {
        Some(old) => gate::verdict(old, &report, args, Some(code)),
        None => code,
    })
}

/// The stages, in the order they run (`--stages` names them by [`Stage::key`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Stage {
    /// Per-tick compute of each law and the plant, in this process (run first, before any child loads the CPU).
    Compute,
    /// The loop's round trip against bare iceoryx2 and Unix sockets.
    Ipc,
    /// Wake-up lateness against cyclictest (needs cyclictest).
    Jitter,
    /// The rate sweep, each rate beside cyclictest (needs cyclictest).
    Rate,
    /// Lockstep throughput against the in-process loop, and the one-CPU floor.
    Lockstep,
    /// The Zenoh bridge: its hop, and the loop with and without it.
    Bridge,
}

impl Stage {
    /// The order of the run, that of [`Plan::estimates`].
    const ORDER: [Stage; 6] = [
        Stage::Compute,
        Stage::Ipc,
        Stage::Jitter,
        Stage::Rate,
        Stage::Lockstep,
        Stage::Bridge,
    ];

    /// What the progress bar shows.
    fn title(self) -> &'static str {
        match self {
            Stage::Compute => "per-tick compute",
            Stage::Ipc => "IPC round trip",
            Stage::Jitter => "wake-up lateness vs cyclictest",
            Stage::Rate => "rate sweep",
            Stage::Lockstep => "lockstep throughput",
            Stage::Bridge => "Zenoh bridge",
        }
    }

    /// Its key in bench.json (and `errors`): the name `--stages` takes.
    fn key(self) -> String {
        clap::ValueEnum::to_possible_value(&self)
            .map_or_else(|| format!("{self:?}"), |v| v.get_name().to_string())
    }
}

fn finish(
    report: &mut BenchReport,
    out: &Path,
    started: Instant,
    progress: Progress,
) -> Result<ExitCode> {
    progress.bar.finish_and_clear();
    if procs::check_interrupt().is_err() {
        report.errors.insert("bench".into(), "interrupted".into());
    }
    report.elapsed_s = started.elapsed().as_secs_f64();
    report.evaluate();
    report.write(out)?;
    shared::out!("{}", report.markdown());
    shared::errln!(
        "bench: wrote {} and {}",
        out.join("bench.json").display(),
        out.join("bench.md").display()
    );
    Ok(if report.errors.is_empty() {
        ExitCode::SUCCESS
    } else {
        shared::errln!(
            "bench: {} stage(s) failed: {}",
            report.errors.len(),
            report.errors.keys().cloned().collect::<Vec<_>>().join(", ")
        );
        ExitCode::FAILURE
    })
}

fn fail(report: &mut BenchReport, stage: &str, e: anyhow::Error) {
    shared::errln!("bench: {stage} failed: {e:#}");
    report.errors.insert(stage.to_string(), format!("{e:#}"));
}

/// Writes what is known so far, so an interrupted bench leaves its figures;
/// `true` when the user asked the bench to stop.
fn checkpoint(report: &BenchReport, out: &Path) -> bool {
    if let Err(e) = report.write(out) {
        shared::errln!("bench: cannot write a checkpoint: {e:#}");
    }
    procs::check_interrupt().is_err()
}
