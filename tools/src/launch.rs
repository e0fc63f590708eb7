//! `fnnpid run`: start logger, plant and controller as children, watch them,
//! stop them, reap them, and write the run's `summary.json`.
//!
//! The plant is `plant_sim`, or with `--plant PROGRAM` any program that keeps
//! the plant side of the contract (a hardware I/O process such as
//! `hwio_template` or `python/plant.py`; the arguments it gets and what it must
//! do are in docs/HARDWARE.md, "Under `fnnpid run`").
//!
//! Order of events:
//!
//! 1. check the input (scenario, prefix, `--plant` program, binaries, run
//!    folder): bad input exits with code 2 before anything starts;
//! 2. remove the stale iceoryx2 resources of dead nodes ([`cleanup`]);
//! 3. start the logger and wait until its subscriptions exist (so it sees
//!    tick 0), then the plant and the controller, all in one process group with
//!    `PR_SET_PDEATHSIG` ([`child`]): none outlives the launcher;
//! 4. show progress (tick rate, misses) from its own telemetry subscription;
//! 5. on the end of the run, a failing child, or SIGINT/SIGTERM ([`stop`]):
//!    SIGTERM to the controller and the plant, then to the logger (which drains
//!    and flushes; unless interrupted it first gets a moment to end by itself,
//!    which it does on the controller's last tick or safe stop), SIGKILL after
//!    a grace period, and reap every child;
//! 6. merge metrics, the controller's `timing.json` and the logger's `log.json`
//!    into `summary.json` ([`summary`]) and print a table.
//!
//! Exit codes: 0 success, 1 a child failed (its error and stderr tail are
//! shown), 2 bad input, 130 interrupted.

pub mod child;
pub mod cleanup;
pub mod placement;
pub mod stop;
pub mod summary;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use iceoryx2::port::subscriber::Subscriber;
use indicatif::{ProgressBar, ProgressStyle};
use shared::msg::Telemetry;
use shared::scenario::ControllerKind;
use shared::services::{self, Service};
use shared::Scenario;

use crate::results::kind_name;
use crate::runfolder::RunFolder;
use child::{describe, ChildProc, Line};

/// How the plant and the controller keep time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// The plant steps when the command of its tick arrives: simulated time,
    /// bit-identical to `fnnpid sim` with `plant_sim`.
    Lockstep,
    /// The controller runs on absolute CLOCK_MONOTONIC deadlines; the plant on
    /// its own fixed-rate loop.
    Realtime,
    /// The plant (device) owns the clock; the controller releases on each new
    /// state. `plant_sim` runs its realtime loop for it.
    Triggered,
}

impl Mode {
    /// The name passed to the children's `--mode`.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
            Mode::Triggered => "triggered",
        }
    }

    /// The `--mode` of `plant_sim`, which has no triggered mode: its realtime
    /// loop publishes on its own clock, which is what a triggered controller
    /// follows.
    pub fn plant_sim_mode(self) -> Mode {
        match self {
            Mode::Triggered => Mode::Realtime,
            m => m,
        }
    }
}

/// Arguments of `fnnpid run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML).
    #[arg(long)]
    pub scenario: PathBuf,
    /// How time is kept.
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: Mode,
    /// Run folder to write (created; must be empty or an earlier run folder).
    #[arg(long)]
    pub out: PathBuf,
    /// Control law, overriding the scenario's `controller.kind`
    /// (none, pid, fuzzy-pid, fnn-pid).
    #[arg(long, value_parser = parse_kind)]
    pub controller: Option<ControllerKind>,
    /// Service prefix of the run (default: `fnnpid-<pid>-<random>`).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Also print what the children write to stdout.
    #[arg(long)]
    pub verbose: bool,
    /// Do not render the plots and `report.md` into `<out>/report/` at the end.
    #[arg(long)]
    pub no_report: bool,
    /// Plant or hardware I/O program to run instead of `plant_sim` (a path, or
    /// a name looked up on PATH). It gets `--scenario S --prefix P --mode M
    /// --wait-subscribers 2` (docs/HARDWARE.md).
    #[arg(long, value_name = "PROGRAM")]
    pub plant: Option<PathBuf>,
    /// An argument for the `--plant` program, put before the standard ones
    /// (repeat it: `--plant python3 --plant-arg python/plant.py`).
    #[arg(
        long = "plant-arg",
        value_name = "ARG",
        requires = "plant",
        allow_hyphen_values = true
    )]
    pub plant_args: Vec<String>,
}

/// Parses a controller kind by its scenario-file name (`fnn-pid`, …).
pub fn parse_kind(s: &str) -> Result<ControllerKind, String> {
    serde_json::from_value(serde_json::Value::String(s.to_string()))
        .map_err(|_| format!("unknown controller `{s}` (none, pid, fuzzy-pid, fnn-pid)"))
}

/// Files a run writes into its folder; an earlier run's are replaced.
pub const RUN_FILES: &[&str] = &[
    "scenario.toml",
    "ticks.csv",
    "telemetry.csv",
    "gaps.csv",
    "log.json",
    "timing.json",
    "summary.json",
    "timing.hlog",
    "lateness.hlog",
];

/// Bad input: reported with exit code 2, nothing started.
#[derive(Debug)]
struct BadInput(String);

/// The plant process of a run.
struct PlantProgram {
    /// `plant_sim` next to fnnpid, or the `--plant` program (resolved).
    exe: PathBuf,
    /// Given by `--plant`.
    external: bool,
    /// `--plant-arg`s, before the standard arguments.
    args: Vec<String>,
}

impl PlantProgram {
    /// Its role name in messages (`[plant] …`, `plant failed …`).
    fn name(&self) -> &'static str {
        if self.external {
            "plant"
        } else {
            "plant_sim"
        }
    }

    /// The `--mode` it gets.
    fn mode(&self, mode: Mode) -> Mode {
        if self.external {
            mode
        } else {
            mode.plant_sim_mode()
        }
    }
}

/// Everything checked before a process starts.
struct Plan {
    scenario: Scenario,
    name: String,
    scenario_file: PathBuf,
    kind: ControllerKind,
    prefix: String,
    out: PathBuf,
    bin_dir: PathBuf,
    plant: PlantProgram,
}

/// Grace period for a child to stop after SIGTERM.
const STOP_GRACE: Duration = Duration::from_secs(5);
/// How long the logger may take to drain after the loop ended.
const LOGGER_DRAIN: Duration = Duration::from_secs(10);
/// How long the logger may take to set up its subscriptions.
const LOGGER_READY: Duration = Duration::from_secs(20);
/// How long the logger may take to end by itself once the loop stopped
/// without an interrupt (it ends on the last tick, or after its safe-stop
/// grace), before it is told to.
const LOGGER_FINISH: Duration = Duration::from_millis(crate::logger::SAFE_STOP_GRACE_MS + 2500);
/// How long an external plant may take to exit by itself after the controller
/// completed (its last command carries FINAL) before it gets SIGTERM.
const PLANT_EXIT: Duration = Duration::from_secs(5);

/// Runs the three processes; returns the process exit code.
pub fn run(args: &RunArgs) -> Result<ExitCode> {
    let plan = match plan(args) {
        Ok(p) => p,
        Err(BadInput(msg)) => {
            eprintln!("fnnpid run: {msg}");
            return Ok(ExitCode::from(2));
        }
    };
    stop::install();
    if !args.verbose {
        iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    }
    match cleanup::remove_dead_nodes(iceoryx2::config::Config::global_config()) {
        Ok(c) if c.removed + c.failed > 0 => eprintln!(
            "fnnpid run: removed the stale resources of {} dead iceoryx2 node(s){}",
            c.removed,
            if c.failed > 0 {
                format!(", {} could not be removed", c.failed)
            } else {
                String::new()
            }
        ),
        Ok(_) => {}
        Err(e) => eprintln!("fnnpid run: warning: {e}"),
    }
    let mut loop_time = None;
    let outcome = supervise(args, &plan, &mut loop_time)?;
    let summary = summary::write(&plan.out, &plan.name, &plan.scenario, args.mode)
        .context("writing summary.json");
    match &summary {
        Ok(s) => {
            summary::print_table(s, &plan.out);
            if let Some(d) = loop_time {
                let secs = d.as_secs_f64();
                println!(
                    "wall time      {secs:.3} s for {} ticks: {:.0} ticks/s (process start-up included)",
                    s.ticks,
                    s.ticks as f64 / secs.max(1e-9)
                );
            }
        }
        Err(e) => eprintln!("fnnpid run: {e:#}"),
    }
    if !args.no_report && summary.is_ok() {
        if let Err(e) = render_report(&plan.out) {
            eprintln!("fnnpid run: report not rendered: {e:#}");
        }
    }
    Ok(match outcome {
        Outcome::Done if summary.is_ok() => ExitCode::SUCCESS,
        Outcome::Done => ExitCode::FAILURE,
        Outcome::Failed(msg) => {
            eprintln!("fnnpid run: {msg}");
            ExitCode::FAILURE
        }
        Outcome::Interrupted => {
            eprintln!("fnnpid run: interrupted; children stopped, logs flushed");
            ExitCode::from(130)
        }
    })
}

/// Renders the run's plots and `report.md` into `<out>/report/`, as
/// `fnnpid report <out> --out <out>/report` does.
fn render_report(out: &Path) -> Result<()> {
    let runs = crate::report::load_runs(&[out.to_path_buf()])?;
    let dir = out.join("report");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let done = crate::report::render(&runs, &dir)?;
    println!(
        "report         {} ({} figures)",
        done.markdown.display(),
        done.figures.len()
    );
    Ok(())
}

fn plan(args: &RunArgs) -> Result<Plan, BadInput> {
    let shown = args.scenario.display().to_string();
    let scenario = Scenario::load(&args.scenario).map_err(|e| BadInput(e.to_string()))?;
    let kind = args.controller.unwrap_or(scenario.controller.kind);
    // The override goes into the scenario as run, as `fnnpid sim` does.
    let mut spec = scenario.spec().clone();
    spec.controller.kind = kind;
    let scenario = Scenario::from_spec(spec, &shown).map_err(|e| BadInput(e.to_string()))?;
    controller::Controller::new(&scenario, kind)
        .map_err(|e| BadInput(format!("scenario `{shown}`: {e}")))?;
    let name = if scenario.name.is_empty() {
        args.scenario
            .file_stem()
            .map_or_else(String::new, |s| s.to_string_lossy().into_owned())
    } else {
        scenario.name.clone()
    };
    let prefix = match &args.prefix {
        Some(p) => p.clone(),
        None => unique_prefix(),
    };
    services::validate_prefix(&prefix).map_err(BadInput)?;
    let external = match &args.plant {
        Some(p) => Some(resolve_program(p).map_err(|why| {
            BadInput(format!(
                "--plant `{}`: {why}; give the path of an executable (docs/HARDWARE.md)",
                p.display()
            ))
        })?),
        None => None,
    };
    let bin_dir = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .ok_or_else(|| BadInput("cannot locate the fnnpid executable".into()))?;
    let needed: &[&str] = if external.is_some() {
        &["logger", "controller"]
    } else {
        &["logger", "plant_sim", "controller"]
    };
    for b in needed {
        if !bin_dir.join(b).is_file() {
            return Err(BadInput(format!(
                "`{b}` not found next to fnnpid in {} (build all binaries: `cargo build --workspace --release`)",
                bin_dir.display()
            )));
        }
    }
    let out = prepare_out(&args.out)?;
    RunFolder::create(&out)
        .and_then(|f| f.write_scenario(&scenario))
        .map_err(|e| BadInput(e.to_string()))?;
    let scenario_file = out.join(crate::runfolder::SCENARIO_FILE);
    let plant = match external {
        Some(exe) => PlantProgram {
            exe,
            external: true,
            args: args.plant_args.clone(),
        },
        None => PlantProgram {
            exe: bin_dir.join("plant_sim"),
            external: false,
            args: Vec::new(),
        },
    };
    Ok(Plan {
        scenario,
        name,
        scenario_file,
        kind,
        prefix,
        out,
        bin_dir,
        plant,
    })
}

/// The absolute path of the program `p` names: a path (with a `/`) to an
/// executable file, or a bare name found on `PATH`; else why not.
fn resolve_program(p: &Path) -> Result<PathBuf, String> {
    use std::os::unix::fs::PermissionsExt;
    let executable = |c: &Path| {
        c.metadata()
            .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    };
    let bare = p.components().count() == 1 && !p.as_os_str().to_string_lossy().contains('/');
    if bare {
        let path = std::env::var_os("PATH").unwrap_or_default();
        return std::env::split_paths(&path)
            .map(|d| d.join(p))
            .find(|c| executable(c))
            .ok_or_else(|| "not found on PATH".to_string());
    }
    match p.metadata() {
        Err(e) => Err(format!("{e}")),
        Ok(m) if !m.is_file() => Err("not a file".to_string()),
        Ok(_) if !executable(p) => Err("not executable (chmod +x it)".to_string()),
        Ok(_) => std::fs::canonicalize(p).map_err(|e| e.to_string()),
    }
}

/// Creates the run folder, or checks that an existing one is empty or an
/// earlier run folder (whose run files are then removed).
fn prepare_out(out: &Path) -> Result<PathBuf, BadInput> {
    let shown = out.display();
    if out.exists() && !out.is_dir() {
        return Err(BadInput(format!(
            "run folder `{shown}` exists and is not a directory"
        )));
    }
    RunFolder::create(out).map_err(|e| BadInput(e.to_string()))?;
    let entries: Vec<_> = std::fs::read_dir(out)
        .map_err(|e| BadInput(format!("cannot read run folder `{shown}`: {e}")))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if !entries.is_empty() && !entries.iter().any(|e| e == "scenario.toml") {
        return Err(BadInput(format!(
            "run folder `{shown}` is not empty and not a run folder; give an empty or new directory"
        )));
    }
    for f in RUN_FILES {
        let p = out.join(f);
        if p.is_file() {
            std::fs::remove_file(&p)
                .map_err(|e| BadInput(format!("cannot replace `{}`: {e}", p.display())))?;
        }
    }
    std::fs::canonicalize(out).map_err(|e| BadInput(format!("run folder `{shown}`: {e}")))
}

/// `fnnpid-<pid>-<random>`: no two runs on a machine share it.
pub fn unique_prefix() -> String {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0),
    );
    format!("fnnpid-{}-{:08x}", std::process::id(), h.finish() as u32)
}

enum Outcome {
    Done,
    Failed(String),
    Interrupted,
}

/// The children of one run.
struct Children {
    logger: ChildProc,
    plant: Option<ChildProc>,
    controller: Option<ChildProc>,
}

impl Children {
    fn all(&mut self) -> impl Iterator<Item = &mut ChildProc> {
        std::iter::once(&mut self.logger)
            .chain(self.plant.as_mut())
            .chain(self.controller.as_mut())
    }

    /// Stops the loop first, then the logger, so it drains the last samples.
    /// The logger first gets `logger_finish` to end by itself (zero: it is
    /// told at once, as on an interrupt).
    fn stop_all(&mut self, logger_finish: Duration) {
        for c in [self.controller.as_mut(), self.plant.as_mut()]
            .into_iter()
            .flatten()
        {
            c.signal(libc::SIGTERM);
        }
        for c in [self.controller.as_mut(), self.plant.as_mut()]
            .into_iter()
            .flatten()
        {
            c.wait_or_kill(STOP_GRACE);
        }
        let by = Instant::now() + logger_finish;
        while self.logger.poll().is_none() && Instant::now() < by {
            std::thread::sleep(Duration::from_millis(10));
        }
        self.logger.signal(libc::SIGTERM);
        self.logger.wait_or_kill(LOGGER_DRAIN);
    }
}

/// `--scenario S --prefix P --mode M`, plus `--out DIR` when `with_out`.
fn child_args(plan: &Plan, mode: Mode, with_out: bool) -> Vec<String> {
    let mut a = vec![
        "--scenario".to_string(),
        plan.scenario_file.display().to_string(),
        "--prefix".to_string(),
        plan.prefix.clone(),
        "--mode".to_string(),
        mode.as_str().to_string(),
    ];
    if with_out {
        a.push("--out".to_string());
        a.push(plan.out.display().to_string());
    }
    a
}

/// Starts, watches and stops the children; `loop_time` receives the time from
/// the plant's start to the end of plant and controller.
fn supervise(args: &RunArgs, plan: &Plan, loop_time: &mut Option<Duration>) -> Result<Outcome> {
    let (tx, rx) = mpsc::channel::<Line>();
    let place = placement::Placement::choose(
        args.mode,
        &placement::usable_cpus(),
        plan.scenario.runtime.cpu,
    );
    if let Some(line) = place.describe() {
        eprintln!("fnnpid run: {line}");
    }
    if let Some(o) = &place.others {
        placement::pin_self(o);
    }
    let spawn = |name: &'static str, extra: &[String], pgid: i32| -> Result<ChildProc> {
        let mut a = child_args(plan, args.mode, true);
        a.extend_from_slice(extra);
        let cpus = if name == "logger" {
            place.others.as_deref()
        } else {
            place.pair.as_deref()
        };
        ChildProc::spawn_on(name, &plan.bin_dir.join(name), &a, pgid, tx.clone(), cpus)
            .with_context(|| format!("cannot start `{name}`"))
    };
    // The plant writes no files; it starts once the controller and the logger
    // subscribe to its state.
    let spawn_plant = |pgid: i32| -> Result<ChildProc> {
        let p = &plan.plant;
        let mut a = p.args.clone();
        a.extend(child_args(plan, p.mode(args.mode), false));
        a.extend(["--wait-subscribers".to_string(), "2".to_string()]);
        ChildProc::spawn_on(
            p.name(),
            &p.exe,
            &a,
            pgid,
            tx.clone(),
            place.pair.as_deref(),
        )
        .with_context(|| format!("cannot start `{}`", p.exe.display()))
    };
    eprintln!(
        "fnnpid run: {} ({} mode, {} ticks, controller {}), prefix {}, folder {}",
        plan.scenario_file.display(),
        args.mode.as_str(),
        plan.scenario.ticks(),
        kind_name(plan.kind),
        plan.prefix,
        plan.out.display()
    );
    if plan.plant.external {
        eprintln!(
            "fnnpid run: plant {} --mode {}",
            plan.plant.exe.display(),
            plan.plant.mode(args.mode).as_str()
        );
    }

    // 1. The logger, and wait until it is subscribed.
    let logger = spawn("logger", &[], 0)?;
    let pgid = logger.pid();
    let mut kids = Children {
        logger,
        plant: None,
        controller: None,
    };
    let ready_by = Instant::now() + LOGGER_READY;
    let mut ready = false;
    while !ready && Instant::now() < ready_by {
        if stop::requested() {
            kids.stop_all(Duration::ZERO);
            return Ok(Outcome::Interrupted);
        }
        if let Some(status) = kids.logger.poll() {
            kids.logger.join_readers();
            return Ok(Outcome::Failed(failure(&kids.logger, status)));
        }
        match rx.recv_timeout(Duration::from_millis(20)) {
            Ok(l) if l.child == "logger" && !l.stderr && l.text.starts_with("logger: ready") => {
                ready = true;
            }
            Ok(l) => show(None, &l, args.verbose),
            Err(_) => {}
        }
    }
    if !ready {
        kids.stop_all(Duration::ZERO);
        return Ok(Outcome::Failed(format!(
            "the logger did not get ready within {LOGGER_READY:?}"
        )));
    }

    // 2. Plant and controller (the progress subscription first, so no port
    // joins while the loop runs).
    let progress = Progress::new(plan, args.mode);
    let loop_start = Instant::now();
    kids.plant = Some(spawn_plant(pgid)?);
    let ctrl_extra = ["--controller".to_string(), kind_name(plan.kind).to_string()];
    kids.controller = Some(spawn("controller", &ctrl_extra, pgid)?);

    // 3. Watch.
    let plant_name = plan.plant.name();
    let mut loop_done_at: Option<Instant> = None;
    // When the controller completed, and when the plant, still running then,
    // was told to stop (its exit status is then not held against it).
    let mut controller_done_at: Option<Instant> = None;
    let mut plant_told: Option<Instant> = None;
    let outcome = loop {
        while let Ok(l) = rx.try_recv() {
            show(progress.bar.as_ref(), &l, args.verbose);
        }
        progress.update();
        if stop::requested() {
            break Outcome::Interrupted;
        }
        let mut failed = None;
        for c in kids.all() {
            if let Some(status) = c.poll() {
                if !status.success() && !excused(c.name, plant_told) {
                    failed = Some(c.name);
                }
            }
        }
        if let Some(name) = failed {
            if let Some(c) = kids.all().find(|c| c.name == name) {
                if let Some(status) = c.poll() {
                    c.join_readers();
                    break Outcome::Failed(failure(c, status));
                }
            }
        }
        let controller_ok = kids
            .controller
            .as_mut()
            .and_then(ChildProc::poll)
            .is_some_and(|s| s.success());
        if let Some(plant) = kids.plant.as_mut().filter(|_| controller_ok) {
            if plant.poll().is_none() {
                let since = *controller_done_at.get_or_insert_with(Instant::now);
                match plant_told {
                    None if since.elapsed() > PLANT_EXIT => {
                        note(
                            progress.bar.as_ref(),
                            &format!(
                                "fnnpid run: warning: `{plant_name}` did not exit within {PLANT_EXIT:?} \
                                 of the controller's FINAL command; sending SIGTERM"
                            ),
                        );
                        plant.signal(libc::SIGTERM);
                        plant_told = Some(Instant::now());
                    }
                    Some(t) if t.elapsed() > STOP_GRACE => plant.signal(libc::SIGKILL),
                    _ => {}
                }
            }
        }
        let loop_done = kids.plant.as_mut().is_some_and(|c| c.poll().is_some())
            && kids.controller.as_mut().is_some_and(|c| c.poll().is_some());
        if loop_done && kids.logger.poll().is_some() {
            loop_time.get_or_insert_with(|| loop_start.elapsed());
            break Outcome::Done;
        }
        if loop_done {
            let since = *loop_done_at.get_or_insert_with(|| {
                *loop_time = Some(loop_start.elapsed());
                Instant::now()
            });
            if since.elapsed() > LOGGER_DRAIN {
                // The logger missed the last tick: make it write what it has.
                kids.logger.signal(libc::SIGTERM);
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    progress.finish();
    // Unless interrupted, the logger ends by itself (last tick, or the
    // controller's safe stop), so its log.json says how the run ended.
    kids.stop_all(match outcome {
        Outcome::Interrupted => Duration::ZERO,
        _ => LOGGER_FINISH,
    });
    for c in kids.all() {
        c.join_readers();
    }
    drop(tx);
    while let Ok(l) = rx.try_recv() {
        show(None, &l, args.verbose);
    }
    // A child that failed while being stopped still counts as a failure.
    if let Outcome::Done = outcome {
        for c in kids.all() {
            if let Some(status) = c.poll() {
                if !status.success() && !excused(c.name, plant_told) {
                    return Ok(Outcome::Failed(failure(c, status)));
                }
            }
        }
    }
    Ok(outcome)
}

fn failure(c: &ChildProc, status: std::process::ExitStatus) -> String {
    let tail = c.stderr_tail();
    let first = tail
        .lines()
        .rev()
        .find(|l| l.contains("error"))
        .unwrap_or_else(|| tail.lines().last().unwrap_or("(no output)"));
    format!(
        "{} failed ({}): {first}\n--- last lines of its stderr ---\n{tail}",
        c.name,
        describe(status)
    )
}

/// iceoryx2's start-up notice that no config file exists (defaults are used
/// on purpose): two lines per process, hidden unless `--verbose`.
fn is_config_notice(text: &str) -> bool {
    text.contains("\"Config::global_config()\"") || text.contains("No config file was loaded")
}

/// A plant that was still running when the controller had completed and was
/// then told to stop: its exit status is not held against the run.
fn excused(child: &str, plant_told: Option<Instant>) -> bool {
    plant_told.is_some() && (child == "plant" || child == "plant_sim")
}

/// Prints a message of the launcher above the progress bar.
fn note(bar: Option<&ProgressBar>, text: &str) {
    match bar {
        Some(b) if !b.is_hidden() => b.println(text),
        _ => eprintln!("{text}"),
    }
}

fn show(bar: Option<&ProgressBar>, l: &Line, verbose: bool) {
    if !verbose && (!l.stderr || is_config_notice(&l.text)) {
        return;
    }
    let text = format!("[{}] {}", l.child, l.text);
    match bar {
        Some(b) if !b.is_hidden() => b.println(text),
        _ => eprintln!("{text}"),
    }
}

/// The progress bar, fed by the launcher's own telemetry subscription.
struct Progress {
    bar: Option<ProgressBar>,
    sub: Option<Subscriber<services::Ipc, Telemetry, ()>>,
    _node: Option<iceoryx2::node::Node<services::Ipc>>,
}

impl Progress {
    fn new(plan: &Plan, mode: Mode) -> Self {
        let bar = ProgressBar::new(plan.scenario.ticks());
        let style = ProgressStyle::with_template(&format!(
            "{} {{bar:30}} {{pos}}/{{len}} ticks  {{per_sec}}  {{msg}}  eta {{eta}}",
            mode.as_str()
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style);
        bar.set_message("misses 0");
        // Progress is a nicety: a run goes on without it.
        let sub = services::node("fnnpid-run").ok().and_then(|node| {
            // The logger created the service already: take it as it is.
            let factory =
                services::open_observer::<Telemetry>(&node, &plan.prefix, Service::Telemetry, 64)
                    .ok()?;
            let sub = services::subscriber(
                &factory,
                &plan.prefix,
                Service::Telemetry,
                services::LOOP_BUFFER.max(64),
            )
            .ok()?;
            Some((node, sub))
        });
        let (node, sub) = match sub {
            Some((n, s)) => (Some(n), Some(s)),
            None => (None, None),
        };
        Self {
            bar: Some(bar),
            sub,
            _node: node,
        }
    }

    fn update(&self) {
        let (Some(bar), Some(sub)) = (&self.bar, &self.sub) else {
            return;
        };
        let mut last = None;
        while let Ok(Some(t)) = sub.receive() {
            last = Some((t.tick, t.misses, t.stale));
        }
        if let Some((tick, misses, stale)) = last {
            bar.set_position(tick + 1);
            bar.set_message(format!("misses {misses}  stale {stale}"));
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
