//! Lockstep: state `k` out, command `k` in, write; simulated time, no clock.

use shared::clock::now_ns;
use shared::ports::PlantPorts;
use shared::process::Outcome;
use shared::signal::stop_signal;
use shared::Scenario;

use crate::wait::{LockstepWait, Side, Waiter};
use crate::{Device, Loop, LoopError, Run};

/// The lockstep loop, `scenario.ticks()` times: read and publish state `k`,
/// wait up to `runtime.lockstep_timeout_ms` for the valid command answering
/// `k` (a valid answer to another tick is counted as rejected), write its
/// torque. No command in time and a `SAFE_STOP` end it with an error; a
/// `FINAL` command ends it after its write. The wait is `wait`'s
/// ([`crate::wait`]).
pub(crate) fn run<D: Device>(
    dev: &mut D,
    ports: &PlantPorts,
    scenario: &Scenario,
    r: &mut Run,
    wait: LockstepWait,
) -> Result<Outcome, LoopError> {
    let rt = &scenario.runtime;
    let waiter = Waiter::open(wait, rt.poll_spin_ns, Side::Plant, ports.prefix())?;
    // The stamp of the last command: the controller waits from then on.
    let mut peer_since = None;
    let mut l = Loop::new(scenario);
    let timeout = rt.lockstep_timeout_ms * 1_000_000;
    // When the previous tick's command was accepted.
    let mut accepted: Option<u64> = None;
    let n = &mut r.counters;
    for k in 0..scenario.ticks() {
        let s = l.publish(dev, ports, k, &mut r.last, n)?;
        waiter.ring(peer_since)?;
        if let Some(t) = accepted {
            r.turnaround.0.saturating_record(now_ns().saturating_sub(t));
        }
        let deadline = now_ns() + timeout;
        let cmd = waiter.wait::<_, LoopError>(deadline, || {
            while let Some(c) = ports.next_command()? {
                // Another tick is no error in lockstep (a late answer to an
                // earlier state); bad content is.
                match l.guard.check(&c, k, now_ns()) {
                    Ok(()) if c.tick == k => return Ok(Some(c)),
                    Ok(()) => n.reject(None),
                    Err(e) => n.reject(Some(e)),
                }
            }
            Ok(None)
        })?;
        if let Some(sig) = stop_signal() {
            return Ok(Outcome::Interrupted(sig));
        }
        let Some(c) = cmd else {
            return Err(LoopError::NoCommand {
                tick: k,
                timeout_ms: rt.lockstep_timeout_ms,
            });
        };
        peer_since = Some(c.stamp_ns);
        n.clamped += u64::from(l.guard.accept(&c, k));
        accepted = Some(now_ns());
        if l.guard.safe_stop() {
            return Err(LoopError::SafeStop { tick: k });
        }
        l.write(dev, k, &s, true, n)?;
        n.applied += 1;
        if l.guard.final_seen() {
            break;
        }
    }
    Ok(Outcome::Completed)
}
