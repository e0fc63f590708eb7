//! The bench's output: `bench.json` (every figure) and `bench.md` (the
//! tables). [`targets`] holds the targets each figure is held against,
//! [`page`] and [`lateness`] write the tables, [`cells`] their cells.

mod cells;
mod lateness;
mod page;
mod targets;

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

pub use self::targets::{target, Rule, Target};
use super::compute::ComputeReport;
use super::jitter::JitterReport;
use super::lockstep::LockstepReport;
use super::machine::{Machine, RtProbe};
use super::procs::ProcUsage;
use super::rate::RateReport;
use super::rtt::RttReport;
use super::stats::Percentiles;

/// Everything one bench run measured.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BenchReport {
    /// The command line, as typed.
    pub command: String,
    /// `--quick` was given.
    pub quick: bool,
    /// Start time (Unix seconds).
    pub started_unix_s: u64,
    /// Duration of the whole bench (s).
    #[serde(deserialize_with = "crate::nan::f64")]
    pub elapsed_s: f64,
    /// Scenario file the runs are based on.
    pub scenario: String,
    /// Controller law of the process runs.
    pub controller: String,
    /// The machine.
    pub machine: Machine,
    /// Real-time settings this user may take (probed by the bench itself).
    pub rt_probe: RtProbe,
    /// Real-time settings the controller asked for and was granted (jitter run).
    pub rt_granted: Option<runfolder::Rt>,
    /// "degraded: …" notes of the controller.
    pub degraded: Option<Vec<String>>,
    /// Stage 1.
    pub ipc: Option<RttReport>,
    /// Stage 2.
    pub jitter: Option<JitterReport>,
    /// Stage 3.
    pub rate: Option<RateReport>,
    /// Stage 4.
    pub lockstep: Option<LockstepReport>,
    /// The rate sweep's late ticks by cause (`misses.csv` of each run).
    pub misses: Option<crate::misses::MissCauses>,
    /// Stage 5, per law (ns).
    pub compute_ns: BTreeMap<String, Percentiles>,
    /// Stage 5 in full.
    pub compute: Option<ComputeReport>,
    /// Stage 7: the Zenoh bridge's hop and the loop with and without it.
    pub bridge: Option<crate::zenoh_hop::BridgeReport>,
    /// Stage 6: per run, per process.
    pub footprint: BTreeMap<String, BTreeMap<String, ProcUsage>>,
    /// The targets, each with its rule and verdict.
    pub targets: Vec<Target>,
    /// Stages that failed, with why.
    pub errors: BTreeMap<String, String>,
}

impl BenchReport {
    /// Reads a `bench.json` written by [`BenchReport::write`].
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("{} is not a bench.json of this version", path.display()))
    }

    /// Writes `bench.json` and `bench.md` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_string_pretty(self).context("cannot serialize bench.json")?;
        let p = dir.join("bench.json");
        std::fs::write(&p, json).with_context(|| format!("cannot write {}", p.display()))?;
        let p = dir.join("bench.md");
        std::fs::write(&p, self.markdown())
            .with_context(|| format!("cannot write {}", p.display()))?;
        Ok(())
    }

    /// The report as Markdown tables.
    pub fn markdown(&self) -> String {
        let mut m = String::new();
        let _ = self.write_markdown(&mut m);
        m
    }

    fn write_markdown(&self, m: &mut String) -> std::fmt::Result {
        page::header(m, self)?;
        if !self.targets.is_empty() {
            page::targets(m, &self.targets)?;
        }
        if let Some(i) = &self.ipc {
            page::ipc(m, i)?;
        }
        if let Some(j) = &self.jitter {
            lateness::jitter(m, j)?;
        }
        if let Some(r) = &self.rate {
            lateness::rate(m, r)?;
        }
        if let Some(l) = &self.lockstep {
            page::lockstep(m, l)?;
        }
        if let Some(c) = &self.compute {
            page::compute(m, c)?;
        }
        if let Some(b) = &self.bridge {
            m.push_str(&crate::zenoh_hop::markdown(b));
        }
        if !self.footprint.is_empty() {
            page::footprint(m, &self.footprint)?;
        }
        if !self.errors.is_empty() {
            page::errors(m, &self.errors)?;
        }
        Ok(())
    }
}
