//! `summary.json`'s `misses`: the late ticks of a process run by cause
//! ([`MissSummary`]); the rows are `misses.csv` (written by the controller,
//! the machine's columns added by `fnnpid run`, docs/BENCHMARKS.md).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// File name of the late ticks in the run folder.
pub const MISSES_FILE: &str = "misses.csv";

/// What a late tick is put down to, in the order the rules are tried.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cause {
    /// A release skipped after an overrun: the late tick before it.
    Overrun,
    /// The host took the controller's CPU (steal time rose on it).
    Steal,
    /// The loop was runnable but not running (a nonvoluntary switch, or its
    /// run-queue wait took a good part of the lateness).
    Preempted,
    /// Interrupt or softirq time rose on the controller's CPU.
    Interrupts,
    /// The wait for the state (drain) took most of the tick.
    Drain,
    /// The control law's step took most of the tick.
    Compute,
    /// The output to the command's publish took most of the tick.
    Publish,
    /// The wake-up came late while the loop was not waiting to run (its
    /// run-queue wait is under half the lateness) and nothing else was seen
    /// on its CPU: the timer's interrupt was taken late (interrupts off, an
    /// idle exit, or the host not running the vCPU without reporting steal),
    /// the machine's floor that cyclictest measures.
    Timer,
    /// A late wake-up on a CPU that could not be watched (the controller
    /// moved between CPUs around it).
    Unexplained,
    /// No sample of the machine covers the tick.
    NotSampled,
}

impl Cause {
    /// Is this a cause (not "unexplained" or "not sampled")?
    pub fn attributed(self) -> bool {
        !matches!(self, Cause::Unexplained | Cause::NotSampled)
    }

    /// The name in `misses.csv` and `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            Cause::Overrun => "overrun",
            Cause::Steal => "steal",
            Cause::Preempted => "preempted",
            Cause::Interrupts => "interrupts",
            Cause::Drain => "drain",
            Cause::Compute => "compute",
            Cause::Publish => "publish",
            Cause::Timer => "timer",
            Cause::Unexplained => "unexplained",
            Cause::NotSampled => "not_sampled",
        }
    }
}

/// The late ticks of a run by cause (`summary.json` `misses`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MissSummary {
    /// Rows of `misses.csv`: ticks later than the threshold, and releases
    /// skipped after an overrun.
    pub rows: u64,
    /// Rows put down to a cause.
    pub attributed: u64,
    /// `attributed / rows` (1 when there are none).
    pub attributed_share: f64,
    /// Rows per cause.
    pub by_cause: BTreeMap<Cause, u64>,
    /// How often the machine was sampled (µs).
    pub sample_interval_us: u64,
    /// Samples taken.
    pub samples: u64,
    /// The plant's own lateness beside each miss: `None`, since the plant
    /// reports none (`misses.csv` says `n/a`).
    pub plant_lateness: Option<String>,
}

impl MissSummary {
    /// The summary of rows with `causes`.
    pub fn of(causes: impl IntoIterator<Item = Cause>) -> Self {
        let mut s = Self::default();
        for c in causes {
            s.rows += 1;
            s.attributed += u64::from(c.attributed());
            *s.by_cause.entry(c).or_default() += 1;
        }
        s.attributed_share = if s.rows == 0 {
            1.0
        } else {
            s.attributed as f64 / s.rows as f64
        };
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_share_counts_causes_only() {
        let s = MissSummary::of([
            Cause::Steal,
            Cause::Unexplained,
            Cause::Compute,
            Cause::Steal,
        ]);
        assert_eq!((s.rows, s.attributed), (4, 3));
        assert_eq!(s.by_cause[&Cause::Steal], 2);
        assert!((s.attributed_share - 0.75).abs() < 1e-12);
        let text = serde_json::to_string(&s).unwrap();
        assert!(text.contains("\"steal\":2"), "{text}");
        assert_eq!(serde_json::from_str::<MissSummary>(&text).unwrap(), s);
        assert_eq!(MissSummary::of([]).attributed_share, 1.0);
    }
}
