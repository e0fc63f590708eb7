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

pub mod compute;
pub mod cyclictest;
pub mod ipc;
pub mod jitter;
pub mod lockstep;
pub mod looprun;
pub mod machine;
pub mod misses;
pub mod oneway;
pub mod output;
pub mod procs;
pub mod rate;
pub mod rtt;
pub mod runfiles;
pub mod stats;
pub mod uds;
pub mod variant;
pub mod zenoh_hop;

use std::cell::OnceCell;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use shared::process::Usage;
use shared::scenario::ControllerKind;
use shared::Scenario;

use self::looprun::{Base, Bins};
use self::output::BenchReport;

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
    /// Interleaved rounds of the lateness conditions and of the rate sweep
    /// (each run lasts jitter-secs / rounds, or rate-secs / rounds; the order
    /// is reversed every other round); default 3, quick 1.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100))]
    pub rounds: Option<u32>,
    /// Bounded spin before each release in the rate sweep (µs; at most a
    /// quarter period). Default 0: the loop sleeps, like the cyclictest it is
    /// compared with at each rate.
    #[arg(long, default_value_t = 0)]
    pub rate_spin_us: u64,
    /// Seconds of each rate of the sweep, the loop's and cyclictest's each,
    /// summed over the rounds; default 10, quick 1.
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
}

/// The resolved amounts of one bench run.
#[derive(Debug, Clone)]
struct Plan {
    jitter_secs: f64,
    rounds: u32,
    rate_secs: f64,
    samples: u64,
    lockstep_ticks: u64,
    compute_ticks: u64,
    bridge_secs: f64,
    cpu: usize,
}

impl Plan {
    fn of(a: &BenchArgs, cores: usize) -> Self {
        let q = a.quick;
        Self {
            jitter_secs: a.jitter_secs.unwrap_or(if q { 2.0 } else { 30.0 }).max(0.1),
            rounds: a.rounds.unwrap_or(if q { 1 } else { 3 }).max(1),
            rate_secs: a.rate_secs.unwrap_or(if q { 1.0 } else { 10.0 }).max(0.1),
            samples: a
                .samples
                .unwrap_or(if q { 10_000 } else { 100_000 })
                .max(100),
            lockstep_ticks: a
                .lockstep_ticks
                .unwrap_or(if q { 30_000 } else { 100_000 })
                .max(100),
            compute_ticks: if q { 2_000 } else { 20_000 },
            bridge_secs: a.bridge_secs.unwrap_or(if q { 2.0 } else { 20.0 }).max(0.5),
            cpu: a.cpu.unwrap_or(cores.saturating_sub(1)),
        }
    }

    /// Estimated seconds per stage: compute, ipc, jitter, rate, lockstep, bridge.
    fn estimates(&self, rates: usize) -> [f64; 6] {
        [
            1.0 + self.compute_ticks as f64 * 4.0 * 20e-6,
            3.0 + self.samples as f64 * 15e-6 + self.lockstep_ticks as f64 * 20e-6,
            // Seven conditions; each run's start-up, the loaded floor's more.
            7.0 * self.jitter_secs + f64::from(self.rounds) * (6.0 * 1.5 + 4.0),
            // The loop and cyclictest at each rate, each run's start-up.
            rates as f64 * (2.0 * self.rate_secs + f64::from(self.rounds) * 2.0),
            // Two runs, the in-process loop and the one-CPU ping-pong.
            2.0 + self.lockstep_ticks as f64 * 40e-6 + 2.0,
            // The hop run and two runs per round, each with its start-up.
            2.0 * self.bridge_secs + f64::from(self.rounds) * 2.0 * 3.0 + 4.0,
        ]
    }
}

/// Progress over the whole run, in estimated seconds.
struct Progress {
    bar: ProgressBar,
    base: f64,
    est: f64,
    stage_start: Instant,
}

impl Progress {
    fn new(total: f64) -> Self {
        let bar = ProgressBar::new(total.ceil() as u64);
        bar.set_style(
            ProgressStyle::with_template("{spinner} [{elapsed_precise}] {wide_bar} ~{eta} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Self {
            bar,
            base: 0.0,
            est: 0.0,
            stage_start: Instant::now(),
        }
    }

    fn stage(&mut self, name: &str, est: f64) {
        self.base += self.est;
        self.est = est;
        self.stage_start = Instant::now();
        self.bar.set_message(name.to_string());
        self.bar.set_position(self.base as u64);
    }

    fn tick(&self) {
        let done = self.stage_start.elapsed().as_secs_f64().min(self.est);
        self.bar.set_position((self.base + done) as u64);
    }
}

/// Runs `fnnpid bench`; writes DIR/bench.json and DIR/bench.md.
pub fn run(args: &BenchArgs) -> Result<ExitCode> {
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
    finish(report, out, started, progress)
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

/// What the stages of one bench run share.
struct Stages<'a> {
    args: &'a BenchArgs,
    plan: &'a Plan,
    base: &'a Base<'a>,
    scenario: &'a Scenario,
    out: &'a Path,
    /// cyclictest, found or installed when a stage first needs it.
    cyclictest: OnceCell<Result<PathBuf>>,
}

impl Stages<'_> {
    /// cyclictest; the stages that need it fail with the same message when it
    /// is missing.
    fn cyclictest(&self) -> Result<&Path> {
        self.cyclictest
            .get_or_init(|| cyclictest::ensure_installed(&self.out.join("apt-get.log")))
            .as_deref()
            .map_err(|e| anyhow::anyhow!("{e:#}"))
    }

    /// Runs `stage` and records what it measured in `report`.
    fn run(&self, stage: Stage, report: &mut BenchReport, progress: &Progress) -> Result<()> {
        let (a, plan, base, out) = (self.args, self.plan, self.base, self.out);
        let tick = || progress.tick();
        let loop_for = |seconds| looprun::LoopSettings {
            interval_us: a.interval_us,
            priority: a.priority,
            cpu: plan.cpu,
            seconds,
            rounds: plan.rounds,
        };
        match stage {
            Stage::Compute => {
                let c = compute::run(self.scenario, plan.compute_ticks)?;
                report.compute_ns = c.compute_ns.clone();
                report.compute = Some(c);
            }
            Stage::Ipc => {
                let dir = out.join("ipc");
                let r = rtt::run(
                    base,
                    plan.samples,
                    plan.lockstep_ticks,
                    plan.rounds,
                    &dir,
                    tick,
                )?;
                report
                    .footprint
                    .insert("lockstep, plant_sim + controller".into(), r.usage.clone());
                report.ipc = Some(r);
            }
            Stage::Jitter => {
                let s = jitter::JitterSettings {
                    run: loop_for(plan.jitter_secs),
                    spin_us: a.spin_us.min(a.interval_us / 2),
                    loaded_controller_cpu: other_cpu(plan.cpu, report.machine.cores),
                };
                let exe = self.cyclictest()?;
                let j = jitter::run(base, exe, s, &out.join("jitter"), tick)?;
                report.rt_granted = j.rt.clone();
                report.degraded = j.degraded.clone();
                if let Some(e) = &j.loaded_error {
                    fail(report, "jitter.loaded", anyhow::anyhow!("{e}"));
                }
                plot_jitter(&j, out);
                let run = format!(
                    "realtime {} µs, plant_sim + controller",
                    j.settings.run.interval_us
                );
                report.footprint.insert(run, j.usage.clone());
                report.jitter = Some(j);
            }
            Stage::Rate => {
                let s = rate::RateSettings {
                    rates: a.rates.clone(),
                    seconds: plan.rate_secs,
                    priority: a.priority,
                    cpu: plan.cpu,
                    spin_us: a.rate_spin_us,
                    rounds: plan.rounds,
                };
                let exe = self.cyclictest()?;
                let r = rate::run(base, exe, &s, &out.join("rate"), tick)?;
                if let Some(row) = r.rows.iter().find(|r| r.error.is_none()) {
                    let run = format!("realtime {} Hz, fnnpid run", row.hz);
                    report.footprint.insert(run, row.usage.clone());
                }
                report.misses = misses::MissCauses::merge(
                    r.rows.iter().filter_map(|x| x.misses_by_cause.as_ref()),
                );
                report.rate = Some(r);
            }
            Stage::Lockstep => {
                let dir = out.join("lockstep");
                let l = lockstep::run(base, plan.lockstep_ticks, &dir, tick)?;
                if let Some(e) = &l.floor_error {
                    fail(report, "lockstep.floor", anyhow::anyhow!("{e}"));
                }
                report
                    .footprint
                    .insert("lockstep, fnnpid run".into(), l.usage.clone());
                report.lockstep = Some(l);
            }
            Stage::Bridge => {
                let s = loop_for(plan.bridge_secs);
                report.bridge = Some(zenoh_hop::run(base, s, &out.join("bridge"), tick)?);
            }
        }
        Ok(())
    }
}

fn finish(
    mut report: BenchReport,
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

/// A CPU other than `cpu` for the loaded floor's controller (none on one core).
fn other_cpu(cpu: usize, cores: usize) -> Option<usize> {
    (0..cores.max(1)).find(|&c| c != cpu)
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

/// Draws the lateness percentile plots, like with like: the runs with the
/// CPU latency request (and the loaded floor) into
/// `DIR/lateness-percentiles.png`, those without it into
/// `DIR/lateness-percentiles-no-request.png`; a failure to draw is reported,
/// not fatal.
fn plot_jitter(j: &jitter::JitterReport, out: &Path) {
    let d = &j.distribution;
    let with: [(&str, &[(f64, f64)]); 4] = [
        ("cyclictest, request (default)", &d.cyclictest),
        ("controller, sleep only, request", &d.sleep),
        ("controller, with spin, request", &d.spin),
        ("cyclictest, request, loaded", &d.cyclictest_loaded),
    ];
    let without: [(&str, &[(f64, f64)]); 3] = [
        ("cyclictest --laptop", &d.cyclictest_laptop),
        ("controller, sleep only, no request", &d.sleep_off),
        ("controller, with spin, no request", &d.spin_off),
    ];
    for (name, all) in [
        ("lateness-percentiles.png", &with[..]),
        ("lateness-percentiles-no-request.png", &without[..]),
    ] {
        let series: Vec<(&str, &[(f64, f64)])> =
            all.iter().copied().filter(|(_, d)| !d.is_empty()).collect();
        let path = out.join(name);
        if let Err(e) = tools::report::plot_percentiles(&series, &path) {
            shared::errln!("bench: cannot draw {}: {e}", path.display());
        }
    }
}
