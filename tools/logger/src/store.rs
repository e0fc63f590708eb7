//! The logger's bookkeeping: lost ticks as gaps, samples kept by tick in
//! fixed rings, and buffered CSV files.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use runfolder::Gap;

use super::{LoggerError, MASK, RING};

/// Counts ticks seen in increasing order and records the ticks skipped.
#[derive(Debug, Default)]
pub(super) struct GapTracker {
    pub(super) next: u64,
    pub(super) seen: u64,
    pub(super) gaps: Vec<Gap>,
}

impl GapTracker {
    /// Notes `tick`; false if it is not newer than the last one seen.
    pub(super) fn see(&mut self, tick: u64) -> bool {
        if tick < self.next {
            return false;
        }
        if tick > self.next {
            self.gaps.push(Gap {
                first_tick: self.next,
                last_tick: tick - 1,
                count: tick - self.next,
            });
        }
        self.next = tick + 1;
        self.seen += 1;
        true
    }

    /// Closes the count at `total` ticks.
    pub(super) fn finish(&mut self, total: u64) {
        if self.next < total {
            self.gaps.push(Gap {
                first_tick: self.next,
                last_tick: total - 1,
                count: total - self.next,
            });
            self.next = total;
        }
    }

    pub(super) fn lost(&self) -> u64 {
        self.gaps.iter().map(|g| g.count).sum()
    }
}

/// Samples kept by tick number in a fixed ring (no allocation after creation).
pub(super) struct TickRing<T: Copy> {
    slots: Vec<Option<(u64, T)>>,
    newest: Option<u64>,
}

impl<T: Copy> TickRing<T> {
    pub(super) fn new() -> Self {
        Self {
            slots: vec![None; RING],
            newest: None,
        }
    }

    pub(super) fn put(&mut self, tick: u64, value: T) {
        self.slots[(tick & MASK) as usize] = Some((tick, value));
        self.newest = Some(self.newest.map_or(tick, |n| n.max(tick)));
    }

    pub(super) fn get(&self, tick: u64) -> Option<T> {
        match self.slots[(tick & MASK) as usize] {
            Some((t, v)) if t == tick => Some(v),
            _ => None,
        }
    }

    /// True when a sample newer than `tick` was seen: `tick`'s will not come.
    pub(super) fn passed(&self, tick: u64) -> bool {
        self.newest.is_some_and(|n| n > tick)
    }
}

/// A CSV file written through a buffer, remembering its path for errors.
pub(super) struct CsvFile {
    path: PathBuf,
    out: BufWriter<File>,
}

impl CsvFile {
    pub(super) fn create(path: PathBuf, header: &str) -> Result<Self, LoggerError> {
        let file = File::create(&path).map_err(|source| LoggerError::Io {
            path: path.clone(),
            source,
        })?;
        let mut f = Self {
            path,
            out: BufWriter::with_capacity(1 << 16, file),
        };
        f.write(header)?;
        f.write("\n")?;
        Ok(f)
    }

    pub(super) fn write(&mut self, s: &str) -> Result<(), LoggerError> {
        self.out
            .write_all(s.as_bytes())
            .map_err(|source| LoggerError::Io {
                path: self.path.clone(),
                source,
            })
    }

    pub(super) fn flush(&mut self) -> Result<(), LoggerError> {
        self.out.flush().map_err(|source| LoggerError::Io {
            path: self.path.clone(),
            source,
        })
    }
}
