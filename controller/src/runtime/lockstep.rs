//! The lockstep loop: wait for state `k`, compute, publish command `k` (the
//! plant steps only then). Time is simulated; the run equals the in-process
//! `tools::sim::run` bit for bit. A state `k` with bad content is answered
//! with the safe command for tick `k` (it never reaches the law); a state of
//! another tick is rejected while waiting.

use anyhow::{bail, Result};
use device::wait::{Side, Waiter};
use shared::msg::PlantState;

use super::{Input, Loop, Outcome, Release};
use crate::clock::now_ns;

/// What the lockstep wait found.
enum Arrival {
    /// State `k`, valid.
    Valid(PlantState),
    /// State `k`, with content that failed a check.
    Bad(PlantState),
    /// A state of another plant.
    NewPlant,
}

impl Loop {
    pub(super) fn run_lockstep(&mut self) -> Result<Outcome> {
        let timeout = self.cfg.rt.lockstep_timeout_ms * 1_000_000;
        let waiter = Waiter::open(
            self.lockstep,
            self.cfg.rt.poll_spin_ns,
            Side::Controller,
            &self.ports.prefix,
        )?;
        // The stamp of the state last answered: the plant waits from then on.
        let mut peer_since = None;
        shared::errln!(
            "controller: lockstep, waiting for state 0 on `{}/state` ...",
            self.ports.prefix
        );
        for k in 0..self.cfg.ticks {
            let wait = if k == 0 {
                self.cfg.rt.startup_timeout_ms * 1_000_000
            } else {
                timeout
            };
            let deadline = now_ns() + wait;
            let mut rejected = 0u64;
            let got = {
                let ports = &self.ports;
                let inbox = &mut self.inbox;
                let check = &mut self.check;
                let last_reject = &mut self.last_reject;
                waiter.wait::<_, anyhow::Error>(deadline, || {
                    while let Some(s) = inbox.next(&ports.state, &ports.prefix)? {
                        if inbox.new_plant.is_some() {
                            return Ok(Some(Arrival::NewPlant));
                        }
                        match check.check(&s, now_ns(), Some(k)) {
                            Ok(()) => return Ok(Some(Arrival::Valid(s))),
                            Err(r) => {
                                rejected += 1;
                                *last_reject = Some(r);
                                // State k itself, with bad content: answered
                                // (safely), so the plant steps. Any other tick
                                // is not the state this tick waits for.
                                if s.tick == k {
                                    return Ok(Some(Arrival::Bad(s)));
                                }
                            }
                        }
                    }
                    Ok(None)
                })?
            };
            self.stats.rejected += rejected;
            if let Some(o) = self.stopped() {
                return Ok(o);
            }
            let input = match got {
                Some(Arrival::Valid(s)) => Input::Fresh(s),
                Some(Arrival::Bad(s)) => Input::Rejected(Some(s)),
                Some(Arrival::NewPlant) | None => {
                    if let Some(o) = self.new_plant(k) {
                        return Ok(o);
                    }
                    let why = self
                        .last_reject
                        .map(|r| format!(" (last sample rejected: {r})"))
                        .unwrap_or_default();
                    bail!(
                        "lockstep: no valid state for tick {k} within {} ms{why}: the plant stopped or is stuck",
                        wait / 1_000_000
                    );
                }
            };
            let woke = now_ns();
            if let Some(sent) = self.last_command_ns {
                self.stats
                    .loop_rtt
                    .saturating_record(woke.saturating_sub(sent));
            }
            if let Input::Fresh(s) = input {
                // The one-way trips, from the stamps (one clock, one machine).
                self.stats
                    .state_one_way
                    .saturating_record(woke.saturating_sub(s.stamp_ns));
                if let Some(sent) = self.last_command_ns {
                    self.stats
                        .command_to_state
                        .saturating_record(s.stamp_ns.saturating_sub(sent));
                }
            }
            // A rejected stamp may be from the future: no lateness for it.
            let planned = match input {
                Input::Fresh(s) => s.stamp_ns,
                _ => woke,
            };
            let release = Release {
                k,
                planned_ns: planned,
                woke_ns: woke,
                // The loop wakes on the state itself: the wait above drained
                // and checked it, nothing is left to do after the wake-up.
                drain_ns: 0,
                final_tick: k + 1 == self.cfg.ticks,
            };
            if let Input::Fresh(s) | Input::Rejected(Some(s)) = input {
                peer_since = Some(s.stamp_ns);
            }
            let end = self.tick(release, input)?;
            // The command is out (and the telemetry after it): wake the
            // plant if it may be blocked.
            waiter.ring(peer_since)?;
            if let Some(o) = end {
                return Ok(o);
            }
        }
        Ok(Outcome::Completed)
    }
}
