//! What a device loop counts, and the lockstep turnaround.

use hdrhistogram::Histogram;
use shared::safety::{Applied, ForceTrip, Refusal};

/// Counters of one run, printed at the end.
#[derive(Debug, Default, Clone, Copy)]
pub struct Counters {
    /// States published.
    pub published: u64,
    /// Commands applied: lockstep, one per tick; realtime, the periods with
    /// a fresh command; triggered, every valid command taken.
    pub applied: u64,
    /// Periods that held the last command (no fresh one, not safe).
    pub held: u64,
    /// Periods with the safe torque.
    pub safe: u64,
    /// Commands rejected ([`shared::safety::CommandGuard::check`]: non-finite
    /// torque, tick backwards or beyond the newest state, stamp from the
    /// future, a `state_stamp_ns` this device did not publish; in lockstep
    /// also a valid answer to another tick).
    pub rejected: u64,
    /// Why the last rejected command was rejected.
    pub last_reject: Option<Refusal>,
    /// Joint torques clamped to `controller.torque_limit`.
    pub clamped: u64,
    /// Triggered: device cycles skipped after an overrun.
    pub late_cycles: u64,
    /// When and why the device force limit tripped, if it did.
    pub force_trip: Option<ForceTrip>,
}

impl Counters {
    /// Counts the torque of one period (`fresh`: a command arrived for it).
    pub(crate) fn period(&mut self, a: &Applied, fresh: bool, trip: Option<ForceTrip>) {
        if a.safe {
            self.safe += 1;
        } else if !fresh {
            self.held += 1;
        }
        self.force_trip = self.force_trip.or(trip);
    }

    /// A command refused for `r`.
    pub(crate) fn reject(&mut self, r: Option<Refusal>) {
        self.rejected += 1;
        if r.is_some() {
            self.last_reject = r;
        }
    }
}

/// The turnaround in lockstep: from the moment command `k` is accepted to
/// the moment state `k + 1` is published (write, read and publish;
/// `CLOCK_MONOTONIC`, ns). The last command has no state after it, so a run
/// of `n` applied commands measures `n - 1` turnarounds.
pub struct Turnaround(pub(crate) Histogram<u64>);

impl Turnaround {
    /// An empty record, sized for turnarounds up to 60 s: recording into it
    /// does not allocate.
    pub fn new() -> Result<Self, hdrhistogram::CreationError> {
        Histogram::new_with_bounds(1, 60_000_000_000, 3).map(Self)
    }

    /// Turnarounds recorded.
    pub fn count(&self) -> u64 {
        self.0.len()
    }

    /// The end-of-run line `<name>: turnaround_ns p50=… p90=… p99=… max=…
    /// count=…` (the bench reads the plant's from its log).
    pub fn line(&self, name: &str) -> String {
        let h = &self.0;
        format!(
            "{name}: turnaround_ns p50={} p90={} p99={} max={} count={}",
            h.value_at_quantile(0.5),
            h.value_at_quantile(0.9),
            h.value_at_quantile(0.99),
            h.max(),
            h.len()
        )
    }
}
