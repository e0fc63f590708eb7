//! The controller's record of its late ticks: one [`MissRow`] per tick whose
//! command went out more than a threshold after its release (by default the
//! deadline, so one row per miss), and per release skipped after an overrun,
//! kept in a fixed-size array made before the loop ([`MissLog`]: recording
//! allocates nothing; rows beyond its capacity are counted, not kept), and
//! written at the end as `misses.csv` ([`MISSES_FILE`]).
//!
//! Each row carries the tick's phases (wake-up, drain, compute, publish,
//! send) and the phase blamed ([`Phase`]): the one that took the most of the
//! time from release to command publish. The launcher adds what the machine
//! did in the same interval (`tools::launch::misses`).

use std::fmt;
use std::io::Write;
use std::path::Path;
use std::str::FromStr;

/// File name of the controller's late ticks in the run folder: the run
/// folder's name for it (`runfolder`, which owns every run file's name).
pub use runfolder::MISSES_FILE;

/// Rows a [`MissLog`] keeps by default (about 300 kB).
pub const MISS_CAPACITY: usize = 4096;

/// The phase of a tick blamed for its lateness.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub enum Phase {
    /// The wake-up: actual release minus planned release.
    #[default]
    Wake,
    /// Wake-up to the input decided (draining and checking the state).
    Drain,
    /// The control law's step.
    Compute,
    /// The law's output to the command published (policy, envelope, publish).
    Publish,
    /// Command published to telemetry published (after the command: it
    /// delays the next tick, not this one's command).
    Send,
    /// A release skipped after an overrun: no phase of its own.
    Skipped,
}

impl Phase {
    /// Every phase, in the order of a tick.
    pub const ALL: [Phase; 6] = [
        Phase::Wake,
        Phase::Drain,
        Phase::Compute,
        Phase::Publish,
        Phase::Send,
        Phase::Skipped,
    ];

    /// The name in `misses.csv`.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Wake => "wake",
            Phase::Drain => "drain",
            Phase::Compute => "compute",
            Phase::Publish => "publish",
            Phase::Send => "send",
            Phase::Skipped => "skipped",
        }
    }
}

impl fmt::Display for Phase {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Phase {
    type Err = MissesError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Phase::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| MissesError::Parse(format!("unknown phase `{s}`")))
    }
}

/// One late tick (all times ns, CLOCK_MONOTONIC).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MissRow {
    /// The release slot.
    pub tick: u64,
    /// Its planned release.
    pub planned_ns: u64,
    /// Wake-up minus planned release (may be negative with a lead wake-up).
    pub wake_ns: i64,
    /// Wake-up to the input decided.
    pub drain_ns: u64,
    /// The law's step.
    pub compute_ns: u64,
    /// The rest up to the command's publish.
    pub publish_ns: u64,
    /// Command published to telemetry published.
    pub send_ns: u64,
    /// Command publish minus planned release (for a skipped release: when it
    /// was skipped).
    pub lateness_ns: i64,
    /// A release skipped after an overrun.
    pub skipped: bool,
}

impl MissRow {
    /// The phase that took the most of release → publish (a skipped release:
    /// [`Phase::Skipped`]).
    pub fn blamed(&self) -> Phase {
        if self.skipped {
            return Phase::Skipped;
        }
        let mut best = (Phase::Wake, self.wake_ns.max(0) as u64);
        for (p, v) in [
            (Phase::Drain, self.drain_ns),
            (Phase::Compute, self.compute_ns),
            (Phase::Publish, self.publish_ns),
        ] {
            if v > best.1 {
                best = (p, v);
            }
        }
        best.0
    }

    /// When the tick ended: planned release plus lateness (ns).
    pub fn end_ns(&self) -> u64 {
        self.planned_ns.saturating_add_signed(self.lateness_ns)
    }
}

/// Why `misses.csv` could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum MissesError {
    /// Reading or writing the file failed.
    #[error("misses.csv: {0}")]
    Io(#[from] std::io::Error),
    /// A line is not a row.
    #[error("misses.csv: {0}")]
    Parse(String),
}

/// The header of the controller's `misses.csv`.
pub const HEADER: &str =
    "tick,planned_ns,wake_ns,drain_ns,compute_ns,publish_ns,send_ns,lateness_ns,skipped,phase";

/// The late ticks of a run, in a fixed-size array.
pub struct MissLog {
    rows: Box<[MissRow]>,
    len: usize,
    /// Rows that did not fit.
    pub dropped: u64,
    /// Command publish later than this after the release is recorded (ns).
    pub threshold_ns: u64,
}

impl MissLog {
    /// An empty log of `capacity` rows recording ticks later than
    /// `threshold_ns` (allocates here, never in [`MissLog::record`]).
    pub fn new(capacity: usize, threshold_ns: u64) -> Self {
        Self {
            rows: vec![MissRow::default(); capacity].into_boxed_slice(),
            len: 0,
            dropped: 0,
            threshold_ns,
        }
    }

    /// Is a tick `lateness_ns` late to be recorded?
    pub fn is_late(&self, lateness_ns: i64) -> bool {
        lateness_ns > 0 && lateness_ns as u64 > self.threshold_ns
    }

    /// Keeps `row` (or counts it as dropped when full); never allocates.
    pub fn record(&mut self, row: MissRow) {
        match self.rows.get_mut(self.len) {
            Some(slot) => {
                *slot = row;
                self.len += 1;
            }
            None => self.dropped += 1,
        }
    }

    /// The rows kept, in the order recorded.
    pub fn rows(&self) -> &[MissRow] {
        &self.rows[..self.len]
    }

    /// Writes `misses.csv` (header and one line per row) to `path`.
    pub fn write_csv(&self, path: &Path) -> Result<(), MissesError> {
        write_rows(path, self.rows())
    }
}

/// Writes `rows` as the controller's `misses.csv`.
pub fn write_rows(path: &Path, rows: &[MissRow]) -> Result<(), MissesError> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{HEADER}")?;
    for r in rows {
        writeln!(w, "{}", line(r))?;
    }
    w.flush()?;
    Ok(())
}

/// One row as a line of `misses.csv` (no newline).
pub fn line(r: &MissRow) -> String {
    format!(
        "{},{},{},{},{},{},{},{},{},{}",
        r.tick,
        r.planned_ns,
        r.wake_ns,
        r.drain_ns,
        r.compute_ns,
        r.publish_ns,
        r.send_ns,
        r.lateness_ns,
        u8::from(r.skipped),
        r.blamed()
    )
}

/// Reads the rows of a `misses.csv` written by [`write_rows`] (extra
/// columns after the controller's are ignored).
pub fn read_rows(text: &str) -> Result<Vec<MissRow>, MissesError> {
    let mut lines = text.lines();
    match lines.next() {
        Some(h) if h.starts_with(HEADER) => {}
        _ => return Err(MissesError::Parse("no header".into())),
    }
    lines
        .filter(|l| !l.is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let bad = || MissesError::Parse(format!("bad row `{l}`"));
            let u = |i: usize| f.get(i).and_then(|v| v.parse::<u64>().ok()).ok_or_else(bad);
            let s = |i: usize| f.get(i).and_then(|v| v.parse::<i64>().ok()).ok_or_else(bad);
            Ok(MissRow {
                tick: u(0)?,
                planned_ns: u(1)?,
                wake_ns: s(2)?,
                drain_ns: u(3)?,
                compute_ns: u(4)?,
                publish_ns: u(5)?,
                send_ns: u(6)?,
                lateness_ns: s(7)?,
                skipped: u(8)? != 0,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(wake: i64, drain: u64, compute: u64, publish: u64) -> MissRow {
        MissRow {
            tick: 7,
            planned_ns: 1_000,
            wake_ns: wake,
            drain_ns: drain,
            compute_ns: compute,
            publish_ns: publish,
            send_ns: 3,
            lateness_ns: wake + (drain + compute + publish) as i64,
            skipped: false,
        }
    }

    #[test]
    fn the_largest_phase_is_blamed() {
        assert_eq!(row(90, 1, 2, 3).blamed(), Phase::Wake);
        assert_eq!(row(5, 1, 80, 3).blamed(), Phase::Compute);
        assert_eq!(row(-5, 9, 2, 3).blamed(), Phase::Drain);
        assert_eq!(row(1, 1, 2, 30).blamed(), Phase::Publish);
        let skipped = MissRow {
            skipped: true,
            ..row(90, 1, 2, 3)
        };
        assert_eq!(skipped.blamed(), Phase::Skipped);
    }

    #[test]
    fn a_full_log_counts_instead_of_growing() {
        let mut log = MissLog::new(2, 10);
        assert!(!log.is_late(10) && log.is_late(11) && !log.is_late(-50));
        for _ in 0..5 {
            log.record(row(90, 1, 2, 3));
        }
        assert_eq!((log.rows().len(), log.dropped), (2, 3));
    }

    #[test]
    fn rows_round_trip_through_the_csv() {
        let dir = std::env::temp_dir().join(format!("misses-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(MISSES_FILE);
        let rows = [row(90, 1, 2, 3), row(-4, 1, 80, 3)];
        write_rows(&path, &rows).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.lines().nth(2).unwrap().ends_with(",0,compute"));
        assert_eq!(read_rows(&text).unwrap(), rows);
        assert!(read_rows("nonsense").is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
