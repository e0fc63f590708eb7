//! `gaps.csv`: the runs of ticks whose telemetry never reached the logger,
//! one [`Gap`] a line under the header [`GAPS_HEADER`] (the same list as
//! `log.json`'s `gaps`).

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::RunFolderError;

/// The header line of `gaps.csv`.
pub const GAPS_HEADER: &str = "first_tick,last_tick,count";

/// A run of consecutive ticks whose telemetry never reached the logger.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Gap {
    /// First lost tick.
    pub first_tick: u64,
    /// Last lost tick (inclusive).
    pub last_tick: u64,
    /// Number of ticks lost: `last_tick - first_tick + 1`.
    pub count: u64,
}

/// Writes `gaps` to `path` as `gaps.csv`.
pub fn write_gaps(path: &Path, gaps: &[Gap]) -> Result<(), RunFolderError> {
    let mut text = format!("{GAPS_HEADER}\n");
    for g in gaps {
        let _ = writeln!(text, "{},{},{}", g.first_tick, g.last_tick, g.count);
    }
    crate::write_file(path, text.as_bytes())
}

/// Reads a `gaps.csv` back.
pub fn read_gaps(path: &Path) -> Result<Vec<Gap>, RunFolderError> {
    crate::csv::read_rows(path, &["first_tick", "last_tick", "count"], |cells| {
        let n = |i: usize, name: &str| crate::csv::cell::<u64>(name, cells[i], "a tick count");
        Ok(Gap {
            first_tick: n(0, "first_tick")?,
            last_tick: n(1, "last_tick")?,
            count: n(2, "count")?,
        })
    })
}
