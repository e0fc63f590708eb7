//! The `controller` process: reads the plant state over iceoryx2, runs the
//! configured control law, publishes the joint command and per-tick telemetry,
//! and measures its own timing.
//!
//! ```text
//! controller --scenario FILE --prefix PREFIX --mode lockstep|realtime|triggered
//!            [--controller pid|fuzzy-pid|fnn-pid|none] [--out DIR]
//! ```
//!
//! Exit codes: 0 the scenario ran to its end; 1 the run failed or ended in a
//! safe stop (the message says why); 2 bad arguments or scenario; 3 the
//! safety envelope stopped the run (`[safety]`; the outcome names the limit,
//! the tick and the value); 130/143 stopped by SIGINT/SIGTERM (timing files
//! are still written).

mod clock;
mod hlog;
mod origin;
mod rt;
mod runtime;
mod validate;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use controller::Controller;
use shared::process::Usage;
use shared::scenario::{ControllerKind, RuntimeSpec};

use crate::clock::IntervalLog;
use crate::rt::RtReport;
use crate::runtime::{Loop, LoopConfig, Outcome};
use runfolder::{Rt, Timing, TimingFile};
use shared::delay::DelaySummary;
use shared::ports::ControllerPorts;
use shared::signal::exit_code;
use shared::Mode;

/// FNN-PID test bench: the controller process
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// The run's scenario file and prefix.
    #[command(flatten)]
    run: shared::process::RunArgs,
    /// Who owns the clock.
    #[arg(long, value_enum)]
    mode: Mode,
    /// Control law (default: the scenario's `controller.kind`).
    #[arg(long, value_enum)]
    controller: Option<ControllerKind>,
    /// Directory for `timing.json`, `timing.hlog` and `misses.csv` (created if missing).
    #[arg(long)]
    out: Option<PathBuf>,
    /// A command published more than this after its release is a row of
    /// `misses.csv` (µs; default: the deadline, so one row per miss).
    #[arg(long, value_name = "US")]
    misses_over_us: Option<u64>,
    /// Lockstep: one-cpu (yield to the plant) or split (own CPUs: spin
    /// `--spin-us`, then block); docs/ARCHITECTURE.md.
    #[arg(long, value_parser = device::Placement::parse, default_value = "one-cpu")]
    lockstep_placement: device::Placement,
    /// Lockstep split: poll this long before blocking (µs).
    #[arg(long, value_name = "US", default_value_t = device::wait::DEFAULT_SPIN_US)]
    spin_us: u64,
}

fn main() -> ExitCode {
    shared::process::main::<Args>("controller", &shared::signal::STOP_SIGNALS, run)
}

fn run(args: &Args) -> Result<ExitCode> {
    let scenario = args.run.load()?;
    let kind = args.controller.unwrap_or(scenario.controller.kind);
    let ctrl = Controller::new(&scenario, kind).map_err(|e| Usage(e.to_string()))?;
    let rts: &RuntimeSpec = &scenario.runtime;
    shared::affinity::check_runtime_cpu(rts.cpu).map_err(Usage)?;
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir)
            .map_err(|e| Usage(format!("cannot create --out `{}`: {e}", dir.display())))?;
    }

    let hlog_path = args
        .out
        .as_ref()
        .map(|d| d.join(runfolder::TIMING_HLOG_FILE));
    let hlog = IntervalLog::start(hlog_path.as_deref(), Duration::from_secs(1))
        .context("cannot start the interval-log writer")?;

    // Real-time settings for this (the loop) thread, after the writer thread
    // started so that it does not inherit them.
    // The CPU-latency request is held until the loop ends (`_latency`).
    let (report, _latency) = rt::apply(rts, args.mode);
    for d in &report.degraded {
        shared::errln!("controller: degraded: {d}");
    }
    // Ports last: the command publisher tells the plant to start, so the slow
    // set-up (mlockall, stack pre-fault) must be done by then.
    let ports = match ControllerPorts::open(
        &args.run.prefix,
        rts.logger_buffer_for(args.mode == Mode::Lockstep),
    ) {
        Ok(p) => p,
        Err(e) => {
            // Refused before its first tick (a peer of another contract
            // version, a service it cannot open).
            hlog.discard();
            return Err(e.into());
        }
    };
    shared::errln!(
        "controller: {:?} mode, {:?} law, {} ticks of {} s under prefix `{}`",
        args.mode,
        kind,
        scenario.ticks(),
        scenario.timing.period_s,
        args.run.prefix
    );

    let cfg = LoopConfig {
        mode: args.mode,
        ticks: scenario.ticks(),
        period_ns: RuntimeSpec::period_ns(&scenario.timing),
        deadline_ns: rts.deadline_ns(&scenario.timing),
        release_offset_ns: rts.release_offset_ns(&scenario.timing),
        connection_lead_ns: rts.connection_lead_ns(&scenario.timing),
        miss_threshold_ns: args
            .misses_over_us
            .map_or(rts.deadline_ns(&scenario.timing), |us| {
                us.saturating_mul(1000)
            }),
        max_consecutive_misses: rts.max_consecutive_misses(&scenario.timing),
        declared_delay: scenario.controller.delay.declared_periods,
        rt: rts.clone(),
        envelope: shared::safety::Envelope::for_law(&scenario, kind),
    };
    let wait = device::LockstepWait {
        placement: args.lockstep_placement,
        spin_us: args.spin_us,
    };
    let mut lp = Loop::new(cfg, ports, ctrl, scenario.sensor.range, hlog).with_lockstep(wait);
    let result = lp.run();
    let (stats, hlog) = lp.into_parts();
    let hlog_result = hlog.finish();

    let (outcome_text, code) = match &result {
        Ok(Outcome::Completed) => ("completed".to_string(), ExitCode::SUCCESS),
        Ok(Outcome::Interrupted(sig)) => (
            format!("interrupted by signal {sig}"),
            ExitCode::from(exit_code(*sig)),
        ),
        Ok(Outcome::SafeStop(why)) => (format!("safe stop: {why}"), ExitCode::from(1)),
        Ok(Outcome::Envelope(v)) => (
            v.to_string(),
            ExitCode::from(shared::safety::envelope::ENVELOPE_EXIT_CODE),
        ),
        Err(e) => (format!("error: {e:#}"), ExitCode::from(1)),
    };
    let summary = stats.summary();
    let delay = stats.delay.summary();
    print_summary(&summary, &delay, &outcome_text);
    if let Some(dir) = &args.out {
        write_timing(dir, args, &outcome_text, summary, delay, &report)?;
        hlog_result.context("cannot write timing.hlog")?;
        if args.mode != Mode::Lockstep {
            let path = dir.join(controller::misses::MISSES_FILE);
            stats.late.write_csv(&path)?;
            if stats.late.dropped > 0 {
                shared::errln!(
                    "controller: {} late ticks beyond the first {} not written to {}",
                    stats.late.dropped,
                    stats.late.rows().len(),
                    path.display()
                );
            }
        }
    }
    match result {
        Err(e) => Err(e),
        Ok(Outcome::SafeStop(why)) => {
            shared::errln!("controller: safe stop: {why}");
            Ok(code)
        }
        Ok(Outcome::Envelope(_)) => {
            shared::errln!("controller: {outcome_text}; safe stop sent");
            Ok(code)
        }
        Ok(_) => Ok(code),
    }
}

fn write_timing(
    dir: &Path,
    args: &Args,
    outcome: &str,
    timing: Timing,
    delay: DelaySummary,
    report: &RtReport,
) -> Result<()> {
    let file = TimingFile {
        mode: args.mode,
        prefix: args.run.prefix.clone(),
        outcome: outcome.to_string(),
        timing,
        delay: Some(delay),
        rt: Rt {
            asked: report.asked.clone(),
            granted: report.granted.clone(),
        },
        degraded: report.degraded.clone(),
    };
    runfolder::write_json(&dir.join(runfolder::TIMING_FILE), &file)?;
    Ok(())
}

fn print_summary(s: &Timing, d: &DelaySummary, outcome: &str) {
    shared::outln!(
        "controller: {outcome}: {} ticks, {} misses (max {} consecutive, {} skipped), {} stale, {} rejected",
        s.ticks, s.misses, s.max_consecutive_misses, s.skipped, s.stale, s.rejected
    );
    shared::outln!("controller: loop delay {}", runfolder::delay_line(d, true));
    shared::outln!(
        "controller: loop {:.3} s, {:.0} ticks/s",
        s.elapsed_s,
        s.ticks_per_s
    );
    let row =
        |name: &str, p: &runfolder::Percentiles| {
            shared::outln!(
            "controller: {name:<10} ns  p50 {:>8}  p99 {:>8}  p99.9 {:>8}  p99.99 {:>8}  max {:>9}",
            p.p50, p.p99, p.p999, p.p9999, p.max
        );
        };
    row("lateness", &s.lateness_ns);
    row("compute", &s.compute_ns);
    row("cycle", &s.cycle_ns);
    row("state_age", &s.state_age_ns);
}
