//! The machinery of the hardware I/O template (`src/bin/hwio_template.rs`):
//! the contract's ports and start-up handshake, the clock, the loop of both
//! clocks around [`shared::safety::CommandGuard`], the command line and the
//! exit codes. A device process implements [`Device`] (read the sensors, write
//! the actuators, optionally wait for the device's own cycle) and calls
//! [`main`]; everything here works as it is.

use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::Parser;
use shared::msg::{state_flags as sf, PlantState};
use shared::ports::PlantPorts;
use shared::safety::CommandGuard;
use shared::scenario::RuntimeSpec;
use shared::Scenario;

/// The device behind the contract: the part a user writes.
pub trait Device {
    /// Reads the device's sensors once, at the start of a cycle (right after
    /// [`Device::wait_cycle`]), into the contract's state message, in its
    /// units and frame (docs/CONTRACT.md, `PlantState`): `q`, `dq`, `ee`,
    /// `ee_vel`, `force`, `f_n`, and `state_flags::FORCE_CLIPPED` in `flags`
    /// when the force reading hit the sensor's range. The loop sets the rest
    /// (`tick`, `stamp_ns`, `t`, `penetration` 0, its own flags). Keep it
    /// short and non-allocating; return an error only for a failure the run
    /// cannot survive (the loop then writes the safe torque and stops).
    fn read_sensors(&mut self) -> Result<PlantState>;

    /// Writes joint torques (N·m, counter-clockwise positive), already
    /// validated and clamped to `controller.torque_limit`. `safe` is true for
    /// the safe torque (command timeout, safe stop, shutdown). Called once per
    /// cycle and once more when the process stops.
    fn write_actuators(&mut self, tau: [f64; 2], safe: bool) -> Result<()>;

    /// The command the device applied over the period that produced the
    /// reading just taken ([`Device::read_sensors`]), by the tick it answers:
    /// the state reports it (`applied_age`, `APPLIED_REPORTED`), which is
    /// how the controller measures the loop delay. `written` is the command
    /// the loop wrote for that period ([`Device::write_actuators`]; `None`
    /// for the safe torque and before the first command). The default,
    /// `written`, is right for a device that applies what it is written at
    /// once and holds it; a device that applies a command later (a drive
    /// that takes it one or more cycles after the write) keeps the ticks it
    /// was written and returns the one it applied; `None` when it cannot
    /// tell (the controller then assumes `controller.delay.declared_periods`).
    fn applied_command(&mut self, written: Option<u64>) -> Option<u64> {
        written
    }

    /// Device clock: waits for the next cycle and returns `CLOCK_MONOTONIC`
    /// then. The default sleeps until `deadline_ns`; a device with its own
    /// cycle blocks on it instead (the deadline is then the fallback).
    fn wait_cycle(&mut self, deadline_ns: u64) -> u64 {
        sleep_until(deadline_ns);
        now_ns()
    }
}

/// Device clock: how much of the period the loop waits for the command that
/// answers this cycle's state before it falls back to the last one (hold) or,
/// past the timeout, to the safe torque.
pub const COMMAND_WINDOW: f64 = 0.75;

/// Sleep between polls for the command once the spin phase is over (ns).
const POLL_SLEEP_NS: u64 = 20_000;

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
    /// A fixed-rate cycle per control period (the device's clock).
    Device,
    /// No clock: state `k` out, command `k` in.
    Lockstep,
}

// The contract's clock (CLOCK_MONOTONIC, ns), the absolute sleep and the
// SIGINT/SIGTERM stop flag, as every peer uses them.
pub use shared::clock::{now_ns, sleep_until};
use shared::process::Outcome;
use shared::signal::stop_signal;
use shared::Mode;

/// Counters printed at the end.
#[derive(Debug, Default, Clone, Copy)]
struct Counters {
    published: u64,
    applied: u64,
    held: u64,
    safe: u64,
    rejected: u64,
    clamped: u64,
    late_cycles: u64,
}

/// The state message of cycle `tick`: the device's reading with the loop's
/// fields set (of the device's flags only `FORCE_CLIPPED` is kept): `safe`
/// when the period that produced it had the safe torque, `applied` the tick
/// of the command written to the actuators for that period (reported as
/// `applied_age` with `APPLIED_REPORTED`).
fn state_msg(
    tick: u64,
    t: f64,
    reading: &PlantState,
    safe: bool,
    applied: Option<u64>,
) -> PlantState {
    let mut flags = reading.flags & sf::FORCE_CLIPPED;
    if safe {
        flags |= sf::SAFE_MODE;
    }
    let mut applied_age = 0;
    if let Some(a) = applied {
        flags |= sf::APPLIED_REPORTED;
        applied_age = u32::try_from(tick.saturating_sub(a)).unwrap_or(u32::MAX);
    }
    PlantState {
        tick,
        stamp_ns: now_ns(),
        t,
        penetration: 0.0,
        flags,
        applied_age,
        ..*reading
    }
}

/// The loop of both clocks: cycle `k` reads, publishes, waits for the command
/// answering tick `k` (lockstep: until the timeout, an error; device clock:
/// until [`COMMAND_WINDOW`] of the period), then writes the actuators.
fn run_loop<D: Device>(
    ports: &PlantPorts,
    scenario: &Scenario,
    clock: Clock,
    dev: &mut D,
    n: &mut Counters,
    last: &mut PlantState,
) -> Result<Outcome> {
    let rt = &scenario.runtime;
    let period = RuntimeSpec::period_ns(&scenario.timing);
    let mut guard = CommandGuard::for_scenario(scenario);
    let cycles = match clock {
        Clock::Lockstep => scenario.ticks(),
        Clock::Device => scenario.ticks() + u64::from(rt.command_timeout_ticks),
    };
    let start = now_ns() + period;
    let mut k = 0u64;
    let mut was_safe = false;
    // The command written to the actuators for the last period (the tick
    // it answers; none for the safe torque).
    let mut applied_tick = None;
    let mut trip_told = false;
    while k < cycles {
        let release = start + k * period;
        if clock == Clock::Device {
            let lead = rt.connection_lead_ns(&scenario.timing);
            if lead > 0 && release.saturating_sub(lead) > now_ns() {
                sleep_until(release - lead);
                ports.update_connections();
            }
            let woke = dev.wait_cycle(release);
            if woke >= release + period {
                // Overran a whole cycle: skip forward (the device did not wait).
                let behind = (woke - release) / period;
                n.late_cycles += behind;
                k += behind;
            }
        }
        if let Some(sig) = stop_signal() {
            return Ok(Outcome::Interrupted(sig));
        }
        *last = dev.read_sensors().context("read_sensors failed")?;
        let t = k as f64 * scenario.timing.period_s;
        let applied = dev.applied_command(applied_tick);
        let msg = state_msg(k, t, last, was_safe, applied);
        ports.publish(msg)?;
        guard.published(k, msg.stamp_ns);
        n.published += 1;
        if clock == Clock::Device {
            // After the state is out, as plant_sim does: a peer that joined
            // or left is paid here, not in the next cycle's publish.
            ports.update_connections();
        }

        // Wait for the command answering tick k.
        let wait_until = match clock {
            Clock::Lockstep => now_ns() + rt.lockstep_timeout_ms * 1_000_000,
            Clock::Device => release + (period as f64 * COMMAND_WINDOW) as u64,
        };
        let mut answered = false;
        let wait_start = now_ns();
        loop {
            while let Some(c) = ports.next_command()? {
                match guard.offer(&c, k, now_ns(), k) {
                    Ok(clamped) => {
                        n.applied += 1;
                        n.clamped += u64::from(clamped);
                        answered |= c.tick == k;
                    }
                    Err(_) => n.rejected += 1,
                }
            }
            if answered || guard.safe_stop() || stop_signal().is_some() {
                break;
            }
            let now = now_ns();
            if now >= wait_until {
                break;
            }
            // Spin briefly (the answer usually takes a few µs), then sleep in
            // short steps: yielding on a loaded machine can lose the CPU for
            // milliseconds, which a device cycle cannot afford.
            if now - wait_start < rt.poll_spin_ns {
                std::hint::spin_loop();
            } else {
                sleep_until((now + POLL_SLEEP_NS).min(wait_until));
            }
        }
        if let Some(sig) = stop_signal() {
            return Ok(Outcome::Interrupted(sig));
        }
        if clock == Clock::Lockstep && !answered && !guard.safe_stop() {
            bail!(
                "lockstep: no valid command for tick {k} within {} ms: the controller stopped or is stuck",
                rt.lockstep_timeout_ms
            );
        }
        let applied = guard.torque(k, last.dq, last.f_n);
        let (tau, safe) = (applied.tau, applied.safe);
        if let (Some(trip), false) = (guard.force_trip(), trip_told) {
            trip_told = true;
            shared::errln!("hwio: {trip}");
        }
        if safe {
            n.safe += 1;
        } else if !answered {
            n.held += 1;
        }
        was_safe = safe;
        applied_tick = applied.command_tick;
        dev.write_actuators(tau, safe)
            .context("write_actuators failed")?;
        if guard.final_seen() {
            break;
        }
        k += 1;
    }
    // The run is over: leave the device in its safe state.
    dev.write_actuators(guard.safe_torque(last.dq), true)
        .context("write_actuators failed")?;
    Ok(Outcome::Completed)
}

fn run<D: Device>(args: &Args, make: impl FnOnce(&Scenario) -> D) -> Result<ExitCode> {
    let clock = match args.mode {
        None => args.clock,
        Some(Mode::Lockstep) => Clock::Lockstep,
        Some(Mode::Realtime | Mode::Triggered) => Clock::Device,
    };
    let scenario = args.run.load()?;
    let mut dev = make(&scenario);
    let ports = PlantPorts::open(
        "hwio",
        &args.run.prefix,
        scenario.runtime.logger_buffer_for(clock == Clock::Lockstep),
    )?;
    shared::errln!(
        "hwio: waiting for a controller on `{p}/command` and {n} subscriber(s) on `{p}/state` ...",
        p = args.run.prefix,
        n = args.wait_subscribers
    );
    if let Some(sig) = ports
        .wait_for_controller_or_stop(args.wait_subscribers, scenario.runtime.startup_timeout_ms)?
    {
        shared::outln!("hwio: stopping: signal before start");
        return Ok(Outcome::Interrupted(sig).exit_code());
    }
    shared::outln!(
        "hwio: ready: prefix {} clock {:?} period {} s ticks {}",
        args.run.prefix,
        clock,
        scenario.timing.period_s,
        scenario.ticks()
    );
    // Held until the loop ends: dropping it ends the CPU-latency request.
    let mut _grant = None;
    if clock == Clock::Device {
        let g = shared::process::realtime_settings(&scenario.runtime);
        for d in &g.degraded {
            shared::errln!("hwio: degraded: {d}");
        }
        _grant = Some(g);
    }
    let mut n = Counters::default();
    let mut last = PlantState::default();
    let result = run_loop(&ports, &scenario, clock, &mut dev, &mut n, &mut last);
    if result.is_err() || matches!(result, Ok(Outcome::Interrupted(_))) {
        // Best effort: the device must not keep the last command.
        let guard = CommandGuard::for_scenario(&scenario);
        let _ = dev.write_actuators(guard.safe_torque(last.dq), true);
    }
    let why = match &result {
        Ok(Outcome::Completed) => "run ended".to_string(),
        Ok(Outcome::Interrupted(sig)) => format!("signal {sig}"),
        Err(e) => format!("error: {e:#}"),
    };
    shared::outln!("hwio: stopping: {why}");
    shared::outln!(
        "hwio: {} states published, {} commands applied, {} cycles held, {} cycles safe, {} rejected, {} clamped, {} late cycles",
        n.published, n.applied, n.held, n.safe, n.rejected, n.clamped, n.late_cycles
    );
    drop(ports);
    Ok(result?.exit_code())
}

/// The whole process: parses the command line, builds the device with `make`
/// from the scenario, runs, and maps the outcome to the exit code (0 run ended,
/// 1 run-time failure, 2 bad arguments or scenario, 128 + signal).
pub fn main<D: Device>(make: impl FnOnce(&Scenario) -> D) -> ExitCode {
    shared::process::main::<Args>("hwio", &shared::signal::STOP_SIGNALS, |args| {
        run(args, make)
    })
}
