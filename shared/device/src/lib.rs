//! The device side of the contract, for any device: the simulated arm
//! (`plant_sim`), real hardware (the `hwio_template` package next to this
//! crate), or a test's stand-in.
//!
//! In the manner of ros2_control's `SystemInterface`, a device implements
//! [`Device`]: [`read`](Device::read) its sensors into a state,
//! [`write`](Device::write) a torque, and optionally the lifecycle hooks
//! (`configure`, `activate`, `deactivate`, `on_error`; by default they do
//! nothing) and its own cycle ([`Device::wait_cycle`]). Everything else is
//! here, once: the ports and the start-up handshake
//! ([`shared::ports::PlantPorts`]), the loop of each mode ([`run`]: lockstep,
//! realtime, triggered) around [`shared::safety::CommandGuard`], the report of
//! the command applied (`applied_age`, `APPLIED_REPORTED`), the stop signal,
//! the real-time settings ([`shared::process::realtime_settings`]) and the
//! outcome ([`serve`]). No plotting, report, controller or CLI code.

mod counters;
mod error;
mod interface;
mod lockstep;
mod realtime;
mod serve;
mod triggered;
pub mod wait;

pub use counters::{Counters, Turnaround};
pub use error::{BoxError, LoopError, ServeError};
pub use interface::Device;
pub use serve::{serve, serve_with, Served, Session};
pub use shared::clock::{now_ns, sleep_until};
pub use shared::process::Outcome;
pub use shared::Mode;
pub use triggered::COMMAND_WINDOW;
pub use wait::{LockstepWait, Placement};

use shared::msg::{state_flags as sf, PlantState};
use shared::ports::PlantPorts;
use shared::safety::CommandGuard;
use shared::Scenario;

/// What one loop keeps from start to end: the counts, the lockstep
/// turnaround and the last reading (for the safe torque after the loop).
pub struct Run {
    /// The counts printed at the end.
    pub counters: Counters,
    /// Lockstep only: from a command accepted to the next state published.
    pub turnaround: Turnaround,
    /// The device's last reading.
    pub last: PlantState,
}

impl Run {
    /// An empty record (allocates the turnaround's histogram now).
    pub fn new() -> Result<Self, LoopError> {
        Ok(Self {
            counters: Counters::default(),
            turnaround: Turnaround::new()?,
            last: PlantState::default(),
        })
    }
}

/// Drives `dev` in `mode` for the scenario's ticks: the one loop of every
/// device. Lockstep: state `k` out, command `k` in, write; simulated time.
/// Realtime: a fixed-rate loop that writes the newest command each period,
/// then reads and publishes. Triggered: the device's cycle, reads and
/// publishes, waits up to [`COMMAND_WINDOW`] of the period for the answer,
/// writes. The caller writes the safe torque after it ([`serve`] does).
/// `wait`: how lockstep waits for the command ([`wait`]).
pub fn run<D: Device>(
    dev: &mut D,
    ports: &PlantPorts,
    scenario: &Scenario,
    mode: Mode,
    run: &mut Run,
    wait: LockstepWait,
) -> Result<Outcome, LoopError> {
    match mode {
        Mode::Lockstep => lockstep::run(dev, ports, scenario, run, wait),
        Mode::Realtime => realtime::run(dev, ports, scenario, run),
        Mode::Triggered => triggered::run(dev, ports, scenario, run),
    }
}

/// The state message of tick `k`: the device's `reading` with the loop's
/// fields set (of the device's flags only `FORCE_CLIPPED` is kept):
/// `SAFE_MODE` when the period that produced it had the safe torque,
/// `APPLIED_REPORTED` with `applied_age` when the device names the command
/// it applied over that period.
fn state_msg(
    k: u64,
    period_s: f64,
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
        applied_age = u32::try_from(k.saturating_sub(a)).unwrap_or(u32::MAX);
    }
    PlantState {
        tick: k,
        stamp_ns: now_ns(),
        t: k as f64 * period_s,
        flags,
        applied_age,
        ..*reading
    }
}

/// What a loop on a clock starts from: the period (ns), the cycles to run
/// (the scenario's ticks plus `runtime.command_timeout_ticks`, so a late
/// controller still gets its timeout), the connection lead (ns) and the
/// first release (one period from now).
struct Clocked {
    period: u64,
    cycles: u64,
    lead: u64,
    start: u64,
}

impl Clocked {
    fn new(scenario: &Scenario) -> Self {
        let rt = &scenario.runtime;
        let period = shared::scenario::RuntimeSpec::period_ns(&scenario.timing);
        Self {
            period,
            cycles: scenario.ticks() + u64::from(rt.command_timeout_ticks),
            lead: rt.connection_lead_ns(&scenario.timing),
            start: now_ns() + period,
        }
    }
}

/// What every loop carries from one tick to the next: the command guard,
/// and of the last write whether it was the safe torque and which command's
/// torque it was (the next state reports both).
struct Loop {
    period_s: f64,
    guard: CommandGuard,
    safe: bool,
    written: Option<u64>,
}

impl Loop {
    fn new(scenario: &Scenario) -> Self {
        Self {
            period_s: scenario.timing.period_s,
            guard: CommandGuard::for_scenario(scenario),
            safe: false,
            written: None,
        }
    }

    /// Reads the device and publishes state `k`; keeps it as `last`, tells
    /// the guard and counts it; returns it.
    fn publish<D: Device>(
        &mut self,
        dev: &mut D,
        ports: &PlantPorts,
        k: u64,
        last: &mut PlantState,
        n: &mut Counters,
    ) -> Result<PlantState, LoopError> {
        let reading = dev.read().map_err(LoopError::Read)?;
        let applied = dev.applied_command(self.written);
        let msg = state_msg(k, self.period_s, &reading, self.safe, applied);
        ports.publish(msg)?;
        *last = msg;
        self.guard.published(k, msg.stamp_ns);
        n.published += 1;
        Ok(msg)
    }

    /// Writes the guard's torque for the period of tick `k`, from state
    /// `from` on (its velocities and force), and counts the period (`fresh`:
    /// a command came for it).
    fn write<D: Device>(
        &mut self,
        dev: &mut D,
        k: u64,
        from: &PlantState,
        fresh: bool,
        n: &mut Counters,
    ) -> Result<(), LoopError> {
        let a = self.guard.torque(k, from.dq, from.f_n);
        n.period(&a, fresh, self.guard.force_trip());
        (self.safe, self.written) = (a.safe, a.command_tick);
        dev.write(&a).map_err(LoopError::Write)
    }
}
