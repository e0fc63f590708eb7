//! The plant process glue: iceoryx2 ports, the start-up handshake, and the
//! lockstep and realtime loops around the pure [`Plant`].
//!
//! Lockstep: publish state `k`, wait for the command with `tick == k`, step,
//! repeat; simulated time, no clock. Realtime: a fixed-rate loop on
//! `CLOCK_MONOTONIC` (absolute sleeps); at each period it applies the newest
//! command, steps, and publishes. Which command is taken, the clamp, the hold,
//! the command timeout, `SAFE_STOP` and the device force limit (zero torque
//! plus joint damping, flagged `SAFE_MODE`) are
//! [`shared::safety::CommandGuard`]'s, in both loops. Every state reports the
//! command applied over the period that produced it (`applied_age`,
//! `APPLIED_REPORTED`; [`Plant::step_command`] carries its tick through the
//! device's command delay). The lockstep loop also measures its
//! [`Turnaround`] per tick.

use anyhow::{bail, Context, Result};
use hdrhistogram::Histogram;
use nalgebra::Vector2;
use plant_sim::{Plant, PlantSample};
use shared::clock::{poll_until, sleep_until};
use shared::msg::state_flags as sf;
use shared::ports::PlantPorts;
pub use shared::process::Outcome;
use shared::safety::{Applied, CommandGuard, Refusal};
use shared::scenario::RuntimeSpec;
use shared::Mode;
use shared::Scenario;

/// The plant's two loops (`--mode`). There is no triggered loop: in a
/// triggered run the device owns the clock, which is what the realtime loop
/// does ([`Mode::plant_sim_mode`], by which the launcher starts it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantLoop {
    /// State `k` out, command `k` in, step: simulated time.
    Lockstep,
    /// A fixed-rate loop on `CLOCK_MONOTONIC`.
    Realtime,
}

impl PlantLoop {
    /// `--mode`: `lockstep` or `realtime`; `triggered` is refused with what
    /// to run instead.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s.parse::<Mode>()? {
            Mode::Lockstep => Ok(Self::Lockstep),
            Mode::Realtime => Ok(Self::Realtime),
            Mode::Triggered => Err(format!(
                "`{s}`: plant_sim has no triggered mode (run `realtime`: a triggered controller follows it)"
            )),
        }
    }
}

pub use shared::clock::now_ns;
pub use shared::signal::stop_signal;

/// The plant's ports ([`PlantPorts`], node `plant`), publishing
/// [`PlantSample`]s.
pub struct Ports(PlantPorts);

impl std::ops::Deref for Ports {
    type Target = PlantPorts;
    fn deref(&self) -> &PlantPorts {
        &self.0
    }
}

impl Ports {
    /// Opens the services of `prefix` and creates the ports.
    pub fn open(prefix: &str, logger_buffer: usize) -> Result<Self> {
        Ok(Self(PlantPorts::open("plant", prefix, logger_buffer)?))
    }

    /// The start-up handshake ([`PlantPorts::wait_for_controller_or_stop`]:
    /// the plant has no check of its own to give up on): `None` when the
    /// controller is there, or the stop signal that ended the wait.
    pub fn wait_for_controller(&self, subscribers: usize, timeout_ms: u64) -> Result<Option<i32>> {
        let p = self.prefix();
        shared::errln!(
            "plant: waiting for a controller on `{p}/command` (and {subscribers} subscriber(s) on `{p}/state`) ..."
        );
        Ok(self
            .0
            .wait_for_controller_or_stop(subscribers, timeout_ms)?)
    }

    /// Publishes `s`; returns its `stamp_ns` (for the command guard).
    fn publish(&self, s: &PlantSample, flags: u32) -> Result<u64> {
        let msg = s.to_state(now_ns(), flags);
        self.0.publish(msg)?;
        Ok(msg.stamp_ns)
    }
}

/// Counters the plant reports at the end.
#[derive(Debug, Default, Clone, Copy)]
pub struct PlantStats {
    /// States published.
    pub published: u64,
    /// Commands applied (fresh).
    pub applied: u64,
    /// Commands rejected ([`CommandGuard::check`]: non-finite torque, tick
    /// backwards or beyond the newest state, stamp from the future, a
    /// `state_stamp_ns` this plant did not publish).
    pub rejected: u64,
    /// Why the last rejected command was rejected.
    pub last_reject: Option<Refusal>,
    /// Joint torques clamped to `controller.torque_limit`.
    pub clamped: u64,
    /// Periods spent in the safe behaviour.
    pub safe_ticks: u64,
    /// The device force limit's trip was printed.
    trip_told: bool,
}

impl PlantStats {
    /// Counts the torque of one period, and prints the device force limit's
    /// trip the first time it happens (`plant: device force limit: …`).
    fn applying(&mut self, a: &Applied, guard: &CommandGuard) {
        if a.safe {
            self.safe_ticks += 1;
        }
        if let (Some(trip), false) = (guard.force_trip(), self.trip_told) {
            self.trip_told = true;
            shared::errln!("plant: {trip}");
        }
    }
}

/// The plant's turnaround in lockstep: from the moment command `k` is
/// accepted to the moment state `k + 1` is published (step, sample and
/// publish; `CLOCK_MONOTONIC`, ns). The last command has no state after it,
/// so a run of `n` applied commands measures `n - 1` turnarounds.
pub struct Turnaround(Histogram<u64>);

impl Turnaround {
    /// An empty record, sized for turnarounds up to 60 s: recording into it
    /// does not allocate.
    pub fn new() -> Result<Self> {
        let h = Histogram::new_with_bounds(1, 60_000_000_000, 3)
            .context("cannot create the turnaround histogram")?;
        Ok(Self(h))
    }

    /// The end-of-run line
    /// `plant: turnaround_ns p50=… p90=… p99=… max=… count=…` (the bench
    /// reads it from the plant's log).
    pub fn line(&self) -> String {
        let h = &self.0;
        format!(
            "plant: turnaround_ns p50={} p90={} p99={} max={} count={}",
            h.value_at_quantile(0.5),
            h.value_at_quantile(0.9),
            h.value_at_quantile(0.99),
            h.max(),
            h.len()
        )
    }
}

/// Lockstep: state `k` out, command `k` in, step; `ticks` times. Each
/// [`Turnaround`] is recorded into `turnaround`.
pub fn run_lockstep(
    ports: &Ports,
    scenario: &Scenario,
    stats: &mut PlantStats,
    turnaround: &mut Turnaround,
) -> Result<Outcome> {
    let mut plant = Plant::new(scenario);
    let rt = &scenario.runtime;
    let mut guard = CommandGuard::for_scenario(scenario);
    let timeout = rt.lockstep_timeout_ms * 1_000_000;
    // When the previous tick's command was accepted.
    let mut accepted: Option<u64> = None;
    let mut flags = 0u32;
    for k in 0..scenario.ticks() {
        let s = plant.sample();
        let stamp = ports.publish(&s, flags)?;
        if let Some(t) = accepted {
            turnaround.0.saturating_record(now_ns().saturating_sub(t));
        }
        guard.published(k, stamp);
        stats.published += 1;
        let deadline = now_ns() + timeout;
        let mut rejected = 0;
        let mut last_reject = None;
        let cmd = poll_until::<_, anyhow::Error>(rt.poll_spin_ns, deadline, || {
            while let Some(c) = ports.next_command()? {
                // Another tick is no error in lockstep (a late answer to an
                // earlier state); bad content is.
                match guard.check(&c, k, now_ns()) {
                    Ok(()) if c.tick == k => return Ok(Some(c)),
                    Ok(()) => {}
                    Err(r) => last_reject = Some(r),
                }
                rejected += 1;
            }
            Ok(None)
        })?;
        stats.rejected += rejected;
        if last_reject.is_some() {
            stats.last_reject = last_reject;
        }
        if let Some(sig) = stop_signal() {
            return Ok(Outcome::Interrupted(sig));
        }
        let Some(c) = cmd else {
            bail!(
                "lockstep: no command for tick {k} within {} ms: the controller stopped or is stuck",
                rt.lockstep_timeout_ms
            );
        };
        stats.clamped += u64::from(guard.accept(&c, k));
        accepted = Some(now_ns());
        if guard.safe_stop() {
            bail!("the controller commanded a safe stop at tick {k}");
        }
        let a = guard.torque(k, [s.dq.x, s.dq.y], s.f_n);
        stats.applying(&a, &guard);
        flags = if a.safe { sf::SAFE_MODE } else { 0 };
        plant.step_command(Vector2::new(a.tau[0], a.tau[1]), a.command_tick);
        stats.applied += 1;
    }
    Ok(Outcome::Completed)
}

/// Realtime: a fixed-rate loop; applies the newest command each period.
pub fn run_realtime(ports: &Ports, scenario: &Scenario, stats: &mut PlantStats) -> Result<Outcome> {
    let mut plant = Plant::new(scenario);
    let rt = &scenario.runtime;
    let period = RuntimeSpec::period_ns(&scenario.timing);
    let mut guard = CommandGuard::for_scenario(scenario);
    let limit = scenario.ticks() + u64::from(rt.command_timeout_ticks);
    let start = now_ns() + period;
    let mut flags = 0u32;
    let lead = rt.connection_lead_ns(&scenario.timing);
    for k in 0..limit {
        let due = start + k * period;
        if lead > 0 {
            sleep_until(due.saturating_sub(lead));
            ports.update_connections();
        }
        sleep_until(due);
        if let Some(sig) = stop_signal() {
            return Ok(Outcome::Interrupted(sig));
        }
        if k > 0 {
            let mut fresh = false;
            while let Some(c) = ports.next_command()? {
                // The newest state published so far is tick k - 1; of several
                // valid commands, the newest (last accepted) is applied.
                match guard.offer(&c, k - 1, now_ns(), k) {
                    Ok(clamped) => {
                        fresh = true;
                        stats.clamped += u64::from(clamped);
                    }
                    Err(r) => {
                        stats.rejected += 1;
                        stats.last_reject = Some(r);
                    }
                }
            }
            if fresh {
                stats.applied += 1;
            }
            // The period from state k - 1 on: its velocities and force.
            let last = plant.sample();
            let applied = guard.torque(k, [last.dq.x, last.dq.y], last.f_n);
            stats.applying(&applied, &guard);
            flags = if applied.safe { sf::SAFE_MODE } else { 0 };
            plant.step_command(
                Vector2::new(applied.tau[0], applied.tau[1]),
                applied.command_tick,
            );
        }
        let stamp = ports.publish(&plant.sample(), flags)?;
        guard.published(k, stamp);
        stats.published += 1;
        // The sample is out: a peer that joined or left is paid here, not in
        // the next sample's publish.
        ports.update_connections();
        if guard.final_seen() {
            break;
        }
    }
    Ok(Outcome::Completed)
}
