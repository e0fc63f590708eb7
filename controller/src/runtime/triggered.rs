//! The triggered loop: the device owns the clock. The controller releases on
//! each new state, tick for tick of the device, and measures lateness against
//! the device's own period grid (anchored at the earliest phase seen). Device
//! cycles it never saw are skipped (`skipped`, each with its telemetry): a
//! jump of the device's tick is no miss of this loop, a window that closed
//! while this process was off the CPU is.

use anyhow::Result;
use shared::clock::poll_until;
use shared::msg::PlantState;

use super::{Input, Loop, Outcome, Release};
use crate::clock::{now_ns, sleep_until, Schedule};

/// Wake this long before a state is due and poll from there (a sleeping
/// thread's wake-up costs ~100 µs on the reference machine).
const TRIGGER_MARGIN_NS: u64 = 150_000;

impl Loop {
    /// The loop from the plant's first state `first` on. Tick k of the run
    /// is the device's tick `first.tick + k`: a state releases its own tick,
    /// the device ticks it jumped over are skipped (each with its telemetry,
    /// as after a realtime overrun), a tick whose state is not there half a
    /// period after it was due is released stale, a window that closed while
    /// the loop was off the CPU is skipped as a miss, and a new state of a
    /// tick released stale already is dropped.
    pub(super) fn run_triggered(&mut self, first: PlantState) -> Result<Outcome> {
        let p = self.cfg.period_ns;
        let last = self.cfg.ticks.saturating_sub(1);
        let mut grid = Schedule {
            start_ns: first.stamp_ns,
            period_ns: p,
        };
        let tick0 = first.tick;
        let mut pending = Some(first);
        let mut k = 0u64;
        while k < self.cfg.ticks {
            // Wait for the state of tick k up to half a period past its due time.
            let due = grid.release(k);
            let got = match pending.take() {
                Some(s) => Some(s),
                None => {
                    // Sleep until just before the state is due, then poll: a
                    // SCHED_FIFO thread polling the whole period is throttled
                    // by the kernel (sched_rt_runtime_us) for ~50 ms a second.
                    let wake = due.saturating_sub(TRIGGER_MARGIN_NS);
                    let lead = self.cfg.connection_lead_ns;
                    if lead > TRIGGER_MARGIN_NS && due.saturating_sub(lead) > now_ns() {
                        sleep_until(due - lead);
                    }
                    if lead > 0 {
                        super::update_connections(&self.ports, &mut self.stats);
                    }
                    if wake > now_ns() {
                        sleep_until(wake);
                    }
                    // A new state of a tick before k was released stale
                    // already: dropped. One at or before the last accepted
                    // tick goes on to the check, which rejects it.
                    let want = tick0 + k;
                    poll_until::<_, anyhow::Error>(self.cfg.rt.poll_spin_ns, due + p / 2, || {
                        let s = self.latest_state()?;
                        let new_plant = self.inbox.new_plant.is_some();
                        let accepted = self.check.last_tick();
                        Ok(s.filter(|s| {
                            new_plant || s.tick >= want || accepted.is_some_and(|a| s.tick <= a)
                        }))
                    })?
                }
            };
            if let Some(o) = self.stopped() {
                return Ok(o);
            }
            if let Some(o) = self.new_plant(k) {
                return Ok(o);
            }
            let woke = now_ns();
            let (input, planned) = match got {
                Some(s) => match self.check.check(&s, woke, None) {
                    Ok(()) => {
                        let j = s.tick.saturating_sub(tick0);
                        // The grid follows the earliest phase seen: a late first
                        // sample must not make every later one look early.
                        let on_grid = grid.release(j);
                        if s.stamp_ns < on_grid {
                            grid.start_ns = grid.start_ns.saturating_sub(on_grid - s.stamp_ns);
                        }
                        // Device cycles jumped over: skipped, not misses of
                        // this loop. The last tick is never skipped (it
                        // carries FINAL).
                        let j = j.min(last);
                        for i in k..j {
                            self.skip(i, grid.release(i), false)?;
                        }
                        k = j;
                        (Input::Fresh(s), grid.release(j))
                    }
                    Err(r) => {
                        self.stats.rejected += 1;
                        self.last_reject = Some(r);
                        (Input::Rejected(None), due)
                    }
                },
                None => {
                    // Windows that closed while this process was off the CPU
                    // are skipped, not released as a burst of stale ticks.
                    let closed = (woke.saturating_sub(due + p / 2) / p).min(last - k);
                    if closed > 0 {
                        for i in k..k + closed {
                            self.skip(i, grid.release(i), true)?;
                            if let Some(o) = self.miss_limit() {
                                return Ok(o);
                            }
                        }
                        k += closed;
                        continue;
                    }
                    (Input::Stale, due)
                }
            };
            let release = Release {
                k,
                planned_ns: planned,
                woke_ns: woke,
                drain_ns: now_ns().saturating_sub(woke),
                final_tick: k >= last,
            };
            if let Some(o) = self.tick(release, input)? {
                return Ok(o);
            }
            k += 1;
        }
        Ok(Outcome::Completed)
    }
}
