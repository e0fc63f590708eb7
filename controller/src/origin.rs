//! Which plant a state came from.
//!
//! iceoryx2 stamps every sample with the id of the publisher that sent it, and
//! a plant (or device I/O process) that restarts creates a new publisher, so a
//! new id. A run is bound to the publisher of its first state; a state of any
//! other publisher is a *new plant*, and so is a state of tick 0 from the same
//! publisher after later ticks (a device that restarted its count without
//! reopening its port). A run does not resume with another plant
//! (its model, time and integrators started over): the loop ends with the safe
//! stop and says what appeared and when (docs/SAFETY.md).
//!
//! Receiving allocates nothing: the id is a `u128` read from the sample header.

use anyhow::{Context, Result};
use iceoryx2::port::subscriber::Subscriber;
use shared::msg::PlantState;
use shared::services::Ipc;

/// The first state seen from a plant other than the run's.
#[derive(Debug, Clone, Copy)]
pub struct NewPlant {
    /// That state.
    pub state: PlantState,
    /// Tick and stamp of the last state of the run's plant, if any arrived.
    pub previous: Option<(u64, u64)>,
    /// The same publisher started its ticks over at 0.
    pub restarted: bool,
}

/// Is state `s` of publisher `id` from another plant than the run's (bound to
/// publisher `bound`, last state tick and stamp `last`)?
fn is_new_plant(bound: Option<u128>, last: Option<(u64, u64)>, id: u128, s: &PlantState) -> bool {
    match bound {
        None => false,
        Some(b) if b != id => true,
        Some(_) => s.tick == 0 && last.is_some_and(|(tick, _)| tick > 0),
    }
}

impl NewPlant {
    /// The reason the run ends, for the operator.
    pub fn describe(&self, prefix: &str, run_tick: u64) -> String {
        let s = &self.state;
        let after = match self.previous {
            Some((tick, stamp)) => format!(
                ", {:.1} ms after the last state of this run's plant (tick {tick})",
                s.stamp_ns.saturating_sub(stamp) as f64 * 1e-6
            ),
            None => String::new(),
        };
        let what = if self.restarted {
            "the plant on `{prefix}/state` started its ticks over (same publisher)"
        } else {
            "a new plant appeared on `{prefix}/state`"
        }
        .replace("{prefix}", prefix);
        format!(
            "{what} (its first state: tick {} at t = {} s{after}) \
             while this run was at tick {run_tick}; a run does not resume with another plant: start a new run",
            s.tick, s.t
        )
    }
}

/// Receives states and tells the run's plant from a new one.
#[derive(Debug, Default)]
pub struct Inbox {
    bound: Option<u128>,
    last: Option<(u64, u64)>,
    /// Set once a state of another publisher arrived; stays set.
    pub new_plant: Option<NewPlant>,
}

impl Inbox {
    /// The next state waiting (oldest first). A state of a new plant is
    /// returned too, and sets [`Inbox::new_plant`]: check it before using the
    /// state. Nothing more is received after that.
    pub fn next(
        &mut self,
        sub: &Subscriber<Ipc, PlantState, ()>,
        prefix: &str,
    ) -> Result<Option<PlantState>> {
        if let Some(n) = self.new_plant {
            return Ok(Some(n.state));
        }
        let Some(sample) = sub
            .receive()
            .map_err(|e| anyhow::anyhow!("{e:?}"))
            .with_context(|| format!("cannot receive on `{prefix}/state`"))?
        else {
            return Ok(None);
        };
        let id = sample.header().publisher_id().value();
        let s = *sample.payload();
        if is_new_plant(self.bound, self.last, id, &s) {
            self.new_plant = Some(NewPlant {
                state: s,
                previous: self.last,
                restarted: self.bound == Some(id),
            });
        } else {
            self.bound = Some(id);
            self.last = Some((s.tick, s.stamp_ns));
        }
        Ok(Some(s))
    }

    /// The newest state waiting (older ones are dropped), or the first state
    /// of a new plant (see [`Inbox::next`]).
    pub fn latest(
        &mut self,
        sub: &Subscriber<Ipc, PlantState, ()>,
        prefix: &str,
    ) -> Result<Option<PlantState>> {
        let mut newest = None;
        while let Some(s) = self.next(sub, prefix)? {
            newest = Some(s);
            if self.new_plant.is_some() {
                break;
            }
        }
        Ok(newest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_message_says_what_appeared_when_and_what_to_do() {
        let n = NewPlant {
            state: PlantState {
                tick: 0,
                stamp_ns: 1_042_000_000,
                ..PlantState::default()
            },
            previous: Some((500, 1_000_000_000)),
            restarted: false,
        };
        assert_eq!(
            n.describe("run1", 542),
            "a new plant appeared on `run1/state` (its first state: tick 0 at t = 0 s, 42.0 ms \
             after the last state of this run's plant (tick 500)) while this run was at tick 542; \
             a run does not resume with another plant: start a new run"
        );
    }

    #[test]
    fn another_publisher_or_a_tick_count_started_over_is_a_new_plant() {
        let at = |tick| PlantState {
            tick,
            ..PlantState::default()
        };
        // The first state binds the run.
        assert!(!is_new_plant(None, None, 7, &at(0)));
        assert!(!is_new_plant(None, None, 7, &at(40)));
        // Another publisher, whatever its tick.
        assert!(is_new_plant(Some(7), Some((40, 0)), 8, &at(41)));
        assert!(is_new_plant(Some(7), Some((40, 0)), 8, &at(0)));
        // The same publisher: only tick 0 after later ticks; any other tick
        // going backwards is a bad sample, for the validator.
        assert!(is_new_plant(Some(7), Some((40, 0)), 7, &at(0)));
        assert!(!is_new_plant(Some(7), Some((40, 0)), 7, &at(3)));
        assert!(!is_new_plant(Some(7), Some((0, 0)), 7, &at(0)));
        assert!(!is_new_plant(Some(7), Some((40, 0)), 7, &at(41)));
    }

    #[test]
    fn a_restarted_count_is_named_as_such() {
        let n = NewPlant {
            state: PlantState::default(),
            previous: Some((500, 0)),
            restarted: true,
        };
        assert!(n
            .describe("run1", 542)
            .starts_with("the plant on `run1/state` started its ticks over (same publisher) (its first state: tick 0"));
    }
}
