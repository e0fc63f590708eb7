//! `hwio_template`: a hardware I/O process for the fnnpid controller, complete
//! but for two functions — [`read_sensors`] and [`write_actuators`] — which
//! talk to the device. Everything else (the contract's ports and start-up
//! handshake, the clock, command validation, the command timeout with its safe
//! torque, the stop on SIGTERM/SIGINT) is done and works as it is: out of the
//! box the two functions drive a built-in loopback "device" (a small two-link
//! arm pressing on a spring surface, [`Loopback`]), so the real `controller`
//! and `logger` close the loop with it before a line is changed.
//!
//! ```text
//! hwio_template --scenario FILE --prefix PREFIX [--clock device|lockstep] [--wait-subscribers N]
//! hwio_template --scenario FILE --prefix PREFIX --mode lockstep|realtime|triggered [--wait-subscribers N]
//! ```
//!
//! `--mode` is what `fnnpid run --plant` passes: `lockstep` is `--clock
//! lockstep`, `realtime` and `triggered` are `--clock device`.
//!
//! * `--clock device` (default): the device owns the clock. One cycle per
//!   control period on absolute `CLOCK_MONOTONIC` deadlines (on real hardware:
//!   wait for the device's own cycle instead, see [`wait_cycle`]): read the
//!   sensors, publish the state, wait for the command answering it until
//!   [`COMMAND_WINDOW`] of the period has passed, write the actuators. Run the
//!   controller with `--mode triggered` (it releases on each new state) or
//!   `--mode realtime` (it keeps its own clock).
//! * `--clock lockstep`: no clock; publish state `k`, wait for command `k`
//!   (up to `runtime.lockstep_timeout_ms`), apply it. Controller `--mode lockstep`.
//!
//! Safety, in every mode (docs/HARDWARE.md, docs/CONTRACT.md):
//! * a command is *rejected* (counted, never applied) when a torque is not
//!   finite, when it answers a tick this process has not published yet, when it
//!   is older than the last one applied, or when its `state_stamp_ns` is not the
//!   stamp this process published for that tick (a command of another run);
//! * torques beyond `controller.torque_limit` are clamped (counted);
//! * after `runtime.command_timeout_ticks` cycles without a fresh command, or
//!   on a command flagged `SAFE_STOP`, the device gets the safe torque (zero
//!   plus joint damping `runtime.safe_damping`) and the state carries `SAFE_MODE`;
//! * SIGTERM/SIGINT: the safe torque is written once more, the process says
//!   `hwio: stopping: …` and drops its ports (peers see the `state` publisher
//!   go); a command flagged `FINAL` ends the run the same way after it is applied.
//!
//! Ready announcement: ports are created `command` subscriber first, then the
//! `state` publisher; the process waits until a controller's `command` publisher
//! exists and `state` has `--wait-subscribers` subscribers, then prints
//! `hwio: ready: prefix …` and publishes state 0.
//!
//! Exit codes: 0 run ended (FINAL or all ticks), 1 run-time failure, 2 bad
//! arguments or scenario, 130/143 stopped by SIGINT/SIGTERM.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::Parser;
use nalgebra::Vector2;
use shared::clock::{now_ns, sleep_until};
use shared::msg::{
    command_flags as cf, state_flags as sf, CommandReject, JointCommand, PlantState,
};
use shared::ports::{Handshake, PlantPorts as Ports};
use shared::process::Usage;
use shared::scenario::RuntimeSpec;
use shared::services;
use shared::signal::{exit_code, stop_signal};
use shared::{Mode, Scenario};

// ============================================================================
// EDIT HERE: the two functions that talk to your device.
// ============================================================================

/// One reading of the device's sensors, in the contract's units and frame
/// (docs/CONTRACT.md, `PlantState`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sensors {
    /// Joint angles (rad): θ1 from +x, θ2 relative to link 1.
    pub q: [f64; 2],
    /// Joint velocities (rad/s).
    pub dq: [f64; 2],
    /// End-effector position (m), world frame (forward kinematics is fine).
    pub ee: [f64; 2],
    /// End-effector velocity (m/s), world frame.
    pub ee_vel: [f64; 2],
    /// Measured contact force on the end-effector (N), world frame.
    pub force: [f64; 2],
    /// Measured normal force (N), >= 0 when pressing.
    pub f_n: f64,
    /// The force reading hit the sensor's range.
    pub force_clipped: bool,
}

/// EDIT ME (1 of 2): read the device's sensors once, at the start of a cycle.
///
/// Called once per cycle, on the loop thread, right after [`wait_cycle`]. Keep
/// it short and non-allocating. Return an error only for a failure the run
/// cannot survive (the loop then writes the safe torque and stops).
///
/// The template's version reads the loopback model, which advances by one
/// control period of its own time on each read.
fn read_sensors(dev: &mut Loopback) -> Result<Sensors> {
    dev.advance();
    Ok(dev.sensors())
}

/// EDIT ME (2 of 2): write joint torques (N·m, counter-clockwise positive) to
/// the device's actuators. `safe` is true when this is the safe torque (command
/// timeout, safe stop, shutdown) rather than a controller command: a real
/// device may switch to its own brake or hold mode then.
///
/// Called once per cycle and once more when the process stops; the torque was
/// already validated and clamped to `controller.torque_limit`.
fn write_actuators(dev: &mut Loopback, tau: [f64; 2], safe: bool) -> Result<()> {
    let _ = safe;
    dev.tau = Vector2::new(tau[0], tau[1]);
    Ok(())
}

/// On real hardware with its own cycle (EtherCAT distributed clocks, a robot
/// streaming at 1 kHz), replace the body by "block until the device's next
/// cycle" and return `CLOCK_MONOTONIC` at that instant; the deadline is then
/// only the fallback for a device that went silent.
fn wait_cycle(deadline_ns: u64) -> u64 {
    sleep_until(deadline_ns);
    now_ns()
}

// ============================================================================
// The built-in loopback device: delete it with the two functions above.
// ============================================================================

/// A small model standing in for the device: the scenario's two-link arm,
/// integrated with semi-implicit Euler in 10 substeps per period, pressing on
/// the scenario's surface (linear spring-damper, never pulling). Deterministic,
/// and different enough from `plant_sim` to show that the controller does not
/// care who is behind the contract.
pub struct Loopback {
    arm: plant_sim::model::Arm,
    surface: plant_sim::contact::Surface,
    q: Vector2<f64>,
    dq: Vector2<f64>,
    /// Torque last written by [`write_actuators`].
    pub tau: Vector2<f64>,
    dt: f64,
    substeps: u32,
    first: bool,
}

impl Loopback {
    /// The device in the scenario's initial state.
    pub fn new(scenario: &Scenario) -> Self {
        let substeps = 10;
        Self {
            arm: plant_sim::model::Arm::new(&scenario.arm),
            surface: plant_sim::contact::Surface::new(&scenario.surface),
            q: Vector2::from(scenario.initial.q),
            dq: Vector2::from(scenario.initial.dq),
            tau: Vector2::zeros(),
            dt: scenario.timing.period_s / f64::from(substeps),
            substeps,
            first: true,
        }
    }

    /// Moves the model one period ahead under the last torque (not on the
    /// first read: that one is the initial state).
    fn advance(&mut self) {
        if std::mem::take(&mut self.first) {
            return;
        }
        for _ in 0..self.substeps {
            let ee = self.arm.fk(&self.q);
            let v = self.arm.ee_velocity(&self.q, &self.dq);
            let contact = self.surface.force(&ee, &v);
            let jt = self.arm.jacobian(&self.q).transpose();
            let total = self.tau + jt * contact.force;
            let ddq = self.arm.forward_dynamics(&self.q, &self.dq, &total);
            self.dq += ddq * self.dt;
            self.q += self.dq * self.dt;
        }
    }

    fn sensors(&self) -> Sensors {
        let ee = self.arm.fk(&self.q);
        let v = self.arm.ee_velocity(&self.q, &self.dq);
        let c = self.surface.force(&ee, &v);
        Sensors {
            q: [self.q.x, self.q.y],
            dq: [self.dq.x, self.dq.y],
            ee: [ee.x, ee.y],
            ee_vel: [v.x, v.y],
            force: [c.force.x, c.force.y],
            f_n: c.normal,
            force_clipped: false,
        }
    }
}

// ============================================================================
// Below: the contract, the clock and the safety logic. No need to edit.
// ============================================================================

/// Device clock: how much of the period the loop waits for the command that
/// answers this cycle's state before it falls back to the last one (hold) or,
/// past the timeout, to the safe torque.
pub const COMMAND_WINDOW: f64 = 0.75;

/// Sleep between polls for the command once the spin phase is over (ns).
const POLL_SLEEP_NS: u64 = 20_000;

/// Stamps of the last published states, by tick, to match commands against.
const STAMP_RING: usize = 64;

/// Command line.
#[derive(Debug, Parser)]
#[command(
    name = "hwio_template",
    version,
    about = "Hardware I/O process template (loopback device built in)"
)]
struct Args {
    /// Scenario file (TOML): period, timeouts, torque limit, safe damping; the
    /// controller must run the same file.
    #[arg(long)]
    scenario: PathBuf,
    /// Run prefix: every service name starts with it.
    #[arg(long)]
    prefix: String,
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

/// Why a command was not applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reject {
    /// The contract's rule (`JointCommand::check`): non-finite torque, tick
    /// backwards or beyond the newest state, stamp from the future.
    Contract(CommandReject),
    /// `state_stamp_ns` is not the stamp this process published for that tick.
    ForeignStamp,
}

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

/// Command acceptance and the timeout, independent of IPC and clock.
struct Guard {
    stamps: [(u64, u64); STAMP_RING],
    last_applied: Option<u64>,
    last_tau: [f64; 2],
    last_fresh_cycle: Option<u64>,
    timeout_cycles: u64,
    torque_limit: f64,
    safe_damping: f64,
    safe_stop: bool,
    final_seen: bool,
}

impl Guard {
    fn new(rt: &RuntimeSpec, torque_limit: f64) -> Self {
        Self {
            stamps: [(u64::MAX, 0); STAMP_RING],
            last_applied: None,
            last_tau: [0.0; 2],
            last_fresh_cycle: None,
            timeout_cycles: u64::from(rt.command_timeout_ticks),
            torque_limit,
            safe_damping: rt.safe_damping,
            safe_stop: false,
            final_seen: false,
        }
    }

    fn published(&mut self, tick: u64, stamp: u64) {
        self.stamps[(tick % STAMP_RING as u64) as usize] = (tick, stamp);
    }

    /// Accepts `c` (published states up to `newest_tick`, clock at `now`) or
    /// says why not.
    fn check(&self, c: &JointCommand, newest_tick: u64, now: u64) -> Result<(), Reject> {
        c.check(self.last_applied, newest_tick, now)
            .map_err(Reject::Contract)?;
        let (t, stamp) = self.stamps[(c.tick % STAMP_RING as u64) as usize];
        if c.state_stamp_ns != 0 && t == c.tick && stamp != c.state_stamp_ns {
            return Err(Reject::ForeignStamp);
        }
        Ok(())
    }

    /// Takes an accepted command at `cycle`; returns the torque clamped to the limit.
    fn accept(&mut self, c: &JointCommand, cycle: u64, n: &mut Counters) {
        let lim = self.torque_limit;
        let mut tau = c.tau;
        for x in &mut tau {
            if x.abs() > lim {
                *x = x.clamp(-lim, lim);
                n.clamped += 1;
            }
        }
        self.last_applied = Some(c.tick);
        self.last_tau = tau;
        self.last_fresh_cycle = Some(cycle);
        self.safe_stop |= c.flags & cf::SAFE_STOP != 0;
        self.final_seen |= c.flags & cf::FINAL != 0;
        n.applied += 1;
    }

    /// The torque for `cycle` and whether it is the safe one.
    fn torque(&self, cycle: u64, s: &Sensors) -> ([f64; 2], bool) {
        let timed_out = self
            .last_fresh_cycle
            .is_none_or(|f| cycle.saturating_sub(f) > self.timeout_cycles);
        if self.safe_stop || (timed_out && cycle > 0) {
            (self.safe_torque(s), true)
        } else {
            (self.last_tau, false)
        }
    }

    /// Zero torque plus joint damping.
    fn safe_torque(&self, s: &Sensors) -> [f64; 2] {
        [-self.safe_damping * s.dq[0], -self.safe_damping * s.dq[1]]
    }
}

/// How the loop ended.
enum Outcome {
    Completed,
    Interrupted(i32),
}

fn state_msg(tick: u64, t: f64, s: &Sensors, safe: bool) -> PlantState {
    let mut flags = 0;
    if s.force_clipped {
        flags |= sf::FORCE_CLIPPED;
    }
    if safe {
        flags |= sf::SAFE_MODE;
    }
    PlantState {
        tick,
        stamp_ns: now_ns(),
        t,
        q: s.q,
        dq: s.dq,
        ee: s.ee,
        ee_vel: s.ee_vel,
        force: s.force,
        f_n: s.f_n,
        penetration: 0.0,
        flags,
        reserved: 0,
    }
}

/// The loop of both clocks: cycle `k` reads, publishes, waits for the command
/// answering tick `k` (lockstep: until the timeout, an error; device clock:
/// until [`COMMAND_WINDOW`] of the period), then writes the actuators.
fn run_loop(
    ports: &Ports,
    scenario: &Scenario,
    clock: Clock,
    dev: &mut Loopback,
    n: &mut Counters,
) -> Result<Outcome> {
    let rt = &scenario.runtime;
    let period = RuntimeSpec::period_ns(&scenario.timing);
    let mut guard = Guard::new(rt, scenario.controller.torque_limit);
    let cycles = match clock {
        Clock::Lockstep => scenario.ticks(),
        Clock::Device => scenario.ticks() + u64::from(rt.command_timeout_ticks),
    };
    let start = now_ns() + period;
    let mut k = 0u64;
    let mut last = Sensors::default();
    let mut was_safe = false;
    while k < cycles {
        let release = start + k * period;
        if clock == Clock::Device {
            let lead = rt.connection_lead_ns(&scenario.timing);
            if lead > 0 && release.saturating_sub(lead) > now_ns() {
                sleep_until(release - lead);
                ports.update_connections();
            }
            let woke = wait_cycle(release);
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
        last = read_sensors(dev).context("read_sensors failed")?;
        let t = k as f64 * scenario.timing.period_s;
        let msg = state_msg(k, t, &last, was_safe);
        ports.publish(msg)?;
        guard.published(k, msg.stamp_ns);
        n.published += 1;

        // Wait for the command answering tick k.
        let wait_until = match clock {
            Clock::Lockstep => now_ns() + rt.lockstep_timeout_ms * 1_000_000,
            Clock::Device => release + (period as f64 * COMMAND_WINDOW) as u64,
        };
        let mut answered = false;
        let wait_start = now_ns();
        loop {
            while let Some(c) = ports.next_command()? {
                match guard.check(&c, k, now_ns()) {
                    Ok(()) => {
                        guard.accept(&c, k, n);
                        answered |= c.tick == k;
                    }
                    Err(_) => n.rejected += 1,
                }
            }
            if answered || guard.safe_stop || stop_signal().is_some() {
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
        if clock == Clock::Lockstep && !answered && !guard.safe_stop {
            bail!(
                "lockstep: no valid command for tick {k} within {} ms: the controller stopped or is stuck",
                rt.lockstep_timeout_ms
            );
        }
        let (tau, safe) = guard.torque(k, &last);
        if safe {
            n.safe += 1;
        } else if !answered {
            n.held += 1;
        }
        was_safe = safe;
        write_actuators(dev, tau, safe).context("write_actuators failed")?;
        if guard.final_seen {
            break;
        }
        k += 1;
    }
    // The run is over: leave the device in its safe state.
    write_actuators(dev, guard.safe_torque(&last), true).context("write_actuators failed")?;
    Ok(Outcome::Completed)
}

fn run(args: &Args) -> Result<ExitCode> {
    let clock = match args.mode {
        None => args.clock,
        Some(Mode::Lockstep) => Clock::Lockstep,
        Some(Mode::Realtime | Mode::Triggered) => Clock::Device,
    };
    services::validate_prefix(&args.prefix).map_err(Usage)?;
    let scenario = Scenario::load(&args.scenario).map_err(|e| Usage(e.to_string()))?;
    let mut dev = Loopback::new(&scenario);
    let ports = Ports::open(
        "hwio",
        &args.prefix,
        scenario.runtime.logger_buffer_for(clock == Clock::Lockstep),
    )?;
    eprintln!(
        "hwio: waiting for a controller on `{p}/command` and {n} subscriber(s) on `{p}/state` ...",
        p = args.prefix,
        n = args.wait_subscribers
    );
    let timeout_ms = scenario.runtime.startup_timeout_ms;
    if ports.wait_for_controller(args.wait_subscribers, timeout_ms, || true)? != Handshake::Ready {
        println!("hwio: stopping: signal before start");
        return Ok(ExitCode::from(130));
    }
    println!(
        "hwio: ready: prefix {} clock {:?} period {} s ticks {}",
        args.prefix,
        clock,
        scenario.timing.period_s,
        scenario.ticks()
    );
    // Held until the loop ends: dropping it ends the CPU-latency request.
    let mut _grant = None;
    if clock == Clock::Device {
        let g = shared::process::realtime_settings(&scenario.runtime);
        for d in &g.degraded {
            eprintln!("hwio: degraded: {d}");
        }
        _grant = Some(g);
    }
    let mut n = Counters::default();
    let result = run_loop(&ports, &scenario, clock, &mut dev, &mut n);
    if result.is_err() || matches!(result, Ok(Outcome::Interrupted(_))) {
        // Best effort: the device must not keep the last command.
        let s = dev.sensors();
        let safe = [
            -scenario.runtime.safe_damping * s.dq[0],
            -scenario.runtime.safe_damping * s.dq[1],
        ];
        let _ = write_actuators(&mut dev, safe, true);
    }
    let why = match &result {
        Ok(Outcome::Completed) => "run ended".to_string(),
        Ok(Outcome::Interrupted(sig)) => format!("signal {sig}"),
        Err(e) => format!("error: {e:#}"),
    };
    println!("hwio: stopping: {why}");
    println!(
        "hwio: {} states published, {} commands applied, {} cycles held, {} cycles safe, {} rejected, {} clamped, {} late cycles",
        n.published, n.applied, n.held, n.safe, n.rejected, n.clamped, n.late_cycles
    );
    drop(ports);
    Ok(match result? {
        Outcome::Completed => ExitCode::SUCCESS,
        Outcome::Interrupted(sig) => ExitCode::from(exit_code(sig)),
    })
}

fn main() -> ExitCode {
    shared::process::main::<Args>("hwio", &shared::signal::STOP_SIGNALS, run)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn guard() -> Guard {
        Guard::new(&RuntimeSpec::default(), 20.0)
    }

    fn cmd(tick: u64, stamp: u64, tau: [f64; 2]) -> JointCommand {
        JointCommand {
            tick,
            state_stamp_ns: stamp,
            tau,
            ..JointCommand::default()
        }
    }

    #[test]
    fn rejects_bad_commands() {
        let mut g = guard();
        let mut n = Counters::default();
        g.published(3, 100);
        assert_eq!(
            g.check(&cmd(3, 100, [f64::NAN, 0.0]), 3, 0),
            Err(Reject::Contract(CommandReject::NonFinite))
        );
        assert_eq!(
            g.check(&cmd(4, 0, [0.0, 0.0]), 3, 0),
            Err(Reject::Contract(CommandReject::AheadOfState {
                tick: 4,
                newest_state: 3
            }))
        );
        assert_eq!(
            g.check(&cmd(3, 999, [0.0, 0.0]), 3, 0),
            Err(Reject::ForeignStamp)
        );
        let future = JointCommand {
            stamp_ns: 1_000_000,
            ..cmd(3, 100, [1.0, 2.0])
        };
        assert!(matches!(
            g.check(&future, 3, 0),
            Err(Reject::Contract(CommandReject::FromTheFuture { .. }))
        ));
        assert_eq!(g.check(&cmd(3, 100, [1.0, 2.0]), 3, 0), Ok(()));
        g.accept(&cmd(3, 100, [1.0, 2.0]), 3, &mut n);
        assert_eq!(
            g.check(&cmd(2, 0, [0.0, 0.0]), 3, 0),
            Err(Reject::Contract(CommandReject::Backwards {
                tick: 2,
                last: 3
            }))
        );
    }

    #[test]
    fn clamps_and_times_out_to_the_safe_torque() {
        let mut g = guard();
        let mut n = Counters::default();
        g.accept(&cmd(0, 0, [50.0, -1.0]), 0, &mut n);
        assert_eq!(n.clamped, 1);
        let s = Sensors {
            dq: [1.0, -2.0],
            ..Sensors::default()
        };
        assert_eq!(g.torque(5, &s), ([20.0, -1.0], false));
        let limit = u64::from(RuntimeSpec::default().command_timeout_ticks);
        let (tau, safe) = g.torque(limit + 1, &s);
        assert!(safe);
        assert_eq!(tau, [-2.0, 4.0]);
        g.accept(
            &JointCommand {
                flags: cf::SAFE_STOP,
                ..cmd(1, 0, [3.0, 3.0])
            },
            1,
            &mut n,
        );
        assert!(g.torque(1, &s).1, "safe stop wins over a fresh command");
    }
}
