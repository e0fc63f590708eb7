//! `log.json`: the logger's account of a run ([`LogFile`]): ticks logged and
//! lost, the lost runs of ticks ([`Gap`], also in `gaps.csv`), how the run
//! ended.

use serde::{Deserialize, Serialize};

use super::gaps::Gap;

/// The content of `log.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LogFile {
    /// Ticks of the scenario.
    pub ticks: u64,
    /// Ticks whose telemetry was received (rows of `ticks.csv`).
    pub ticks_logged: u64,
    /// Ticks lost (sum of the gaps' counts).
    pub ticks_lost: u64,
    /// The lost runs of ticks.
    pub gaps: Vec<Gap>,
    /// Rows written without their state (NaN in its place).
    pub rows_incomplete: u64,
    /// State samples received.
    pub state_samples: u64,
    /// State samples lost (gaps in the plant's tick numbers).
    pub state_lost: u64,
    /// Command samples received.
    pub command_samples: u64,
    /// Telemetry samples that repeated or went back in tick (ignored).
    pub out_of_order: u64,
    /// Samples with a tick at or beyond `ticks` (ignored).
    pub beyond_last_tick: u64,
    /// Of `ticks_lost`, the ticks after the last one seen when the logger was
    /// stopped early or the controller safe-stopped (most were never run).
    pub lost_after_stop: u64,
    /// Tick of the controller's command flagged `SAFE_STOP` (its last), if one
    /// was seen.
    pub safe_stop_tick: Option<u64>,
    /// How the run ended.
    pub end: EndReason,
    /// The limit of the safety envelope the controller stopped on, in its
    /// words (`safety envelope: force error 41.3 N beyond
    /// safety.force_error_max_n = 30 N for 10 ticks (tick 2210)`), as the
    /// logger's replay of the envelope over the rows it joined found it.
    /// Absent when it found none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub envelope: Option<String>,
    /// Set when the run came through a bridge forwarding every N-th tick
    /// only (`fnnpid bridge --every N`, N > 1): how many of `ticks_lost` were
    /// never sent. Absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decimation: Option<Decimation>,
}

/// How the logger's run ended (`log.json` `end`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EndReason {
    /// It saw the telemetry of the last tick.
    #[default]
    LastTick,
    /// It was asked to stop (SIGTERM / SIGINT) before that.
    Signal,
    /// The controller ended early with a safe stop (a command flagged
    /// `SAFE_STOP`); the ticks it never ran are the final gap.
    SafeStop,
    /// The controller went silent before its last tick (killed, or hung).
    ControllerGone,
}

impl EndReason {
    /// The name `log.json` gives it.
    pub fn as_str(self) -> &'static str {
        match self {
            EndReason::LastTick => "last-tick",
            EndReason::Signal => "signal",
            EndReason::SafeStop => "safe-stop",
            EndReason::ControllerGone => "controller-gone",
        }
    }
}

/// The ticks a decimating bridge did not send (a part of `ticks_lost`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Decimation {
    /// The bridge's `--every`: it sent the ticks that are multiples of it, and
    /// the last tick.
    pub every: u64,
    /// Lost ticks that the bridge did not send (not a multiple of `every`,
    /// not the last tick); `ticks_lost - ticks_not_sent` were really lost.
    pub ticks_not_sent: u64,
}

impl Decimation {
    /// The ticks of `gaps` that a bridge with `--every every` did not send in
    /// a run of `ticks` ticks.
    pub fn of(every: u64, ticks: u64, gaps: &[Gap]) -> Self {
        let every = every.max(1);
        let last = ticks.checked_sub(1);
        let not_sent = gaps
            .iter()
            .map(|g| {
                // Multiples of `every` in [first, last]: all sent.
                let upto = |t: u64| t / every + 1; // multiples in [0, t]
                let below = g.first_tick.checked_sub(1).map_or(0, upto);
                let multiples = upto(g.last_tick) - below;
                let final_tick = last
                    .is_some_and(|l| (g.first_tick..=g.last_tick).contains(&l) && l % every != 0);
                g.count - multiples - u64::from(final_tick)
            })
            .sum();
        Self {
            every,
            ticks_not_sent: not_sent,
        }
    }
}
