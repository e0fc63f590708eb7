//! The `plant_sim` process: the simulated arm behind the iceoryx2 contract.
//!
//! ```text
//! plant_sim --scenario FILE --prefix PREFIX --mode lockstep|realtime [--wait-subscribers N]
//! ```
//!
//! It publishes `PlantState` on `<prefix>/state` and applies the newest
//! `JointCommand` from `<prefix>/command`. It starts once a controller is
//! there (see docs/CONTRACT.md, start-up handshake). The loops are the
//! `device` crate's ([`device::serve`]). Exit codes: 0 the scenario ran to
//! its end; 1 a run-time failure (message on stderr); 2 bad arguments or
//! scenario; 130/143 stopped by SIGINT/SIGTERM.

mod process;

use std::process::ExitCode;

use crate::process::{PlantLoop, SimulatedArm};
use anyhow::{Context, Result};
use clap::Parser;
use plant_sim::Plant;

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
    /// Lockstep: one-cpu (yield to the controller) or split (own CPUs:
    /// spin `--spin-us`, then block); docs/ARCHITECTURE.md.
    #[arg(long, value_parser = device::Placement::parse, default_value = "one-cpu")]
    lockstep_placement: device::Placement,
    /// Lockstep split: poll this long before blocking (µs).
    #[arg(long, value_name = "US", default_value_t = device::wait::DEFAULT_SPIN_US)]
    spin_us: u64,
}

fn main() -> ExitCode {
    shared::process::main::<Args>("plant", &shared::signal::STOP_SIGNALS, run)
}

fn run(args: &Args) -> Result<ExitCode> {
    let scenario = args.run.load()?;
    let mut arm = SimulatedArm(Plant::new(&scenario));
    let session = device::Session {
        name: "plant",
        prefix: &args.run.prefix,
        mode: args.mode.mode(),
        wait_subscribers: args.wait_subscribers,
    };
    let wait = device::LockstepWait {
        placement: args.lockstep_placement,
        spin_us: args.spin_us,
    };
    let served = device::serve_with(&mut arm, &scenario, &session, wait, || {
        shared::errln!(
            "plant: {:?} mode, {} ticks of {} s under prefix `{}`",
            args.mode,
            scenario.ticks(),
            scenario.timing.period_s,
            args.run.prefix
        );
    })
    .context("cannot start the plant")?;
    if !served.started {
        return Ok(served.result?.exit_code());
    }
    let outcome = served.result?;
    let (n, turnaround) = (&served.run.counters, &served.run.turnaround);
    if let Some(r) = n.last_reject {
        shared::outln!("plant: last rejected command: {r}");
    }
    shared::outln!(
        "plant: {} states published, {} commands applied, {} rejected, {} ticks in safe mode",
        n.published,
        n.applied,
        n.rejected,
        n.safe
    );
    if args.mode == PlantLoop::Lockstep {
        shared::outln!("{}", turnaround.line("plant"));
    }
    Ok(outcome.exit_code())
}
