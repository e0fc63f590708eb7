//! Lockstep: state `k` out, command `k` in, write; simulated time, no clock.

use shared::clock::now_ns;
use shared::ports::PlantPorts;
use shared::process::Outcome;
use shared::safety::CommandGuard;
use shared::signal::stop_signal;
use shared::Scenario;

use crate::wait::{LockstepWait, Side, Waiter};
use crate::{read_and_publish, Device, LoopError, Run};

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
    let period_s = scenario.timing.period_s;
    let mut guard = CommandGuard::for_scenario(scenario);
    let timeout = rt.lockstep_timeout_ms * 1_000_000;
    // When the previous tick's command was accepted.
    let mut accepted: Option<u64> = None;
    let (mut safe, mut written) = (false, None);
    let n = &mut r.counters;
    for k in 0..scenario.ticks() {
        let s = read_and_publish(dev, ports, period_s, k, safe, written)?;
        waiter.ring(peer_since)?;
        r.last = s;
        if let Some(t) = accepted {
            r.turnaround.0.saturating_record(now_ns().saturating_sub(t));
        }
        guard.published(k, s.stamp_ns);
        n.published += 1;
        let deadline = now_ns() + timeout;
        let cmd = waiter.wait::<_, LoopError>(deadline, || {
            while let Some(c) = ports.next_command()? {
                // Another tick is no error in lockstep (a late answer to an
                // earlier state); bad content is.
                match guard.check(&c, k, now_ns()) {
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
        n.clamped += u64::from(guard.accept(&c, k));
        accepted = Some(now_ns());
        if guard.safe_stop() {
            return Err(LoopError::SafeStop { tick: k });
        }
        let a = guard.torque(k, s.dq, s.f_n);
        n.period(&a, true, guard.force_trip());
        (safe, written) = (a.safe, a.command_tick);
        dev.write(&a).map_err(LoopError::Write)?;
        n.applied += 1;
        if guard.final_seen() {
            break;
        }
    }
    Ok(Outcome::Completed)
}
