//! The run files the bench reads back, with the run folder's own types
//! (`runfolder`): a controller's `timing.json` ([`runfolder::TimingFile`])
//! or the `summary.json` of `fnnpid run` ([`runfolder::Summary`]), as one
//! [`RunFiles`]. The only module of the bench that opens them.

use std::path::Path;

use anyhow::{Context, Result};
use runfolder::{LogFile, MissSummary, Rt, Summary, Timing, TimingFile};

/// What one loop run wrote of its timing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunFiles {
    /// Ticks in `ticks.csv` (`summary.json`'s `ticks`; 0 from `timing.json`).
    pub rows: u64,
    /// The controller's counters and percentiles.
    pub timing: Timing,
    /// Real-time settings asked and granted.
    pub rt: Rt,
    /// Settings refused ("degraded: …").
    pub degraded: Vec<String>,
    /// The logger's `log.json` (`fnnpid run` only).
    pub log: Option<LogFile>,
    /// The late ticks by cause (`fnnpid run` on a clock only).
    pub misses: Option<MissSummary>,
}

impl RunFiles {
    /// A controller's `timing.json` at `path`.
    pub fn timing_json(path: &Path) -> Result<Self> {
        let f: TimingFile = runfolder::read_json(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        Ok(Self {
            rows: 0,
            timing: f.timing,
            rt: f.rt,
            degraded: f.degraded,
            log: None,
            misses: None,
        })
    }

    /// The `summary.json` of `fnnpid run` at `path`.
    pub fn summary_json(path: &Path) -> Result<Self> {
        let s: Summary = runfolder::read_json(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        Ok(Self {
            rows: s.ticks,
            timing: s.timing.unwrap_or_default(),
            rt: s.rt.unwrap_or_default(),
            degraded: s.degraded,
            log: s.log,
            misses: s.misses,
        })
    }

    /// Ticks the logger lost, when it ran.
    pub fn ticks_lost(&self) -> Option<u64> {
        self.log.as_ref().map(|l| l.ticks_lost)
    }
}
