//! The triggered loop: the device owns the clock. The controller releases on
//! each new state and measures lateness against the device's own period grid
//! (anchored at the earliest phase seen); device cycles it never saw are
//! counted as `skipped`.

use anyhow::Result;
use shared::clock::poll_until;
use shared::msg::PlantState;

use super::{Input, Loop, Outcome, Release};
use crate::clock::{now_ns, sleep_until, Schedule};

/// Wake this long before a state is due and poll from there (a sleeping
/// thread's wake-up costs ~100 µs on the reference machine).
const TRIGGER_MARGIN_NS: u64 = 150_000;

impl Loop {
    /// The loop from the plant's first state `first` on.
    pub(super) fn run_triggered(&mut self, first: PlantState) -> Result<Outcome> {
        let p = self.cfg.period_ns;
        let mut grid = Schedule {
            start_ns: first.stamp_ns,
            period_ns: p,
        };
        let tick0 = first.tick;
        let mut pending = Some(first);
        let mut expected_tick = tick0;
        let mut k = 0u64;
        while k < self.cfg.ticks {
            // Wait for the next state up to half a period past its due time.
            let due = grid.release(expected_tick - tick0);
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
                    poll_until::<_, anyhow::Error>(self.cfg.rt.poll_spin_ns, due + p / 2, || {
                        self.latest_state()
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
                        // The grid follows the earliest phase seen: a late first
                        // sample must not make every later one look early.
                        let on_grid = grid.release(s.tick.saturating_sub(tick0));
                        if s.stamp_ns < on_grid {
                            grid.start_ns = grid.start_ns.saturating_sub(on_grid - s.stamp_ns);
                        }
                        let missed = s.tick.saturating_sub(expected_tick);
                        if missed > 0 {
                            self.stats.skipped += missed;
                        }
                        expected_tick = s.tick + 1;
                        (Input::Fresh(s), grid.release(s.tick.saturating_sub(tick0)))
                    }
                    Err(r) => {
                        self.stats.rejected += 1;
                        self.last_reject = Some(r);
                        expected_tick += 1;
                        (Input::Rejected(None), due)
                    }
                },
                None => {
                    expected_tick += 1;
                    (Input::Stale, due)
                }
            };
            let release = Release {
                k,
                planned_ns: planned,
                woke_ns: woke,
                drain_ns: now_ns().saturating_sub(woke),
                final_tick: k + 1 >= self.cfg.ticks,
            };
            if let Some(o) = self.tick(release, input)? {
                return Ok(o);
            }
            k += 1;
        }
        Ok(Outcome::Completed)
    }
}
