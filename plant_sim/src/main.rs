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

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Parser;
use shared::Scenario;

use crate::process::{Mode, Outcome, PlantStats, Ports};

/// Command line of the plant process.
#[derive(Debug, Parser)]
#[command(
    name = "plant_sim",
    version,
    about = "FNN-PID test bench: the simulated plant process"
)]
struct Args {
    /// Scenario file (TOML).
    #[arg(long)]
    scenario: PathBuf,
    /// Run prefix: every service name starts with it (1-64 of A-Z a-z 0-9 _ -).
    #[arg(long)]
    prefix: String,
    /// Who owns the clock.
    #[arg(long, value_enum)]
    mode: Mode,
    /// Start only once `<prefix>/state` has this many subscribers (the
    /// controller counts as one; 2 also waits for a logger).
    #[arg(long, default_value_t = 1)]
    wait_subscribers: usize,
}

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct Usage(String);

fn main() -> ExitCode {
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    shared::process::install_stop_signals();
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    match run(&args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("plant: error: {e:#}");
            if e.downcast_ref::<Usage>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}

fn run(args: &Args) -> Result<ExitCode> {
    shared::services::validate_prefix(&args.prefix).map_err(Usage)?;
    let scenario = Scenario::load(&args.scenario).map_err(|e| Usage(e.to_string()))?;
    let ports = Ports::open(
        &args.prefix,
        scenario
            .runtime
            .logger_buffer_for(args.mode == Mode::Lockstep),
    )?;
    if !ports.wait_for_controller(args.wait_subscribers, scenario.runtime.startup_timeout_ms)? {
        let sig = process::stop_signal().unwrap_or(libc::SIGINT);
        return Ok(ExitCode::from((128 + sig).clamp(0, 255) as u8));
    }
    eprintln!(
        "plant: {:?} mode, {} ticks of {} s under prefix `{}`",
        args.mode,
        scenario.ticks(),
        scenario.timing.period_s,
        args.prefix
    );
    let mut stats = PlantStats::default();
    let outcome = match args.mode {
        Mode::Lockstep => process::run_lockstep(&ports, &scenario, &mut stats)?,
        Mode::Realtime => {
            // Held until the loop ends: dropping it ends the CPU-latency request.
            let grant = shared::process::realtime_settings(&scenario.runtime);
            for d in &grant.degraded {
                eprintln!("plant: degraded: {d}");
            }
            let o = process::run_realtime(&ports, &scenario, &mut stats)?;
            drop(grant);
            o
        }
    };
    if let Some(r) = stats.last_reject {
        println!("plant: last rejected command: {r}");
    }
    println!(
        "plant: {} states published, {} commands applied, {} rejected, {} ticks in safe mode",
        stats.published, stats.applied, stats.rejected, stats.safe_ticks
    );
    Ok(match outcome {
        Outcome::Completed => ExitCode::SUCCESS,
        Outcome::Interrupted(sig) => ExitCode::from((128 + sig).clamp(0, 255) as u8),
    })
}
