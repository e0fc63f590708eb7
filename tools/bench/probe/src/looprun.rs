//! The loop itself, as the bench runs it: `plant_sim` and `controller` as two
//! processes under a fresh prefix (lockstep round trip, realtime lateness), or
//! `fnnpid run` with the logger (rate sweep, lockstep throughput).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use shared::scenario::ControllerKind;
use shared::Scenario;

use super::procs::{self, Guard, ProcUsage};
use super::runfiles::RunFiles;
use super::variant::Variant;

/// Where the bench finds the project's binaries.
#[derive(Debug, Clone)]
pub struct Bins {
    /// Directory holding `plant_sim`, `controller`, `logger`, `fnnpid`, `pingpong`.
    pub dir: PathBuf,
}

impl Bins {
    /// Path of binary `name`, failing with a hint if it is not built.
    pub fn get(&self, name: &str) -> Result<PathBuf> {
        let p = self.dir.join(name);
        if p.is_file() {
            Ok(p)
        } else {
            anyhow::bail!(
                "`{name}` not found in {} (build it: `cargo build --release --workspace`, \
                 or pass --bin-dir)",
                self.dir.display()
            )
        }
    }

    /// The directory of the running executable (or its parent for a test
    /// binary in `deps/`).
    pub fn beside_current_exe() -> Self {
        let exe = std::env::current_exe().unwrap_or_default();
        let mut dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
        if dir.file_name().is_some_and(|n| n == "deps") {
            dir.pop();
        }
        Self { dir }
    }
}

/// The realtime loop a stage runs: its rate, priority, CPU and length.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct LoopSettings {
    /// Control period, and cyclictest's wake-up interval (µs).
    pub interval_us: u64,
    /// SCHED_FIFO priority of the controller (and of cyclictest).
    pub priority: u8,
    /// CPU of the controller (and of cyclictest).
    pub cpu: usize,
    /// Seconds of each of the stage's conditions, summed over the rounds.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub seconds: f64,
    /// Interleaved rounds; each run lasts `seconds / rounds`.
    pub rounds: u32,
}

impl LoopSettings {
    /// The scenario variant of one realtime run of `duration_s` on `cpu`,
    /// spinning `spin_us` before each release, with or without the CPU
    /// latency request.
    pub fn variant(&self, duration_s: f64, cpu: usize, spin_us: u64, request: bool) -> Variant {
        Variant::timing_run(
            self.interval_us as f64 * 1e-6,
            duration_s,
            self.priority,
            cpu,
            spin_us,
            request,
        )
    }
}

/// What every stage that runs the loop starts from: the built binaries, the
/// user's scenario and the control law of the process runs.
#[derive(Debug, Clone, Copy)]
pub struct Base<'a> {
    /// The built binaries.
    pub bins: &'a Bins,
    /// The scenario file's text.
    pub scenario_text: &'a str,
    /// Where the scenario came from (for its errors).
    pub origin: &'a str,
    /// The control law (`--controller`).
    pub controller: ControllerKind,
}

impl Base<'_> {
    /// `--controller KIND`, for `controller` and `fnnpid run`.
    pub fn controller_args(&self) -> Vec<String> {
        vec!["--controller".to_string(), self.controller.to_string()]
    }

    /// The scenario as given.
    pub fn scenario(&self) -> Result<Scenario> {
        Scenario::parse(self.scenario_text, self.origin).map_err(|e| anyhow::anyhow!("{e}"))
    }

    /// The scenario with `variant` written over it, validated.
    pub fn apply(&self, variant: &Variant) -> Result<String> {
        variant.apply(self.scenario_text, self.origin)
    }

    /// Writes the scenario with `variant` written over it to `path`.
    pub fn write(&self, variant: &Variant, path: &Path) -> Result<()> {
        variant.write(self.scenario_text, self.origin, path)
    }
}

/// How long a timing run of `seconds` may take before it is stopped (its
/// start-up and a machine several times slower than planned included).
pub fn run_timeout(seconds: f64) -> Duration {
    Duration::from_secs_f64(seconds * 3.0 + 60.0)
}

/// What a loop run left behind.
#[derive(Debug, Clone)]
pub struct LoopRun {
    /// The controller's `timing.json` (or `summary.json` of `fnnpid run`).
    pub files: RunFiles,
    /// CPU time and memory of each process, by command name.
    pub usage: BTreeMap<String, ProcUsage>,
    /// Wall-clock time from the first spawn to the last exit (s).
    pub wall_s: f64,
    /// The run folder.
    pub dir: PathBuf,
}

fn merge(into: &mut BTreeMap<String, ProcUsage>, g: &Guard) {
    for (k, v) in g.usage() {
        into.insert(k, v);
    }
}

/// Runs `plant_sim` and `controller` alone (no logger) in `mode` on
/// `scenario`, under `prefix` (a fresh one, [`procs::unique_prefix`], or that
/// of an observer started beforehand, such as a bridge); the controller
/// writes into `dir`.
#[allow(clippy::too_many_arguments)]
pub fn plant_and_controller(
    bins: &Bins,
    scenario: &Path,
    mode: &str,
    controller_args: &[String],
    dir: &Path,
    timeout: Duration,
    mut tick: impl FnMut(),
    prefix: &str,
) -> Result<LoopRun> {
    std::fs::create_dir_all(dir)?;
    let start = Instant::now();
    let mut plant = Command::new(bins.get("plant_sim")?);
    plant
        .arg("--scenario")
        .arg(scenario)
        .args(["--prefix", prefix, "--mode", mode]);
    let mut plant = Guard::spawn("plant_sim", &mut plant, Some(&dir.join("plant_sim.log")))?;
    let mut ctrl = Command::new(bins.get("controller")?);
    ctrl.arg("--scenario")
        .arg(scenario)
        .args(["--prefix", prefix, "--mode", mode])
        .args(controller_args)
        .arg("--out")
        .arg(dir);
    let mut ctrl = Guard::spawn("controller", &mut ctrl, Some(&dir.join("controller.log")))?;
    ctrl.wait_ok(timeout, || {
        plant.sample();
        tick();
    })
    .with_context(|| {
        format!(
            "controller ({mode}) failed; see {}",
            dir.join("controller.log").display()
        )
    })?;
    // The plant ends when its peer leaves or its run is over; give it a moment.
    let _ = plant.wait(Duration::from_secs(3), Duration::from_millis(10), || {});
    let wall_s = start.elapsed().as_secs_f64();
    let mut usage = BTreeMap::new();
    merge(&mut usage, &plant);
    merge(&mut usage, &ctrl);
    drop(plant);
    Ok(LoopRun {
        files: RunFiles::timing_json(&dir.join(runfolder::TIMING_FILE))?,
        usage,
        wall_s,
        dir: dir.to_path_buf(),
    })
}

/// One `fnnpid run --scenario F --mode M --out DIR` of the bench.
#[derive(Debug, Clone, Copy)]
pub struct RunSpec<'a> {
    /// The scenario file (`--scenario`).
    pub scenario: &'a Path,
    /// `--mode`.
    pub mode: &'a str,
    /// The run folder (`--out`); the launcher's output goes to
    /// [`fnnpid_run_log`] of it.
    pub dir: &'a Path,
    /// More arguments of `fnnpid run` (e.g. `--controller KIND`).
    pub extra: &'a [String],
    /// How long the whole run may take.
    pub timeout: Duration,
}

/// Runs `run` (three processes, logger on) and reads its `summary.json`.
pub fn fnnpid_run(bins: &Bins, run: &RunSpec<'_>, tick: impl FnMut()) -> Result<LoopRun> {
    fnnpid_run_with(bins, run, tick, |_| Ok(())).map(|(r, ())| r)
}

/// [`fnnpid_run`], calling `during` with the running launcher's guard once
/// it is started (for a measurement taken beside the loop); the run is then
/// waited for as usual. If `during` fails, the run is killed.
pub fn fnnpid_run_with<T>(
    bins: &Bins,
    run: &RunSpec<'_>,
    tick: impl FnMut(),
    during: impl FnOnce(&mut Guard) -> Result<T>,
) -> Result<(LoopRun, T)> {
    let RunSpec {
        scenario,
        mode,
        dir,
        extra,
        timeout,
    } = *run;
    if let Some(parent) = dir.parent() {
        std::fs::create_dir_all(parent)?;
    }
    let log = fnnpid_run_log(dir);
    let start = Instant::now();
    let mut cmd = Command::new(bins.get("fnnpid")?);
    let prefix = procs::unique_prefix("run");
    cmd.arg("run")
        .arg("--scenario")
        .arg(scenario)
        .args(["--mode", mode, "--prefix", &prefix])
        .args(extra)
        .arg("--out")
        .arg(dir);
    let mut g = Guard::spawn("fnnpid run", &mut cmd, Some(&log))?;
    let beside = during(&mut g)?;
    let left = timeout.saturating_sub(start.elapsed());
    g.wait_ok(left, tick)
        .with_context(|| format!("`fnnpid run --mode {mode}` failed; see {}", log.display()))?;
    let wall_s = start.elapsed().as_secs_f64();
    let mut usage = BTreeMap::new();
    merge(&mut usage, &g);
    Ok((
        LoopRun {
            files: RunFiles::summary_json(&dir.join(runfolder::SUMMARY_FILE))?,
            usage,
            wall_s,
            dir: dir.to_path_buf(),
        },
        beside,
    ))
}

/// Waits until the text file `path` has a line containing every one of
/// `needles` (a child's log), or `timeout` passes or `g`'s child ends;
/// `true` if the line was seen.
pub fn wait_for_line(g: &mut Guard, path: &Path, needles: &[&str], timeout: Duration) -> bool {
    let start = Instant::now();
    while start.elapsed() < timeout && !g.has_exited() && procs::check_interrupt().is_ok() {
        g.sample();
        if let Ok(text) = std::fs::read_to_string(path) {
            if text.lines().any(|l| needles.iter().all(|n| l.contains(n))) {
                return true;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// The log file [`fnnpid_run`] writes for run folder `dir`.
pub fn fnnpid_run_log(dir: &Path) -> PathBuf {
    dir.with_extension("log")
}

/// Waits until a process named `comm` runs under `g` (sampling `/proc`), or
/// fails after `timeout` or if `g`'s child has ended.
pub fn wait_for_process(g: &mut Guard, comm: &str, timeout: Duration) -> Result<()> {
    let start = Instant::now();
    loop {
        g.sample();
        if g.running().contains(comm) {
            return Ok(());
        }
        procs::check_interrupt()?;
        if g.has_exited() {
            anyhow::bail!("{} ended before a `{comm}` process ran", g.name());
        }
        if start.elapsed() > timeout {
            anyhow::bail!(
                "no `{comm}` process under {} after {:.0} s",
                g.name(),
                timeout.as_secs_f64()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
