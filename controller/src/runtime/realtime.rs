//! The realtime loop: the controller owns the clock. Releases at absolute
//! times on a grid aligned to the plant's first sample (`stamp +
//! release_offset`); at each release it takes the newest state without
//! blocking, computes and publishes. Overruns skip forward (each skipped
//! release still has its telemetry); consecutive misses past the limit end in
//! a safe stop.

use anyhow::Result;
use shared::msg::PlantState;

use super::{Loop, Outcome, Release};
use crate::clock::{now_ns, Metronome, Schedule};

impl Loop {
    /// The loop from the plant's first state `first` on.
    pub(super) fn run_realtime(&mut self, first: PlantState) -> Result<Outcome> {
        let p = self.cfg.period_ns;
        let now = now_ns();
        // Align to the plant's sampling grid when its stamp is plausible.
        let mut start = first.stamp_ns + self.cfg.release_offset_ns;
        if first.stamp_ns > now || now - first.stamp_ns > 10 * p {
            start = now + self.cfg.release_offset_ns;
        }
        if start < now {
            start += (now - start).div_ceil(p) * p;
        }
        let metro = Metronome {
            schedule: Schedule {
                start_ns: start,
                period_ns: p,
            },
            spin_ns: self.cfg.rt.spin_ns,
        };
        // The first state is used at release 0 if it is still the newest.
        let mut pending = Some(first);
        let mut k = 0u64;
        while k < self.cfg.ticks {
            let woke = {
                let (ports, stats) = (&self.ports, &mut self.stats);
                metro.wait(k, self.cfg.connection_lead_ns, || {
                    super::update_connections(ports, stats)
                })
            };
            if let Some(o) = self.stopped() {
                return Ok(o);
            }
            let input = self.take_newest(pending.take())?;
            let release = Release {
                k,
                planned_ns: metro.schedule.release(k),
                woke_ns: woke,
                drain_ns: now_ns().saturating_sub(woke),
                final_tick: k + 1 >= self.cfg.ticks,
            };
            if let Some(o) = self.new_plant(k) {
                return Ok(o);
            }
            if let Some(o) = self.tick(release, input)? {
                return Ok(o);
            }
            let (next, _) = metro.schedule.next_after(k, now_ns());
            // Never skip past the last tick: it carries FINAL.
            let next = next.min(self.cfg.ticks.saturating_sub(1)).max(k + 1);
            for j in k + 1..next {
                self.skip(j, metro.schedule.release(j))?;
                if let Some(o) = self.miss_limit() {
                    return Ok(o);
                }
            }
            k = next;
        }
        Ok(Outcome::Completed)
    }
}
