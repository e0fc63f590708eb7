//! Triggered: the device owns the clock. Each cycle reads and publishes,
//! then waits part of the period for the command answering it.

use shared::clock::{now_ns, sleep_until};
use shared::ports::PlantPorts;
use shared::process::Outcome;
use shared::signal::stop_signal;
use shared::Scenario;

use crate::{Clocked, Device, Loop, LoopError, Run};

/// How much of the period the loop waits for the command that answers this
/// cycle's state before it falls back to the last one (hold) or, past the
/// timeout, to the safe torque.
pub const COMMAND_WINDOW: f64 = 0.75;

/// Sleep between polls for the command once the spin phase is over (ns).
const POLL_SLEEP_NS: u64 = 20_000;

/// The triggered loop: cycle `k` waits for the device's cycle
/// ([`Device::wait_cycle`]; an overrun of whole periods skips them,
/// counted as late cycles), reads and publishes state `k`, takes every
/// valid command until the one answering `k` or [`COMMAND_WINDOW`] of the
/// period, then writes the guard's torque. It runs the scenario's ticks
/// plus `runtime.command_timeout_ticks`, or until a `FINAL` command.
pub(crate) fn run<D: Device>(
    dev: &mut D,
    ports: &PlantPorts,
    scenario: &Scenario,
    r: &mut Run,
) -> Result<Outcome, LoopError> {
    let rt = &scenario.runtime;
    let mut l = Loop::new(scenario);
    let Clocked {
        period,
        cycles,
        lead,
        start,
    } = Clocked::new(scenario);
    let mut k = 0u64;
    let n = &mut r.counters;
    while k < cycles {
        let release = start + k * period;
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
        if let Some(sig) = stop_signal() {
            return Ok(Outcome::Interrupted(sig));
        }
        let s = l.publish(dev, ports, k, &mut r.last, n)?;
        // After the state is out: a peer that joined or left is paid here,
        // not in the next cycle's publish.
        ports.update_connections();

        let wait_until = release + (period as f64 * COMMAND_WINDOW) as u64;
        let mut answered = false;
        let wait_start = now_ns();
        loop {
            while let Some(c) = ports.next_command()? {
                match l.guard.offer(&c, k, now_ns(), k) {
                    Ok(clamped) => {
                        n.applied += 1;
                        n.clamped += u64::from(clamped);
                        answered |= c.tick == k;
                    }
                    Err(e) => n.reject(Some(e)),
                }
            }
            if answered || l.guard.safe_stop() || stop_signal().is_some() {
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
        l.write(dev, k, &s, answered, n)?;
        if l.guard.final_seen() {
            break;
        }
        k += 1;
    }
    Ok(Outcome::Completed)
}
