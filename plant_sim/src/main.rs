//! The `plant_sim` process: the simulated arm behind the iceoryx2 contract.
//!
//! ```text
//! plant_sim --scenario FILE --prefix PREFIX --mode lockstep|realtime [--wait-subscribers N]
//! ```
//!
//! It publishes `PlantState` on `<prefix>/state` and applies the newest
//! `JointCommand` from `<prefix>/command`. It starts once a controller is
//! there (see docs/CONTRACT.md, start-up handshake). Exit codes: 0 the
//! scenario ran to its end; 1 a run-time failure (message on stderr); 2 bad
//! arguments or scenario; 130/143 stopped by SIGINT/SIGTERM.

mod process;

use std::process::ExitCode;

use crate::process::{Outcome, PlantLoop, PlantStats, Ports, Turnaround};
use anyhow::Result;
use clap::Parser;

/// FNN-PID test bench: the simulated plant process
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// The run's scenario file and prefix.
    #[command(flatten)]
    run: shared::process::RunArgs,
    /// Who owns the clock: lockstep or realtime (no triggered mode: a
    /// triggered controller follows the realtime loop).
    #[arg(long, value_parser = PlantLoop::parse)]
    mode: PlantLoop,
    /// Start only once `<prefix>/state` has this many subscribers (the
    /// controller counts as one; 2 also waits for a logger).
    #[arg(long, default_value_t = 1)]
    wait_subscribers: usize,
}

fn main() -> ExitCode {
    shared::process::main::<Args>("plant", &shared::signal::STOP_SIGNALS, run)
}

fn run(args: &Args) -> Result<ExitCode> {
    let scenario = args.run.load()?;
    let ports = Ports::open(
        &args.run.prefix,
        scenario
            .runtime
            .logger_buffer_for(args.mode == PlantLoop::Lockstep),
    )?;
    if let Some(sig) =
        ports.wait_for_controller(args.wait_subscribers, scenario.runtime.startup_timeout_ms)?
    {
        return Ok(Outcome::Interrupted(sig).exit_code());
    }
    shared::errln!(
        "plant: {:?} mode, {} ticks of {} s under prefix `{}`",
        args.mode,
        scenario.ticks(),
        scenario.timing.period_s,
        args.run.prefix
    );
    let mut stats = PlantStats::default();
    let mut turnaround = None;
    let outcome = match args.mode {
        PlantLoop::Lockstep => {
            let t = turnaround.insert(Turnaround::new()?);
            process::run_lockstep(&ports, &scenario, &mut stats, t)?
        }
        PlantLoop::Realtime => {
            // Held until the loop ends: dropping it ends the CPU-latency request.
            let grant = shared::process::realtime_settings(&scenario.runtime);
            for d in &grant.degraded {
                shared::errln!("plant: degraded: {d}");
            }
            let o = process::run_realtime(&ports, &scenario, &mut stats)?;
            drop(grant);
            o
        }
    };
    if let Some(r) = stats.last_reject {
        shared::outln!("plant: last rejected command: {r}");
    }
    shared::outln!(
        "plant: {} states published, {} commands applied, {} rejected, {} ticks in safe mode",
        stats.published,
        stats.applied,
        stats.rejected,
        stats.safe_ticks
    );
    if let Some(t) = &turnaround {
        shared::outln!("{}", t.line());
    }
    Ok(outcome.exit_code())
}
