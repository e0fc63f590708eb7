//! What a run with faults went through ([`FaultCounts`]), why the
//! controller gave up ([`StopCause`]), and the words of both.

use serde::Serialize;
use shared::safety::Violation;

/// Why the controller gave up in [`run_with_faults`](super::run_with_faults), as the controller
/// process would.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopCause {
    /// `runtime.plant_lost_ticks` releases without a new state.
    PlantLost,
    /// `runtime.max_consecutive_misses` missed releases in a row (the limit).
    Misses(u32),
    /// A limit of the safety envelope (`[safety]`) broken for its hold.
    Envelope(Violation),
}

/// What the controller and the plant went through in [`run_with_faults`](super::run_with_faults).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct FaultCounts {
    /// Releases that stepped the law on a new state.
    pub fresh: u64,
    /// ... of which on a state older than the release (tick < release).
    pub old_states: u64,
    /// Releases without a new state (`STALE` in a process run).
    pub stale: u64,
    /// Stale releases that repeated the last command (`HOLD`).
    pub held: u64,
    /// Stale releases that commanded the safe output (`SAFE`).
    pub safe: u64,
    /// Releases the controller missed (`SKIPPED`).
    pub missed: u64,
    /// Plant steps in the plant's own safe behaviour (command timeout).
    pub plant_safe: u64,
    /// Largest tick gap between two states the law stepped on.
    pub max_gap: u64,
    /// The release at which the controller gave up and sent the safe stop;
    /// none after it. For [`StopCause::PlantLost`] that release is counted
    /// in `stale`, neither `held` nor `safe`; for [`StopCause::Misses`] in
    /// `missed` (the miss that reached the limit); for
    /// [`StopCause::Envelope`] in `fresh` (it stepped the law and sent its
    /// command, then the safe stop).
    pub safe_stop_at: Option<u64>,
    /// Why, when `safe_stop_at` is set.
    pub stop_cause: Option<StopCause>,
    /// The last state the law stepped on before the safe stop.
    pub last_state: Option<u64>,
    /// Releases after the safe stop: the controller process has exited
    /// (exit 1, safe stop; 3, the safety envelope) and runs none of them.
    pub after_stop: u64,
    /// Releases of the run (`scenario.ticks()`): `fresh + stale + missed +
    /// after_stop`.
    pub releases: u64,
}

impl StopCause {
    /// Why the controller stopped, the one wording of [`FaultCounts::outcome`]
    /// and of the `faults injected` line.
    fn describe(self) -> String {
        match self {
            StopCause::Misses(limit) => format!(
                "{limit} consecutive missed releases (limit runtime.max_consecutive_misses = {limit})"
            ),
            StopCause::PlantLost => {
                "plant lost (no new state for runtime.plant_lost_ticks releases)".to_string()
            }
            StopCause::Envelope(v) => v.to_string(),
        }
    }
}

impl FaultCounts {
    /// How the controller process would have ended the run, as a
    /// `summary.json` `outcome`: `completed`, or `safe stop: <cause> at
    /// release k` (the sim's words: the controller's own name the tick and
    /// its counters differently); a stop by the safety envelope in the
    /// controller's own words (`safety envelope: …`).
    pub fn outcome(&self) -> String {
        match (self.safe_stop_at, self.stop_cause) {
            (Some(_), Some(StopCause::Envelope(v))) => v.to_string(),
            (Some(k), Some(cause)) => format!("safe stop: {} at release {k}", cause.describe()),
            _ => "completed".to_string(),
        }
    }
}

impl std::fmt::Display for FaultCounts {
    /// The `fnnpid sim: faults injected: …` line: every release accounted
    /// for, the safe stop (when the controller would have stopped) included.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} fresh ({} on old states), {} stale ({} held, {} safe",
            self.fresh, self.old_states, self.stale, self.held, self.safe
        )?;
        // A plant-lost stop is a stale release; a miss-limit stop is missed.
        if self.stop_cause == Some(StopCause::PlantLost) {
            write!(f, ", 1 safe stop")?;
        }
        write!(f, "), {} missed releases", self.missed)?;
        if let Some(k) = self.safe_stop_at {
            let last = self
                .last_state
                .map_or_else(|| "none".to_string(), |s| s.to_string());
            let why = self
                .stop_cause
                .map_or_else(String::new, StopCause::describe);
            let code = match self.stop_cause {
                Some(StopCause::Envelope(_)) => shared::safety::envelope::ENVELOPE_EXIT_CODE,
                _ => 1,
            };
            write!(
                f,
                ", then the controller's safe stop at release {k} ({why}; last state stepped \
                 on: {last}), where the controller process exits {code}: the {} releases \
                 after it ran nothing",
                self.after_stop
            )?;
        }
        write!(
            f,
            "; {} releases in all, {} plant steps in safe mode, largest gap {} ticks",
            self.releases, self.plant_safe, self.max_gap
        )
    }
}
