//! `fnnpid`: the command line of the FNN-PID constant-force test bench.
//!
//! Each subcommand is one function below that parses nothing itself (clap did),
//! calls the library (`tools::{sim, runfolder, report, results, launch}`) and
//! prints a short summary. Exit codes: 0 success, 1 failure while running,
//! 2 bad command line or bad input (scenario, run folder, output directory).
//! A new subcommand is one variant of [`Command`] and one arm in [`dispatch`].

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use runfolder::metrics::Metrics;
use runfolder::{RunFolderError, Summary, SummaryMetrics};
use shared::scenario::ControllerKind;
use shared::{Scenario, ScenarioError};
use tools::report::table::{fmt_num, metric_cells, Table, METRICS};
use tools::report::ReportError;
use tools::results::ResultsError;

use shared::{out, outln};

mod recover;
mod surface;

const ABOUT: &str =
    "FNN-PID constant-force test bench: simulate, run, plot and check the controllers";

const LONG_ABOUT: &str = "\
FNN-PID constant-force test bench.

A two-link planar arm presses on a surface with a constant force while its
end-effector follows a trajectory along it. Three controllers (fixed-gain PID,
fuzzy PID, and the fuzzy-neural-network FNN-PID of the paper) can hold it.
A scenario file (TOML, see scenarios/paper.toml) describes one run completely.

Every run writes a run folder: scenario.toml (the scenario as run), ticks.csv
(one row per control tick) and summary.json (metrics, and timing for process
runs). `report` turns run folders into plots and a Markdown table.";

const EXAMPLES: &str = "\
Examples:
  fnnpid sim --scenario scenarios/paper.toml --controller pid --out runs/pid
  fnnpid sim --scenario scenarios/paper.toml --controller fnn-pid --out runs/fnn
  fnnpid report runs/pid runs/fnn --out runs/report
  fnnpid monitor                      # watch a live run (pick one)
  fnnpid surface --out runs/surface
  fnnpid results                      # regenerate docs/RESULTS.md

Exit status: 0 success, 1 failure while running, 2 bad command line or input.
More: docs/CLI.md";

#[derive(Debug, Parser)]
#[command(name = "fnnpid", version, about = ABOUT, long_about = LONG_ABOUT, after_help = EXAMPLES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a scenario in this process (no IPC, simulated time) and write a run folder.
    Sim(SimArgs),
    /// Run plant, controller and logger as three processes over iceoryx2.
    Run(tools::launch::RunArgs),
    /// Plot run folders (paper Figures 7-12, lateness) and tabulate their metrics.
    Report(ReportArgs),
    /// Plot the fuzzy gain-correction surfaces ΔKp, ΔKi, ΔKd (paper Figure 6).
    Surface(surface::SurfaceArgs),
    /// Check the paper's targets, the robustness sweep and the stiffness envelope; write docs/RESULTS.md.
    Results(ResultsArgs),
    /// Replay a recorded run's states into the controller; list differing commands.
    Replay(tools::replay::ReplayArgs),
    /// Run in real time for a long while with logger restarts; check nothing leaks.
    Soak(tools::soak::SoakArgs),
    /// Measure latency against cyclictest, bare iceoryx2 and Unix sockets; write bench.json.
    Bench(bench::BenchArgs),
    /// Republish a run's state, command and telemetry on Zenoh (read-only; loopback by default).
    Bridge(bridge::BridgeArgs),
    /// Watch a live run in the terminal (force, errors, lateness, misses); an observer only.
    Monitor(monitor::MonitorArgs),
    /// Recover a run folder's run.mcap that its logger did not finish; write metadata.yaml.
    Recover(recover::RecoverArgs),
    /// Report what a run on this machine gets (real-time rights, kernel, iceoryx2, tools) and each fix.
    Doctor(tools::doctor::DoctorArgs),
}

#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  fnnpid sim --scenario scenarios/paper.toml --controller fnn-pid --out runs/fnn\n\n\
Writes DIR/scenario.toml, DIR/ticks.csv and DIR/summary.json (existing files are replaced).\n\
An invalid scenario is reported with the key at fault, and nothing is written."
)]
struct SimArgs {
    /// Scenario file (TOML), e.g. scenarios/paper.toml.
    #[arg(long, value_name = "FILE")]
    scenario: PathBuf,
    /// Controller to run instead of the scenario's `controller.kind`.
    #[arg(long, value_enum, value_name = "KIND")]
    controller: Option<ControllerKind>,
    /// Run folder to write (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Inject transport faults, deterministically, as a realtime run would
    /// meet them: comma-separated `KIND[:N]@TICK[/EVERY[..UNTIL]]`, KIND one
    /// of `lost`, `late:N`, `miss`, `cmd-late:N`, `stall:N`; e.g.
    /// `stall:8@5194,lost@1000/37`.
    #[arg(long, value_name = "SCHEDULE")]
    faults: Option<String>,
}

#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  fnnpid report runs/pid runs/fnn runs/fnn-dist --out runs/report\n\n\
Runs without a disturbance go into Figures 7-10, runs with one into Figures 11-12;\n\
runs with timing data (process runs) into lateness_percentiles.png."
)]
struct ReportArgs {
    /// Run folders to plot together (written by `sim` or `run`).
    #[arg(value_name = "RUN_DIR", required = true)]
    runs: Vec<PathBuf>,
    /// Directory for the PNG figures and report.md.
    #[arg(long, value_name = "DIR", default_value = "report")]
    out: PathBuf,
    /// Read the ticks from ticks.csv, run.mcap (the same rows) or auto (ticks.csv if present).
    #[arg(long, value_name = "auto|csv|mcap", default_value = "auto")]
    from: tools::report::Source,
}

#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  cargo run --release -p fnnpid -- results\n\n\
Runs PID, fuzzy PID and FNN-PID on both default scenarios, the robustness sweep\n\
(stiffness x set-point x sensor noise) and the stiffness envelope sweep (stiffness\n\
x sensor noise x rate x surface x command delay, each cell beside the linearised\n\
model's prediction) and the delay and stall sweep (command delay x stall x surface),\n\
and writes one Markdown page with the envelope's settling-time plot and the delay\n\
sweep's map beside it (results_settling.png, results_delay.png)."
)]
struct ResultsArgs {
    /// Markdown page to write.
    #[arg(long, value_name = "FILE", default_value = "docs/RESULTS.md")]
    out: PathBuf,
    /// Default scenario.
    #[arg(long, value_name = "FILE", default_value = "scenarios/paper.toml")]
    paper: PathBuf,
    /// Scenario with the step disturbance.
    #[arg(
        long,
        value_name = "FILE",
        default_value = "scenarios/paper-disturbance.toml"
    )]
    disturbance: PathBuf,
    /// Worker threads for the runs.
    #[arg(long, value_name = "N", default_value_t = 2, value_parser = clap::value_parser!(u16).range(1..=64))]
    threads: u16,
    /// Exit with status 1 when a target is missed or a sweep run fails.
    #[arg(long)]
    check: bool,
}

/// A problem with what the user gave, reported with exit status 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct InputError(String);

fn main() -> ExitCode {
    // Keep iceoryx2's errors, not its notices (IOX2_LOG_LEVEL overrides).
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // Help and version go to stdout with status 0; usage errors to
            // stderr with status 2 (clap's convention).
            let _ = e.print();
            return ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2));
        }
    };
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(e) => {
            // Library errors carry their cause in their message; print a
            // cause only when it adds something.
            let mut shown = e.to_string();
            shared::errln!("error: {shown}");
            for cause in e.chain().skip(1) {
                let c = cause.to_string();
                if !shown.contains(&c) {
                    shared::errln!("  caused by: {c}");
                }
                shown.push_str(&c);
            }
            ExitCode::from(exit_status(&e))
        }
    }
}

fn dispatch(command: Command) -> Result<ExitCode> {
    match command {
        Command::Sim(a) => sim(&a),
        Command::Run(a) => tools::launch::run(&a),
        Command::Report(a) => report(&a),
        Command::Surface(a) => surface::run(&a),
        Command::Results(a) => results(&a),
        Command::Replay(a) => tools::replay::run(&a),
        Command::Soak(a) => tools::soak::run(&a),
        Command::Bench(a) => tools::launch::exit_on_usage("fnnpid bench", bench::run(&a)),
        Command::Bridge(a) => Ok(bridge::run(&a)?),
        Command::Monitor(a) => monitor::run(&a),
        Command::Doctor(a) => tools::doctor::run(&a),
        Command::Recover(a) => recover::run(&a),
    }
}

/// 2 when the error is about the user's input, 1 otherwise.
fn exit_status(e: &anyhow::Error) -> u8 {
    for c in e.chain() {
        if c.is::<InputError>() || c.is::<ScenarioError>() || c.is::<monitor::UsageError>() {
            return 2;
        }
        if let Some(r) = c.downcast_ref::<RunFolderError>() {
            return if r.is_input() { 2 } else { 1 };
        }
        if let Some(r) = c.downcast_ref::<ReportError>() {
            return if r.is_input() { 2 } else { 1 };
        }
        if let Some(ResultsError::Scenario(_)) = c.downcast_ref::<ResultsError>() {
            return 2;
        }
        if let Some(b) = c.downcast_ref::<bridge::BridgeError>() {
            return if b.is_input() { 2 } else { 1 };
        }
    }
    1
}

/// Loads a scenario and applies the controller override (re-validated).
fn load_scenario(path: &Path, controller: Option<ControllerKind>) -> Result<Scenario> {
    let scenario = Scenario::load(path)?;
    let Some(c) = controller else {
        return Ok(scenario);
    };
    let mut spec = scenario.spec().clone();
    spec.controller.kind = c;
    Ok(Scenario::from_spec(spec, &path.display().to_string())?)
}

fn sim(a: &SimArgs) -> Result<ExitCode> {
    let faults = match &a.faults {
        Some(text) => Some(
            tools::sim::FaultSchedule::parse(text)
                .map_err(|e| InputError(format!("--faults: {e}")))?,
        ),
        None => None,
    };
    let scenario = load_scenario(&a.scenario, a.controller)?;
    if let Some(f) = &faults {
        // A rule that can inject nothing into this run is refused, like a
        // schedule that does not parse.
        f.check_run(scenario.ticks())
            .map_err(|e| InputError(format!("--faults: {e}")))?;
    }
    let kind = scenario.controller.kind;
    // Build the controller once before touching the disk, so a scenario the
    // law cannot run with leaves nothing behind.
    controller::Controller::new(&scenario, kind)
        .map_err(|e| InputError(format!("scenario `{}`: {e}", a.scenario.display())))?;
    if let Some(w) = tools::results::envelope_warning(&scenario, kind) {
        shared::errln!("fnnpid sim: {w}");
    }
    // The folder is prepared as `fnnpid run` prepares it (launch::prepare_out):
    // new, empty or an earlier run folder, whose run files are removed (an
    // earlier process run's telemetry.csv or timing.json would otherwise sit
    // beside this sim's ticks and be reported with them); locked, so a
    // second sim, or a run, on it is refused (exit 2) before anything is
    // written. The lock is held to the end of the sim.
    let (_, folder, _lock) = tools::launch::prepare_out(&a.out).map_err(|e| InputError(e.0))?;
    folder.write_scenario(&scenario)?;
    let mut writer = folder.ticks_writer()?;
    let mut ticks = Vec::with_capacity(usize::try_from(scenario.ticks()).unwrap_or(0));
    let mut write_error = None;
    let start = Instant::now();
    let (outcome, delay) = match &faults {
        None => {
            let (delay, envelope) = tools::sim::run_checked(&scenario, kind, |r| {
                ticks.push(*r);
                if write_error.is_none() {
                    write_error = writer.push(r).err();
                }
            })
            .context("the simulation stopped")?;
            // A stop by the safety envelope ends the run at that tick, as
            // the lockstep run ends; its outcome is the controller's.
            let outcome = envelope
                .stop
                .map_or_else(|| "completed".to_string(), |v| v.to_string());
            (outcome, delay)
        }
        Some(f) => {
            let (records, counts, delay) =
                tools::sim::run_with_faults_and_delay(&scenario, kind, f)
                    .context("the simulation stopped")?;
            for r in &records {
                if write_error.is_none() {
                    write_error = writer.push(r).err();
                }
            }
            ticks = records;
            shared::errln!("fnnpid sim: faults injected: {counts}");
            (counts.outcome(), delay)
        }
    };
    let elapsed = start.elapsed().as_secs_f64();
    if let Some(e) = write_error {
        return Err(e.into());
    }
    let rows = writer.finish()?;
    let metrics = Metrics::compute(&ticks, &scenario);
    let name = runfolder::scenario_name(&scenario, &a.scenario);
    let summary = Summary {
        scenario: name,
        controller: kind.name().to_string(),
        mode: "sim".to_string(),
        ticks: rows,
        metrics: SummaryMetrics::complete(metrics),
        timing: None,
        delay: Some(delay),
        rt: None,
        outcome: Some(outcome),
        log: None,
        degraded: Vec::new(),
        misses: None,
    };
    folder.write_summary(&summary)?;
    print_sim_summary(&summary, &a.out, elapsed, scenario.timing.duration_s);
    match summary.outcome.as_deref() {
        // Exit as the controller process and `fnnpid run` do on it.
        Some(o) if shared::safety::envelope::is_envelope_outcome(o) => {
            shared::errln!("fnnpid sim: {o}");
            Ok(ExitCode::from(shared::safety::envelope::ENVELOPE_EXIT_CODE))
        }
        _ => Ok(ExitCode::SUCCESS),
    }
}

fn print_sim_summary(s: &Summary, out: &Path, elapsed_s: f64, simulated_s: f64) {
    let mut t = Table::new(["", ""]);
    t.row(["scenario".to_string(), s.scenario.clone()]);
    t.row(["controller".to_string(), s.controller.clone()]);
    t.row(["ticks".to_string(), s.ticks.to_string()]);
    if let Some(o) = &s.outcome {
        t.row(["outcome".to_string(), o.clone()]);
    }
    let rate = if elapsed_s > 0.0 {
        s.ticks as f64 / elapsed_s
    } else {
        f64::INFINITY
    };
    t.row([
        "wall time".to_string(),
        format!(
            "{} s ({} ticks/s, {}× real time)",
            fmt_num(elapsed_s),
            fmt_num(rate),
            fmt_num(simulated_s / elapsed_s.max(1e-12))
        ),
    ]);
    for ((_, h), cell) in METRICS.iter().zip(metric_cells(s.metrics.values())) {
        t.row([h.to_string(), cell]);
    }
    out!("{}", t.to_text_rows());
    outln!("run folder: {}", out.display());
}

fn report(a: &ReportArgs) -> Result<ExitCode> {
    let loaded = tools::report::load_runs_from(&a.runs, a.from)?;
    std::fs::create_dir_all(&a.out).map_err(|e| {
        InputError(format!(
            "cannot create report directory `{}`: {e}",
            a.out.display()
        ))
    })?;
    let done = tools::report::render(&loaded, &a.out)?;
    out!("{}", tools::report::metrics_table(&loaded.runs).to_text());
    for f in &done.figures {
        outln!("wrote {}", f.display());
    }
    outln!("wrote {}", done.markdown.display());
    for s in &done.skipped {
        outln!("skipped {s}");
    }
    Ok(ExitCode::SUCCESS)
}

fn results(a: &ResultsArgs) -> Result<ExitCode> {
    for p in [&a.paper, &a.disturbance] {
        if !p.is_file() {
            return Err(InputError(format!(
                "scenario `{}` not found (run from the workspace root, or pass --paper / --disturbance)",
                p.display()
            ))
            .into());
        }
    }
    let start = Instant::now();
    let page = tools::results::generate(&tools::results::Inputs {
        paper: a.paper.clone(),
        disturbance: a.disturbance.clone(),
        threads: usize::from(a.threads),
    })?;
    tools::results::write(&page, &a.out)?;
    outln!(
        "targets met: {} of {}; sweep runs passing: {} of {}; {} s",
        page.targets - page.missed,
        page.targets,
        page.sweep_runs - page.sweep_failed,
        page.sweep_runs,
        fmt_num(start.elapsed().as_secs_f64())
    );
    outln!("wrote {}", a.out.display());
    if a.check && (page.missed > 0 || page.sweep_failed > 0) {
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}
