//! The realtime loop: the controller owns the clock. Releases at absolute
//! times on a grid aligned to the plant's first sample (`stamp +
//! release_offset`), release k for the plant's tick k; at each release it
//! takes the newest state without blocking, computes and publishes.
//! Overruns skip forward, and so do releases already past when the first
//! state is heard (each skipped release still has its telemetry);
//! consecutive misses past the limit end in a safe stop.

use anyhow::Result;
use shared::msg::PlantState;

use super::{Loop, Outcome, Release};
use crate::clock::{now_ns, Metronome, Schedule};

impl Loop {
    /// The loop from the plant's first state `first` on. When releases were
    /// skipped at the start (the first state was late, or not tick 0), a
    /// note says so once the loop has ended: nothing is formatted or
    /// written between fixing the grid and the first release.
    pub(super) fn run_realtime(&mut self, first: PlantState) -> Result<Outcome> {
        let now = now_ns();
        let start = Start::of(
            &first,
            now,
            self.cfg.period_ns,
            self.cfg.release_offset_ns,
            self.cfg.ticks,
        );
        let outcome = self.realtime_from(&start, first);
        if start.tick > 0 {
            let own = start.own_release_ns;
            let skipped = start.tick - 1;
            if now > own {
                shared::errln!(
                    "controller: the first state is tick {}, heard {} µs after its release: releases 0..={skipped} skipped",
                    first.tick,
                    (now - own) / 1000
                );
            } else {
                shared::errln!(
                    "controller: the first state is tick {}: releases 0..={skipped} skipped",
                    first.tick
                );
            }
        }
        outcome
    }

    /// The releases of the run from `start` on.
    fn realtime_from(&mut self, start: &Start, first: PlantState) -> Result<Outcome> {
        let metro = Metronome {
            schedule: start.schedule,
            spin_ns: self.cfg.rt.spin_ns,
        };
        let mut k = start.tick;
        for j in 0..k {
            self.skip(j, metro.schedule.release(j), true)?;
            if let Some(o) = self.miss_limit() {
                return Ok(o);
            }
        }
        // The first state is used at its release if it is still the newest.
        let mut pending = Some(first);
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
                self.skip(j, metro.schedule.release(j), true)?;
                if let Some(o) = self.miss_limit() {
                    return Ok(o);
                }
            }
            k = next;
        }
        Ok(Outcome::Completed)
    }
}

/// Where the realtime loop starts, from the plant's first state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Start {
    /// Release k is due at `stamp_0 + offset + k·period`, on the plant's grid.
    schedule: Schedule,
    /// The first tick to release: releases before it are skipped.
    tick: u64,
    /// The release of the first state's own tick (clamped to the last tick),
    /// the anchor of the grid: the start-up note measures against it.
    own_release_ns: u64,
}

impl Start {
    /// The plant's first state `first`, heard at `now`, places the grid when
    /// its stamp is plausible (at most 10 periods old, not from the future);
    /// otherwise its tick's release is `now + offset`. Release k uses state
    /// k: the releases already past (the state was heard after its own
    /// release, or is not tick 0) are skipped, as after an overrun; the last
    /// tick (`ticks - 1`) never is.
    fn of(first: &PlantState, now: u64, period: u64, offset: u64, ticks: u64) -> Self {
        let last = ticks.saturating_sub(1);
        let first_tick = first.tick.min(last);
        let plausible = first.stamp_ns <= now && now - first.stamp_ns <= 10 * period;
        let first_release_ns = if plausible { first.stamp_ns } else { now } + offset;
        let schedule = Schedule {
            start_ns: first_release_ns.saturating_sub(first_tick.saturating_mul(period)),
            period_ns: period,
        };
        let tick = if now > first_release_ns {
            (first_tick + (now - first_release_ns).div_ceil(period)).min(last)
        } else {
            first_tick
        };
        Self {
            schedule,
            tick,
            own_release_ns: first_release_ns,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 100_000;
    const OFFSET: u64 = 25_000;

    fn state(tick: u64, stamp_ns: u64) -> PlantState {
        PlantState {
            tick,
            stamp_ns,
            ..PlantState::default()
        }
    }

    #[test]
    fn a_first_state_heard_before_its_release_starts_at_its_tick() {
        let s = Start::of(&state(0, 1_000_000), 1_010_000, P, OFFSET, 100);
        assert_eq!(s.tick, 0);
        assert_eq!(s.schedule.release(0), 1_025_000);
        assert_eq!(s.own_release_ns, s.schedule.release(0));
        assert_eq!(s.schedule.release(3), 1_325_000);
    }

    #[test]
    fn releases_already_past_are_skipped_and_the_grid_stays_the_plants() {
        // Heard 73 µs after state 0's stamp: release 0 (at +25 µs) is past,
        // release 1 (+125 µs) is next, for state 1.
        let s = Start::of(&state(0, 1_000_000), 1_073_000, P, OFFSET, 100);
        assert_eq!(s.tick, 1);
        assert_eq!(s.schedule.release(1), 1_125_000);
        // Exactly at a release: that one is not past yet.
        assert_eq!(
            Start::of(&state(0, 1_000_000), 1_025_000, P, OFFSET, 100).tick,
            0
        );
        // 3.2 periods late: releases 0..=3 are past.
        assert_eq!(
            Start::of(&state(0, 1_000_000), 1_345_000, P, OFFSET, 100).tick,
            4
        );
    }

    #[test]
    fn a_plant_that_started_before_puts_its_tick_on_the_grid() {
        let s = Start::of(&state(40, 5_000_000), 5_010_000, P, OFFSET, 100);
        assert_eq!(s.tick, 40);
        assert_eq!(s.schedule.release(40), 5_025_000);
    }

    #[test]
    fn an_implausible_stamp_releases_its_tick_an_offset_from_now() {
        for stamp in [9_000_000, 1] {
            let s = Start::of(&state(0, stamp), 2_000_000, P, OFFSET, 100);
            assert_eq!(
                (s.tick, s.schedule.release(0)),
                (0, 2_025_000),
                "stamp {stamp}"
            );
        }
    }

    #[test]
    fn the_last_tick_is_never_skipped() {
        let late = Start::of(&state(0, 1_000_000), 1_990_000, P, OFFSET, 5);
        assert_eq!(late.tick, 4);
        let beyond = Start::of(&state(70, 1_000_000), 1_010_000, P, OFFSET, 5);
        assert_eq!(beyond.tick, 4);
    }
}
