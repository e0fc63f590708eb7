//! Realtime: a fixed-rate loop on `CLOCK_MONOTONIC` that writes the newest
//! command each period, then reads and publishes.

use shared::clock::{now_ns, sleep_until};
use shared::ports::PlantPorts;
use shared::process::Outcome;
use shared::signal::stop_signal;
use shared::Scenario;

use crate::{Clocked, Device, Loop, LoopError, Run};

/// The realtime loop: period `k` (released at [`Device::wait_cycle`]) takes
/// every command that arrived (of several valid ones the newest is applied),
/// writes the guard's torque for the period from state `k - 1` on, then
/// reads and publishes state `k`. It runs the scenario's ticks plus
/// `runtime.command_timeout_ticks` (so a late controller still gets its
/// timeout), or until a `FINAL` command. A period overslept is not skipped:
/// the next ones follow back to back.
pub(crate) fn run<D: Device>(
    dev: &mut D,
    ports: &PlantPorts,
    scenario: &Scenario,
    r: &mut Run,
) -> Result<Outcome, LoopError> {
    let mut l = Loop::new(scenario);
    let Clocked {
        period,
        cycles,
        lead,
        start,
    } = Clocked::new(scenario);
    let n = &mut r.counters;
    for k in 0..cycles {
        let due = start + k * period;
        if lead > 0 {
            sleep_until(due.saturating_sub(lead));
            ports.update_connections();
        }
        dev.wait_cycle(due);
        if let Some(sig) = stop_signal() {
            return Ok(Outcome::Interrupted(sig));
        }
        if k > 0 {
            let mut fresh = false;
            while let Some(c) = ports.next_command()? {
                // The newest state published so far is tick k - 1.
                match l.guard.offer(&c, k - 1, now_ns(), k) {
                    Ok(clamped) => {
                        fresh = true;
                        n.clamped += u64::from(clamped);
                    }
                    Err(e) => n.reject(Some(e)),
                }
            }
            if fresh {
                n.applied += 1;
            }
            // The period from state k - 1 on: its velocities and force.
            l.write(dev, k, &r.last, fresh, n)?;
        }
        l.publish(dev, ports, k, &mut r.last, n)?;
        // The sample is out: a peer that joined or left is paid here, not in
        // the next sample's publish.
        ports.update_connections();
        if l.guard.final_seen() {
            break;
        }
    }
    Ok(Outcome::Completed)
}
