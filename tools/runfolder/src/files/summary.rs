//! `summary.json`: one run at a glance ([`Summary`]): its identity, the
//! paper's metrics over `ticks.csv`, and, for a process run, the
//! controller's `timing.json` and the logger's `log.json` merged in.

use serde::{Deserialize, Serialize};
use shared::delay::DelaySummary;

use super::log::LogFile;
use super::timing::{Rt, Timing};
use crate::metrics::Metrics;

/// The content of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Controller kind as on the command line (`pid`, `fuzzy-pid`, `fnn-pid`, `none`).
    pub controller: String,
    /// `sim`, `lockstep`, `realtime` or `triggered`.
    pub mode: String,
    /// Ticks run.
    pub ticks: u64,
    /// The run's metrics (see docs/MODEL.md), and why they cover less than
    /// the run when they do.
    pub metrics: SummaryMetrics,
    /// Loop timing (process runs): `timing.json`'s `timing`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<Timing>,
    /// The loop delay the control law measured (`sim` and process runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay: Option<DelaySummary>,
    /// Real-time settings asked and granted (process runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rt: Option<Rt>,
    /// How the controller's run ended: a process run's `timing.json`
    /// `outcome`, one of `completed`, `safe stop: …`, `error: …`,
    /// `interrupted by signal N`; `sim`'s `completed`, or with `--faults`
    /// the safe stop the controller process would have made.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outcome: Option<String>,
    /// The logger's `log.json` (process runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log: Option<LogFile>,
    /// Real-time settings that were refused ("degraded: …"), empty when none.
    #[serde(default)]
    pub degraded: Vec<String>,
    /// The late ticks by cause (`fnnpid run` on a clock; `misses.csv`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub misses: Option<super::misses::MissSummary>,
}

/// `summary.json`'s `metrics`: the [`Metrics`]' keys, plus `incomplete` (why
/// they cover less than the run) when they do; only `incomplete` when there
/// are none.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SummaryMetrics {
    /// The metrics, when the run has any.
    #[serde(flatten)]
    pub values: Option<Metrics>,
    /// Why the metrics cover less than the run, or why there are none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub incomplete: Option<String>,
}

impl SummaryMetrics {
    /// Metrics over the whole run.
    pub fn complete(m: Metrics) -> Self {
        Self {
            values: Some(m),
            incomplete: None,
        }
    }

    /// No metrics, and why.
    pub fn none(why: String) -> Self {
        Self {
            values: None,
            incomplete: Some(why),
        }
    }

    /// Every metric by its key, in display order ([`Metrics::values`]);
    /// all `None` when the run has no metrics.
    pub fn values(&self) -> [(&'static str, Option<f64>); crate::metrics::METRIC_KEYS.len()] {
        match &self.values {
            Some(m) => m.values(),
            None => crate::metrics::METRIC_KEYS.map(|k| (k, None)),
        }
    }
}
