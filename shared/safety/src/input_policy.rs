//! The controller's input policy: what one tick does with what it received.
//!
//! Per tick the loop classifies its input ([`Input`]) and asks
//! [`InputPolicy::decide`]:
//! * a fresh valid state: [`Decision::Step`] (the law steps on it; the caller
//!   then reports the output with [`InputPolicy::stepped`]);
//! * no new state (`Stale`) or a rejected one (`Rejected`) extend a run of
//!   ticks without a valid state. When the run reaches
//!   `runtime.plant_lost_ticks`: [`Decision::PlantLost`] (the loop ends with the
//!   safe stop). Otherwise a rejected state, or a run of at least
//!   `runtime.stale_ticks`: [`Decision::Safe`]; else [`Decision::Hold`], the
//!   last command sent is sent again;
//! * the safe output is, with `runtime.safe_policy = "hold"`, the last output
//!   stepped from a valid state ([`InputPolicy::safe`]), otherwise (or before
//!   the first) the law's own safe output (zero torque).
//!
//! Generic over what the caller keeps of an output (`T`), so the process and
//! the in-process fault simulation keep what they need with it.

use scenario::{RuntimeSpec, SafePolicy};

/// What a tick received.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// A new state that passed the controller's checks.
    Fresh,
    /// No new state.
    Stale,
    /// A new state that failed a check.
    Rejected,
}

/// What the tick does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Step the law on the fresh state.
    Step,
    /// Send the last command again ([`InputPolicy::held`]).
    Hold,
    /// Send the safe output ([`InputPolicy::safe`]).
    Safe,
    /// No valid state for `runtime.plant_lost_ticks` ticks: stop safely.
    PlantLost,
}

/// The controller's input policy. See the module documentation for the rule.
#[derive(Debug, Clone)]
pub struct InputPolicy<T> {
    stale_ticks: u32,
    plant_lost_ticks: u32,
    safe_policy: SafePolicy,
    run: u32,
    last_good: Option<T>,
    last_sent: Option<T>,
}

impl<T: Copy> InputPolicy<T> {
    /// The policy of `runtime.stale_ticks`, `runtime.plant_lost_ticks`, `runtime.safe_policy`.
    pub fn new(rt: &RuntimeSpec) -> Self {
        Self {
            stale_ticks: rt.stale_ticks,
            plant_lost_ticks: rt.plant_lost_ticks,
            safe_policy: rt.safe_policy,
            run: 0,
            last_good: None,
            last_sent: None,
        }
    }

    /// The decision for a tick that received `input`.
    pub fn decide(&mut self, input: Input) -> Decision {
        if input == Input::Fresh {
            self.run = 0;
            return Decision::Step;
        }
        self.run = self.run.saturating_add(1);
        if self.run >= self.plant_lost_ticks {
            Decision::PlantLost
        } else if input == Input::Rejected || self.run >= self.stale_ticks {
            Decision::Safe
        } else {
            Decision::Hold
        }
    }

    /// The law stepped on a valid state and gave `out`.
    pub fn stepped(&mut self, out: T) {
        self.last_good = Some(out);
    }

    /// `out` was sent (whatever the decision).
    pub fn sent(&mut self, out: T) {
        self.last_sent = Some(out);
    }

    /// What a [`Decision::Hold`] sends: the last output sent (`None` before
    /// the first: the law's safe output).
    pub fn held(&self) -> Option<T> {
        self.last_sent
    }

    /// What a [`Decision::Safe`] sends: the last output stepped from a valid
    /// state under `safe_policy = "hold"`; `None` means the law's safe output.
    pub fn safe(&self) -> Option<T> {
        match self.safe_policy {
            SafePolicy::Hold => self.last_good,
            SafePolicy::ZeroTorque => None,
        }
    }

    /// Ticks in a row without a valid state.
    pub fn run_without_state(&self) -> u32 {
        self.run
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hold_then_safe_then_plant_lost() {
        let rt = RuntimeSpec {
            stale_ticks: 2,
            plant_lost_ticks: 4,
            ..RuntimeSpec::default()
        };
        let mut p = InputPolicy::<u32>::new(&rt);
        assert_eq!(p.decide(Input::Fresh), Decision::Step);
        assert_eq!(p.decide(Input::Stale), Decision::Hold);
        assert_eq!(p.decide(Input::Stale), Decision::Safe);
        assert_eq!(p.decide(Input::Rejected), Decision::Safe);
        assert_eq!(p.decide(Input::Stale), Decision::PlantLost);
        assert_eq!(p.decide(Input::Fresh), Decision::Step);
        assert_eq!(p.run_without_state(), 0);
        assert_eq!(
            p.decide(Input::Rejected),
            Decision::Safe,
            "a rejected state is never held"
        );
    }

    #[test]
    fn the_safe_output_follows_the_safe_policy() {
        let mut rt = RuntimeSpec::default();
        let mut p = InputPolicy::<u32>::new(&rt);
        p.stepped(7);
        p.sent(8);
        assert_eq!((p.held(), p.safe()), (Some(8), None));
        rt.safe_policy = SafePolicy::Hold;
        let mut p = InputPolicy::<u32>::new(&rt);
        assert_eq!(p.safe(), None, "nothing stepped yet");
        p.stepped(7);
        p.sent(8);
        assert_eq!((p.held(), p.safe()), (Some(8), Some(7)));
    }
}
