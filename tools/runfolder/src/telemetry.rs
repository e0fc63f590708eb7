//! `telemetry.csv` of a process run, as far as a replay reads it: per
//! controller tick, the tick of the state it used and what it did with its
//! input (`shared::msg::telemetry_flags`).

use std::path::Path;

use crate::csv::{cell, read_rows};
use crate::RunFolderError;

/// File name of the controller's per-tick telemetry (process runs).
pub const TELEMETRY_FILE: &str = "telemetry.csv";

/// One controller tick of `telemetry.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TelemetryRow {
    /// Controller tick.
    pub tick: u64,
    /// Tick of the state the tick used.
    pub state_tick: u64,
    /// Telemetry flags (`shared::msg::telemetry_flags`).
    pub flags: u32,
}

/// Reads `tick`, `state_tick` and `flags` of every row of `telemetry.csv`.
pub fn read_telemetry(path: &Path) -> Result<Vec<TelemetryRow>, RunFolderError> {
    read_rows(path, &["tick", "state_tick", "flags"], |c| {
        Ok(TelemetryRow {
            tick: cell("tick", c[0], "a tick number")?,
            state_tick: cell("state_tick", c[1], "a tick number")?,
            flags: cell("flags", c[2], "a 32-bit flag set")?,
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_by_name_and_names_the_bad_line() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join(TELEMETRY_FILE);
        std::fs::write(&p, "tick,x,state_tick,flags\n0,9,0,0\n1,9,0,4\n\n").unwrap();
        let rows = read_telemetry(&p).unwrap();
        assert_eq!(
            rows[1],
            TelemetryRow {
                tick: 1,
                state_tick: 0,
                flags: 4
            }
        );
        std::fs::write(&p, "tick,state_tick\n0,0\n").unwrap();
        let e = read_telemetry(&p).unwrap_err().to_string();
        assert!(e.contains("missing column `flags`"), "{e}");
        std::fs::write(&p, "tick,state_tick,flags\n0,0,0\n1,0,-1\n").unwrap();
        let e = read_telemetry(&p).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("`flags`"), "{e}");
    }
}
