//! The template's command line and its session: what a device process
//! needs around its [`Device`], and works as it is.

use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;
use device::{Device, Mode, Outcome, Session};
use shared::Scenario;

/// Hardware I/O process template (loopback device built in)
#[derive(Debug, Parser)]
#[command(name = "hwio_template", version)]
struct Args {
    /// The run's scenario file and prefix.
    #[command(flatten)]
    run: shared::process::RunArgs,
    /// Who owns the clock.
    #[arg(long, value_enum, default_value = "device")]
    clock: Clock,
    /// The run's mode, as `fnnpid run --plant` gives it: `lockstep` means
    /// `--clock lockstep`, `realtime` and `triggered` mean `--clock device`.
    #[arg(long, value_enum, conflicts_with = "clock")]
    mode: Option<Mode>,
    /// Start once `<prefix>/state` has this many subscribers (controller = 1,
    /// 2 also waits for a logger).
    #[arg(long, default_value_t = 1)]
    wait_subscribers: usize,
}

/// Who owns the clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Clock {
    /// A fixed-rate cycle per control period (the device's clock): the
    /// device loop's triggered mode.
    Device,
    /// No clock: state `k` out, command `k` in.
    Lockstep,
}

/// The whole process: parses the command line, builds the device with `make`
/// from the scenario, serves the run ([`device::serve`]) and maps the
/// outcome to the exit code (0 run ended, 1 run-time failure, 2 bad
/// arguments or scenario, 128 + signal).
pub fn main<D: Device>(make: impl FnOnce(&Scenario) -> D) -> ExitCode {
    shared::process::main::<Args>("hwio", &shared::signal::STOP_SIGNALS, |args| {
        run(args, make)
    })
}

fn run<D: Device>(args: &Args, make: impl FnOnce(&Scenario) -> D) -> Result<ExitCode> {
    let clock = match args.mode {
        None => args.clock,
        Some(Mode::Lockstep) => Clock::Lockstep,
        Some(Mode::Realtime | Mode::Triggered) => Clock::Device,
    };
    let scenario = args.run.load()?;
    let mut dev = make(&scenario);
    let session = Session {
        name: "hwio",
        prefix: &args.run.prefix,
        mode: match clock {
            Clock::Lockstep => Mode::Lockstep,
            Clock::Device => Mode::Triggered,
        },
        wait_subscribers: args.wait_subscribers,
    };
    let served = device::serve(&mut dev, &scenario, &session, || {
        shared::outln!(
            "hwio: ready: prefix {} clock {:?} period {} s ticks {}",
            args.run.prefix,
            clock,
            scenario.timing.period_s,
            scenario.ticks()
        );
    })
    .context("cannot start the device")?;
    if !served.started {
        shared::outln!("hwio: stopping: signal before start");
        return Ok(served.result?.exit_code());
    }
    let why = match &served.result {
        Ok(Outcome::Completed) => "run ended".to_string(),
        Ok(Outcome::Interrupted(sig)) => format!("signal {sig}"),
        Err(e) => format!("error: {e}"),
    };
    shared::outln!("hwio: stopping: {why}");
    let n = &served.run.counters;
    shared::outln!(
        "hwio: {} states published, {} commands applied, {} cycles held, {} cycles safe, {} rejected, {} clamped, {} late cycles",
        n.published, n.applied, n.held, n.safe, n.rejected, n.clamped, n.late_cycles
    );
    Ok(served.result.context("the device loop failed")?.exit_code())
}
