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
//! 1. remove the stale iceoryx2 resources of dead nodes ([`cleanup`]), and
//!    refuse a `--prefix` a live run holds;
//! 2. check the input (scenario, prefix, `--plant` program, binaries, run
//!    folder, which it locks; [`plan`]): bad input exits with code 2 before
//!    anything starts;
//! 3. start the logger and wait until its subscriptions exist (so it sees
//!    tick 0), then the plant and the controller, all in one process group with
//!    `PR_SET_PDEATHSIG` ([`child`], [`procs`]): none outlives the launcher;
//! 4. show progress (tick rate, misses) from its own telemetry subscription
//!    ([`progress`]);
//! 5. on the end of the run, a failing child, or SIGINT/SIGTERM/SIGHUP:
//!    SIGTERM to the controller and the plant, then to the logger (which drains
//!    and flushes; unless interrupted it first gets a moment to end by itself,
//!    which it does on the controller's last tick or safe stop), SIGKILL after
//!    a grace period, and reap every child ([`supervise`]);
//! 6. merge metrics, the controller's `timing.json` and the logger's `log.json`
//!    into `summary.json` ([`summary`]) and print a table.
//!
//! Exit codes: 0 success, 1 a child failed (its error and stderr tail are
//! shown), 2 bad input, 3 the safety envelope stopped the run (the
//! controller's outcome, in `summary.json`, names the limit), 130
//! interrupted.
//!
//! [`soak`] is `fnnpid soak`, the long run built on the same children,
//! spawner and clean-up.

pub mod child;
pub mod cleanup;
pub mod misses;
pub mod placement;
pub mod plan;
pub mod procs;
pub mod progress;
pub mod sampler;
pub mod soak;
pub mod summary;
pub mod supervise;

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};

pub use plan::{prepare_out, unique_prefix, RunArgs, RUN_FILES};
/// A run folder's unfinished `run.mcap` recovered (`fnnpid recover`).
pub use runfolder::recording::{salvage, Salvaged};
pub use shared::Mode;
use supervise::Outcome;

/// How `fnnpid run`, `fnnpid replay` and `fnnpid soak` end on bad input,
/// the one way: their bad input is a [`shared::process::Usage`] error, shown
/// as `<name>: error: …` with exit code 2, as [`shared::process::main`] ends
/// the process binaries (the `replay` binary among them); any other error is
/// passed on. `fnnpid`'s own `main` does not know [`shared::process::Usage`],
/// so these commands end on it themselves.
pub fn exit_on_usage(name: &str, result: Result<ExitCode>) -> Result<ExitCode> {
    match result {
        Err(e) if e.downcast_ref::<shared::process::Usage>().is_some() => {
            shared::errln!("{name}: error: {e:#}");
            Ok(ExitCode::from(2))
        }
        other => other,
    }
}

/// Runs the three processes; returns the process exit code.
pub fn run(args: &RunArgs) -> Result<ExitCode> {
    // The user's iceoryx2 namespace first: a refused root writes nothing.
    let namespace = shared::namespace::namespace()?;
    if !args.verbose {
        iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    }
    if args.verbose {
        shared::errln!("fnnpid run: {}", namespace.describe());
    }
    match cleanup::remove_dead_nodes() {
        Ok(c) if c.removed + c.failed > 0 => shared::errln!(
            "fnnpid run: removed the stale resources of {} dead iceoryx2 node(s){}",
            c.removed,
            if c.failed > 0 {
                format!(", {} could not be removed", c.failed)
            } else {
                String::new()
            }
        ),
        Ok(_) => {}
        Err(e) => shared::errln!("fnnpid run: warning: {e}"),
    }
    // A prefix a live run holds would mix the two runs (this run's logger
    // would record the other's ticks): refused before the run folder is
    // touched. A prefix of its own (`unique_prefix`) is never in use.
    if let Some(p) = &args.prefix {
        match cleanup::prefix_in_use(p) {
            Ok(Some(held)) => {
                let e = plan::BadInput(format!(
                    "--prefix `{p}` is in use by a live run ({held}); give another prefix, \
                     or none for one of this run's own"
                ));
                return exit_on_usage("fnnpid run", Err(e.into()));
            }
            Ok(None) => {}
            Err(e) => shared::errln!("fnnpid run: warning: cannot check --prefix `{p}`: {e}"),
        }
    }
    let plan = match plan::plan(args) {
        Ok(p) => p,
        Err(e) => return exit_on_usage("fnnpid run", Err(e.into())),
    };
    if let Some(w) = results::envelope_warning(&plan.scenario, plan.kind) {
        shared::errln!("fnnpid run: {w}");
    }
    if let Some(n) = lockstep_buffer_note(args.mode, &plan.scenario) {
        shared::errln!("fnnpid run: {n}");
    }
    shared::signal::install(&shared::signal::TERMINAL_STOP_SIGNALS);
    let mut loop_time = None;
    let mut sampled = None;
    let outcome = supervise::supervise(args, &plan, &mut loop_time, &mut sampled)?;
    if !matches!(outcome, Outcome::Done) {
        // A logger killed mid-run leaves `run.mcap` unfinished: salvaged
        // before `summary.json` is attached to it.
        salvage_recording(&plan.out);
    }
    let explained = sampled.and_then(|(samples, interval_us)| {
        misses::explain(&plan.out, &samples, interval_us)
            .map_err(|e| shared::errln!("fnnpid run: warning: {e}"))
            .ok()
            .flatten()
    });
    if let Err(e) = summary::write_lateness_hist(&plan.out) {
        shared::errln!(
            "fnnpid run: warning: no {}: {e:#}",
            runfolder::hist::LATENESS_HIST_FILE
        );
    }
    let summary = summary::write(&plan.out, &plan.name, &plan.scenario, args.mode, explained)
        .context("writing summary.json");
    match &summary {
        Ok(s) => {
            summary::print_table(s, &plan.out);
            if let Some(d) = loop_time {
                let secs = d.as_secs_f64();
                shared::outln!(
                    "wall time      {secs:.3} s for {} ticks: {:.0} ticks/s (process start-up included)",
                    s.ticks,
                    s.ticks as f64 / secs.max(1e-9)
                );
            }
        }
        Err(e) => shared::errln!("fnnpid run: {e:#}"),
    }
    if !args.no_report && summary.is_ok() {
        if let Err(e) = render_report(&plan.out) {
            shared::errln!("fnnpid run: report not rendered: {e:#}");
        }
    }
    Ok(match outcome {
        Outcome::Done if summary.is_ok() => ExitCode::SUCCESS,
        Outcome::Done => ExitCode::FAILURE,
        Outcome::Failed(msg) => {
            shared::errln!("fnnpid run: {msg}");
            match summary.as_ref().ok().and_then(|s| s.outcome.as_deref()) {
                // The controller exited 3: the envelope stopped the run.
                Some(o) if shared::safety::envelope::is_envelope_outcome(o) => {
                    shared::errln!("fnnpid run: {o}");
                    ExitCode::from(shared::safety::envelope::ENVELOPE_EXIT_CODE)
                }
                _ => ExitCode::FAILURE,
            }
        }
        Outcome::Interrupted => {
            shared::errln!("fnnpid run: interrupted; children stopped, logs flushed");
            ExitCode::from(130)
        }
    })
}

/// Recovers `out`'s `run.mcap` when the logger did not finish it and writes
/// its `metadata.yaml` ([`runfolder::recording::salvage`]), saying so.
fn salvage_recording(out: &Path) {
    use runfolder::recording::{salvage, Salvaged};
    match salvage(out) {
        Ok(Salvaged::Recovered(s)) => shared::errln!(
            "fnnpid run: {}: {}",
            runfolder::MCAP_FILE,
            recovered_line(&s)
        ),
        Ok(Salvaged::Complete(true)) => shared::errln!(
            "fnnpid run: {} was missing: written from {}",
            runfolder::ROSBAG_METADATA_FILE,
            runfolder::MCAP_FILE
        ),
        Ok(_) => {}
        Err(e) => shared::errln!("fnnpid run: warning: {e}"),
    }
}

/// What a recovered recording kept, in a line (`fnnpid run`, `fnnpid
/// recover`).
pub fn recovered_line(s: &runfolder::recording::Salvage) -> String {
    format!(
        "recovered: {} messages kept, the tail after the logger died is lost ({} bytes \
         read, stopped at {}); {} written",
        s.messages,
        s.file_bytes,
        s.stopped,
        runfolder::ROSBAG_METADATA_FILE
    )
}

/// A note when a lockstep run has more ticks than the logger's buffer holds:
/// lockstep never waits for the logger, so a logger that falls that far
/// behind loses samples (counted in `log.json`, never silently).
fn lockstep_buffer_note(mode: Mode, scenario: &shared::Scenario) -> Option<String> {
    let buffer = scenario.runtime.logger_buffer_for(true) as u64;
    let ticks = scenario.ticks();
    (mode == Mode::Lockstep && buffer < ticks).then(|| {
        format!(
            "note: runtime.logger_buffer ({buffer}) holds fewer samples than this run's {ticks} \
             ticks; lockstep never waits for the logger, so one that falls {buffer} samples \
             behind loses them (log.json counts them): set runtime.logger_buffer to {ticks} or \
             more to rule that out"
        )
    })
}

/// Renders the run's plots and `report.md` into `<out>/report/`, as
/// `fnnpid report <out> --out <out>/report` does.
fn render_report(out: &Path) -> Result<()> {
    let loaded = report::load_runs(&[out.to_path_buf()])?;
    let dir = out.join("report");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let done = report::render(&loaded, &dir)?;
    shared::outln!(
        "report         {} ({} figures)",
        done.markdown.display(),
        done.figures.len()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lockstep_run_longer_than_the_loggers_buffer_gets_a_note_and_only_it() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml");
        let paper = shared::Scenario::load(path).expect("paper.toml");
        assert!(paper.ticks() <= paper.runtime.logger_buffer as u64);
        assert_eq!(lockstep_buffer_note(Mode::Lockstep, &paper), None);
        let mut spec = paper.spec().clone();
        spec.runtime.logger_buffer = 100;
        let small = shared::Scenario::from_spec(spec, "small").expect("valid");
        let note = lockstep_buffer_note(Mode::Lockstep, &small).expect("a note");
        assert!(
            note.contains("runtime.logger_buffer (100)") && note.contains("10000"),
            "{note}"
        );
        assert_eq!(lockstep_buffer_note(Mode::Realtime, &small), None);
    }
}
