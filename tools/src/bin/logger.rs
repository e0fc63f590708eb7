//! The `logger` process: subscribes to the state, command and telemetry
//! services of one run and writes `ticks.csv`, `telemetry.csv`, `gaps.csv` and
//! `log.json` into the run folder (logic in `tools::logger`).
//!
//! It never slows the loop: its subscriptions have a large buffer with safe
//! overflow, so when it falls behind the oldest samples are overwritten, and the
//! lost ticks show up as gaps. It ends on the telemetry of the last tick, or on
//! SIGTERM / SIGINT after draining what is buffered.
//!
//! ```text
//! logger --scenario run/scenario.toml --prefix fnnpid-demo --out run
//! ```

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use shared::services::{self, Service};
use shared::Scenario;
use tools::launch::stop;
use tools::logger::{EndReason, Logger};

/// Writes the run folder of one run from its iceoryx2 services.
#[derive(Debug, Parser)]
#[command(name = "logger", version)]
struct Args {
    /// Scenario file (TOML) of the run: gives the number of ticks and the buffers.
    #[arg(long)]
    scenario: PathBuf,
    /// Service prefix of the run.
    #[arg(long)]
    prefix: String,
    /// Run folder to write into (must exist).
    #[arg(long)]
    out: PathBuf,
    /// Mode of the run (recorded only; the logger works the same in both).
    #[arg(long)]
    mode: Option<String>,
}

/// Samples taken from one subscriber per pass, so no stream starves the others.
const BATCH: usize = 4096;
/// Sleep between passes that found nothing.
const IDLE: Duration = Duration::from_micros(500);

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("logger: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<()> {
    stop::install();
    // No config file is normal here; keep iceoryx2's notices to errors.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    shared::services::validate_prefix(&args.prefix).map_err(anyhow::Error::msg)?;
    let scenario = Scenario::load(&args.scenario)?;
    anyhow::ensure!(
        args.out.is_dir(),
        "run folder `{}` does not exist",
        args.out.display()
    );
    let ticks = scenario.ticks();
    let mut log = Logger::create(&args.out, ticks)?;

    let node = services::node("logger")?;
    let buffer = scenario.runtime.logger_buffer;
    let prefix = args.prefix.as_str();
    let state = services::subscriber(
        &services::open_state(&node, prefix, buffer)?,
        prefix,
        Service::State,
        buffer,
    )?;
    let command = services::subscriber(
        &services::open_command(&node, prefix, buffer)?,
        prefix,
        Service::Command,
        buffer,
    )?;
    let telemetry = services::subscriber(
        &services::open_telemetry(&node, prefix, buffer)?,
        prefix,
        Service::Telemetry,
        buffer,
    )?;
    println!(
        "logger: ready: prefix {} ticks {ticks} buffer {buffer}",
        args.prefix
    );

    // One pass drains up to BATCH samples of each stream; returns how many.
    let pass = |log: &mut Logger| -> Result<usize> {
        let mut n = 0;
        for _ in 0..BATCH {
            match state
                .receive()
                .map_err(|e| anyhow::anyhow!("state: {e:?}"))?
            {
                Some(s) => log.on_state(&s)?,
                None => break,
            }
            n += 1;
        }
        for _ in 0..BATCH {
            match command
                .receive()
                .map_err(|e| anyhow::anyhow!("command: {e:?}"))?
            {
                Some(c) => log.on_command(&c)?,
                None => break,
            }
            n += 1;
        }
        for _ in 0..BATCH {
            match telemetry
                .receive()
                .map_err(|e| anyhow::anyhow!("telemetry: {e:?}"))?
            {
                Some(t) => log.on_telemetry(&t)?,
                None => break,
            }
            n += 1;
        }
        Ok(n)
    };

    let end = loop {
        let n = pass(&mut log)?;
        if log.saw_last_tick() {
            break EndReason::LastTick;
        }
        if stop::requested() {
            break EndReason::Signal;
        }
        if n == 0 {
            std::thread::sleep(IDLE);
        }
    };
    // Drain what is still buffered (the last state and command, or everything
    // that arrived before the stop request).
    while pass(&mut log)? > 0 {}
    let summary = log.finish(end).context("writing the run folder")?;
    println!(
        "logger: {} ticks logged, {} lost in {} gaps, {} incomplete rows",
        summary.ticks_logged,
        summary.ticks_lost,
        summary.gaps.len(),
        summary.rows_incomplete
    );
    Ok(())
}
