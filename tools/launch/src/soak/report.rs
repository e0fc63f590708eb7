//! The soak's report: its figures and verdict (`OUT/soak.json`) and the
//! lines `fnnpid soak` prints from them.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::Resources;

/// One logger's share of the run.
#[derive(Debug, Clone, Serialize)]
pub struct Segment {
    /// Its folder.
    pub dir: PathBuf,
    /// Its exit status.
    pub exit: String,
    /// Ticks it logged.
    pub ticks_logged: u64,
    /// Ticks it did not log (before it started, after it stopped, or lost).
    pub ticks_lost: u64,
}

/// Everything the soak measured, and the verdict (`OUT/soak.json`).
#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    /// Every check held.
    pub passed: bool,
    /// The checks that failed.
    pub failures: Vec<String>,
    /// Requested duration (s).
    pub duration_s: f64,
    /// Wall time of the whole soak (s).
    pub wall_s: f64,
    /// Ticks of the scenario.
    pub ticks: u64,
    /// Ticks the controller ran (its `timing.json`).
    pub controller_ticks: u64,
    /// Deadline misses.
    pub misses: u64,
    /// Longest run of consecutive misses.
    pub max_consecutive_misses: u64,
    /// Release lateness percentiles (ns), from `timing.json`.
    pub lateness_ns: Option<runfolder::Percentiles>,
    /// Logger segments, in order.
    pub segments: Vec<Segment>,
    /// Logger restarts done.
    pub logger_restarts: u64,
    /// Distinct ticks logged by some segment.
    pub ticks_logged: u64,
    /// Ticks no segment logged.
    pub ticks_lost: u64,
    /// Ticks logged by two segments (must be 0).
    pub ticks_logged_twice: u64,
    /// Plant resources at the start and the end.
    pub plant: [Resources; 2],
    /// Controller resources at the start and the end.
    pub controller: [Resources; 2],
    /// iceoryx2 nodes of the soak's processes left after they exited.
    pub nodes_left: u64,
}

/// Prints the report, one line per subject, then each failure.
pub(super) fn print_report(r: &SoakReport, out: &Path) {
    shared::outln!("soak folder      {}", out.display());
    shared::outln!(
        "verdict          {}",
        if r.passed { "PASSED" } else { "FAILED" }
    );
    shared::outln!(
        "run              {} s requested, {:.1} s wall, {} ticks, controller ran {}",
        r.duration_s,
        r.wall_s,
        r.ticks,
        r.controller_ticks
    );
    shared::outln!(
        "timing           misses {} (max {} consecutive), lateness {}",
        r.misses,
        r.max_consecutive_misses,
        r.lateness_ns.map_or_else(
            || "-".to_string(),
            |p| format!(
                "p50 {} p99 {} p99.99 {} max {} ns",
                p.p50, p.p99, p.p9999, p.max
            )
        )
    );
    shared::outln!(
        "logger           {} restarts, {} segments; {} ticks logged + {} lost = {} (logged twice: {})",
        r.logger_restarts,
        r.segments.len(),
        r.ticks_logged,
        r.ticks_lost,
        r.ticks_logged + r.ticks_lost,
        r.ticks_logged_twice
    );
    for (who, [a, b]) in [("plant", r.plant), ("controller", r.controller)] {
        shared::outln!(
            "{who:<16} rss {} -> {} kB, files {} -> {}, shm maps {} -> {} ({} -> {} kB)",
            a.rss_kb,
            b.rss_kb,
            a.open_files,
            b.open_files,
            a.shm_mappings,
            b.shm_mappings,
            a.shm_mapped_kb,
            b.shm_mapped_kb
        );
    }
    shared::outln!("nodes left       {}", r.nodes_left);
    for f in &r.failures {
        shared::outln!("FAILED: {f}");
    }
}
