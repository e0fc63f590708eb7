//! The loop delay a run measured, as `timing.json` and `summary.json` hold
//! it (`delay`): one record for the controller process and the in-process
//! simulation, so both count the same way.
//!
//! The loop delay of a command is the number of periods from the state it
//! answers to the first state produced with it applied (docs/CONTRACT.md,
//! "The loop delay"). The control law measures it from the states'
//! `applied_age` and says, per step, what it measured and whether it used
//! the declared delay (`controller.delay.declared_periods`) instead; a
//! [`DelayLog`] counts those answers. Recording allocates nothing.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Largest delay counted by its own value (periods); a longer one is counted
/// in [`DelaySummary::beyond`] (its value still enters `max`).
pub const COUNTED_DELAY: usize = 1023;

/// The measurements of one run.
#[derive(Debug, Clone)]
pub struct DelayLog {
    counts: Box<[u64; COUNTED_DELAY + 1]>,
    beyond: u64,
    n: u64,
    min: u32,
    max: u32,
    last: Option<u32>,
    steps: u64,
    steps_declared: u64,
    declared_periods: u32,
}

/// The `delay` object of `timing.json` and `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DelaySummary {
    /// Loop delays measured (periods): one per command first seen applied.
    pub measurements: u64,
    /// Smallest measured (none before the first measurement).
    pub min: Option<u32>,
    /// Median, nearest rank.
    pub p50: Option<u32>,
    /// 99th percentile, nearest rank.
    pub p99: Option<u32>,
    /// Largest measured.
    pub max: Option<u32>,
    /// How many measurements had each value (periods → count), up to
    /// [`COUNTED_DELAY`].
    pub counts: BTreeMap<u32, u64>,
    /// Measurements longer than [`COUNTED_DELAY`] periods.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub beyond: u64,
    /// Control-law steps of the run.
    pub steps: u64,
    /// Of those, the steps whose gains used the declared delay (the device
    /// had not reported one).
    pub steps_declared: u64,
    /// The declared delay (`controller.delay.declared_periods`).
    pub declared_periods: u32,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

impl DelayLog {
    /// An empty log for a run that declares `declared_periods`.
    pub fn new(declared_periods: u32) -> Self {
        Self {
            counts: Box::new([0; COUNTED_DELAY + 1]),
            beyond: 0,
            n: 0,
            min: u32::MAX,
            max: 0,
            last: None,
            steps: 0,
            steps_declared: 0,
            declared_periods,
        }
    }

    /// One control-law step: what it `measured` (none: no new command seen
    /// applied) and whether its gains used the `declared` delay.
    pub fn step(&mut self, measured: Option<u32>, declared: bool) {
        self.steps += 1;
        self.steps_declared += u64::from(declared);
        let Some(d) = measured else {
            return;
        };
        match self.counts.get_mut(d as usize) {
            Some(c) => *c += 1,
            None => self.beyond += 1,
        }
        self.n += 1;
        self.min = self.min.min(d);
        self.max = self.max.max(d);
        self.last = Some(d);
    }

    /// The last delay measured (periods), 0 before the first: telemetry's
    /// `delay_measured`.
    pub fn last_measured(&self) -> u32 {
        self.last.unwrap_or(0)
    }

    /// The value at quantile `q` (nearest rank), from the counts.
    fn quantile(&self, q: f64) -> Option<u32> {
        if self.n == 0 {
            return None;
        }
        let rank = ((q * self.n as f64).ceil() as u64).clamp(1, self.n);
        let mut seen = 0;
        for (d, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Some(d as u32);
            }
        }
        // In the measurements beyond the counted ones.
        Some(self.max)
    }

    /// The summary of the run so far (allocates: call it at the end).
    pub fn summary(&self) -> DelaySummary {
        let some = self.n > 0;
        DelaySummary {
            measurements: self.n,
            min: some.then_some(self.min),
            p50: self.quantile(0.5),
            p99: self.quantile(0.99),
            max: some.then_some(self.max),
            counts: self
                .counts
                .iter()
                .enumerate()
                .filter(|(_, c)| **c > 0)
                .map(|(d, c)| (d as u32, *c))
                .collect(),
            beyond: self.beyond,
            steps: self.steps,
            steps_declared: self.steps_declared,
            declared_periods: self.declared_periods,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_percentiles_and_the_declared_steps() {
        let mut log = DelayLog::new(1);
        assert_eq!(log.last_measured(), 0);
        let empty = log.summary();
        assert_eq!((empty.measurements, empty.p50, empty.max), (0, None, None));
        log.step(None, true);
        for _ in 0..98 {
            log.step(Some(2), false);
        }
        log.step(None, false);
        log.step(Some(5), false);
        log.step(Some(3), false);
        assert_eq!(log.last_measured(), 3);
        let s = log.summary();
        assert_eq!(s.measurements, 100);
        assert_eq!(
            (s.min, s.p50, s.p99, s.max),
            (Some(2), Some(2), Some(3), Some(5))
        );
        assert_eq!(s.counts, BTreeMap::from([(2, 98), (3, 1), (5, 1)]));
        assert_eq!((s.steps, s.steps_declared, s.declared_periods), (102, 1, 1));
    }

    #[test]
    fn a_delay_beyond_the_counted_ones_is_counted_apart_and_still_the_max() {
        let mut log = DelayLog::new(1);
        log.step(Some(1), false);
        log.step(Some(5000), false);
        let s = log.summary();
        assert_eq!((s.beyond, s.max, s.p99), (1, Some(5000), Some(5000)));
        assert_eq!(s.counts, BTreeMap::from([(1, 1)]));
    }
}
