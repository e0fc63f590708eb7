//! Wake-up lateness in the format of `cyclictest -h N` ([`CyclicHist`]),
//! written and read by this one module: the loop's `lateness.hist` (written by
//! `fnnpid run` from the controller's `timing.hlog`), the bench's `loop.hist`
//! and `cyclictest.hist`, and cyclictest's own output, so the scripts that
//! plot cyclictest draw the loop and the machine's floor in one picture.
//!
//! The layout, as rt-tests' cyclictest prints it (one column per thread):
//!
//! ```text
//! # Histogram
//! 000000 000000 000000        bucket (µs) and count, tab between columns
//! …                             one row per bucket, 0 to N − 1
//! # Total: 000000297 000000297  wake-ups in the buckets
//! # Min Latencies: 00049 00061  µs
//! # Avg Latencies: 00077 00108
//! # Max Latencies: 02187 06043
//! # Histogram Overflows: 00003 00003
//! # Histogram Overflow at cycle number:   (only when the cycles are known)
//! # Thread 0: 00000 00060 00102
//! ```
//!
//! A loop's column comes from an HdrHistogram of nanoseconds
//! ([`Column::of_histogram`]): each recorded value falls in the bucket of its
//! bin's middle, at the histogram's resolution (3 significant digits: 1 µs up
//! to 2 ms). It has no overflow cycle numbers, so those lines are left out.
//! [`percentile_points`] is the one percentile curve of a histogram that the
//! report and the bench plot.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use hdrhistogram::Histogram;

/// File name of the loop's lateness histogram in a run folder (cyclictest's
/// `-h` format, [`CyclicHist`]).
pub const LATENESS_HIST_FILE: &str = "lateness.hist";

/// Buckets of [`LATENESS_HIST_FILE`] (µs): 20 ms, later wake-ups are overflows.
pub const LATENESS_HIST_BUCKETS: usize = 20_000;

/// Why a histogram could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum HistError {
    /// No bucket row at all.
    #[error("no histogram rows (was cyclictest run with -h?)")]
    NoRows,
    /// A summary line is missing.
    #[error("no `# {0}` line")]
    Missing(&'static str),
    /// Rows or summary lines disagree on the number of columns.
    #[error("line {line}: {found} columns where the histogram has {expected}")]
    Columns {
        /// 1-based line number.
        line: usize,
        /// Columns of the first row.
        expected: usize,
        /// Columns of this line.
        found: usize,
    },
    /// Reading or writing the file failed ([`RunFolderError::Read`],
    /// [`RunFolderError::Write`]).
    #[error(transparent)]
    File(#[from] crate::RunFolderError),
    /// The file does not parse.
    #[error("`{path}`: {source}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// Why.
        source: Box<HistError>,
    },
}

/// One column (cyclictest: one thread) of a histogram.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Column {
    /// Wake-ups per bucket of 1 µs, bucket 0 first.
    pub counts: Vec<u64>,
    /// Smallest latency (µs).
    pub min_us: u64,
    /// Mean latency, overflows included (µs, rounded down).
    pub avg_us: u64,
    /// Largest latency (µs).
    pub max_us: u64,
    /// Wake-ups later than the last bucket.
    pub overflows: u64,
    /// The cycles of the overflows cyclictest lists (at most one per
    /// bucket), and how many more there were; `None` when not known.
    pub overflow_cycles: Option<(Vec<u64>, u64)>,
}

/// A histogram in cyclictest's `-h` layout.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct CyclicHist {
    /// One per thread (the loop's: one).
    pub columns: Vec<Column>,
    /// Comment lines written after `# Histogram`, each without its `# `.
    pub notes: Vec<String>,
}

impl Column {
    /// The column of a histogram of nanoseconds over `buckets` buckets of 1 µs.
    pub fn of_histogram(h: &Histogram<u64>, buckets: usize) -> Self {
        let mut counts = vec![0u64; buckets];
        let mut overflows = 0;
        for v in h.iter_recorded() {
            let us = h.median_equivalent(v.value_iterated_to()) / 1000;
            match counts.get_mut(us as usize) {
                Some(c) => *c += v.count_at_value(),
                None => overflows += v.count_at_value(),
            }
        }
        let empty = h.is_empty();
        Column {
            counts,
            min_us: if empty { 0 } else { h.min() / 1000 },
            avg_us: if empty { 0 } else { (h.mean() / 1000.0) as u64 },
            max_us: if empty { 0 } else { h.max() / 1000 },
            overflows,
            overflow_cycles: None,
        }
    }

    /// Wake-ups in the buckets (cyclictest's `# Total`).
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// Every wake-up, the overflows recorded at the column's max, into a
    /// histogram of nanoseconds (values clamped to `1..=max_ns`).
    pub fn record_into(&self, h: &mut Histogram<u64>, max_ns: u64) {
        let mut rec = |us: u64, n: u64| {
            if n > 0 {
                let _ = h.record_n(us.saturating_mul(1000).clamp(1, max_ns), n);
            }
        };
        for (b, &c) in self.counts.iter().enumerate() {
            rec(b as u64, c);
        }
        rec(self.max_us, self.overflows);
    }

    /// Adds another run's column (same buckets): counts and overflows summed,
    /// the extremes kept, the means weighted; overflow cycles dropped (they
    /// count from each run's start).
    pub fn merge(&mut self, o: &Column) {
        let (n, m) = (self.total() + self.overflows, o.total() + o.overflows);
        if self.counts.len() < o.counts.len() {
            self.counts.resize(o.counts.len(), 0);
        }
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            *a += b;
        }
        self.avg_us = match (n, m) {
            (0, _) => o.avg_us,
            (_, 0) => self.avg_us,
            _ => {
                ((self.avg_us as u128 * n as u128 + o.avg_us as u128 * m as u128) / (n + m) as u128)
                    as u64
            }
        };
        self.min_us = match (n, m) {
            (0, _) => o.min_us,
            (_, 0) => self.min_us,
            _ => self.min_us.min(o.min_us),
        };
        self.max_us = self.max_us.max(o.max_us);
        self.overflows += o.overflows;
        self.overflow_cycles = None;
    }
}

impl CyclicHist {
    /// One column from a histogram of nanoseconds, with notes.
    pub fn of_histogram(h: &Histogram<u64>, buckets: usize, notes: &[&str]) -> Self {
        CyclicHist {
            columns: vec![Column::of_histogram(h, buckets)],
            notes: notes.iter().map(|s| s.to_string()).collect(),
        }
    }

    /// The text, as cyclictest prints it (rows of the longest column).
    pub fn to_text(&self) -> String {
        let mut s = String::from("# Histogram\n");
        for n in &self.notes {
            let _ = writeln!(s, "# {n}");
        }
        let rows = self
            .columns
            .iter()
            .map(|c| c.counts.len())
            .max()
            .unwrap_or(0);
        for b in 0..rows {
            let _ = write!(s, "{b:06} ");
            for (i, c) in self.columns.iter().enumerate() {
                let sep = if i == 0 { "" } else { "\t" };
                let _ = write!(s, "{sep}{:06}", c.counts.get(b).copied().unwrap_or(0));
            }
            s.push('\n');
        }
        let line = |s: &mut String, title: &str, width: usize, f: fn(&Column) -> u64| {
            s.push_str("# ");
            s.push_str(title);
            for c in &self.columns {
                let _ = write!(s, " {:0width$}", f(c));
            }
            s.push('\n');
        };
        line(&mut s, "Total:", 9, Column::total);
        line(&mut s, "Min Latencies:", 5, |c| c.min_us);
        line(&mut s, "Avg Latencies:", 5, |c| c.avg_us);
        line(&mut s, "Max Latencies:", 5, |c| c.max_us);
        line(&mut s, "Histogram Overflows:", 5, |c| c.overflows);
        if self.columns.iter().all(|c| c.overflow_cycles.is_some()) && !self.columns.is_empty() {
            s.push_str("# Histogram Overflow at cycle number:\n");
            for (i, c) in self.columns.iter().enumerate() {
                let _ = write!(s, "# Thread {i}:");
                if let Some((cycles, others)) = &c.overflow_cycles {
                    for n in cycles {
                        let _ = write!(s, " {n:05}");
                    }
                    if *others > 0 {
                        let _ = write!(s, " # {others:05} others");
                    }
                }
                s.push('\n');
            }
            s.push('\n');
        }
        s
    }

    /// Parses cyclictest's `-h` output (or a file [`CyclicHist::to_text`]
    /// wrote); lines that are neither rows nor summary lines are skipped, and
    /// so are the notes.
    pub fn parse(text: &str) -> Result<Self, HistError> {
        let mut rows: Vec<(usize, Vec<u64>)> = Vec::new();
        let mut width = None;
        let mut sums: [Option<Vec<u64>>; 4] = Default::default();
        let mut cycles: Vec<(Vec<u64>, u64)> = Vec::new();
        let mut in_cycles = false;
        let check = |n: usize, line: usize, width: &mut Option<usize>| match *width {
            Some(w) if w != n => Err(HistError::Columns {
                line,
                expected: w,
                found: n,
            }),
            _ => {
                *width = Some(n);
                Ok(())
            }
        };
        for (i, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if let Some(rest) = line.strip_prefix('#') {
                let rest = rest.trim();
                if rest.starts_with("Histogram Overflow at cycle number") {
                    in_cycles = true;
                    continue;
                }
                if let Some(t) = rest.strip_prefix("Thread ").filter(|_| in_cycles) {
                    let list = t.split_once(':').map_or("", |(_, l)| l);
                    let (listed, others) = list.split_once('#').unwrap_or((list, ""));
                    cycles.push((
                        numbers(listed).unwrap_or_default(),
                        others
                            .split_whitespace()
                            .next()
                            .and_then(|n| n.parse().ok())
                            .unwrap_or(0),
                    ));
                    continue;
                }
                for (k, key) in SUMS.iter().enumerate() {
                    if let Some(v) = rest.strip_prefix(key).and_then(numbers) {
                        check(v.len(), i + 1, &mut width)?;
                        sums[k] = Some(v);
                    }
                }
                continue;
            }
            in_cycles = false;
            let Some(mut v) = numbers(line) else {
                continue;
            };
            if v.len() < 2 {
                continue;
            }
            let b = v.remove(0) as usize;
            check(v.len(), i + 1, &mut width)?;
            rows.push((b, v));
        }
        let n = width
            .filter(|_| !rows.is_empty())
            .ok_or(HistError::NoRows)?;
        let len = rows.iter().map(|(b, _)| b + 1).max().unwrap_or(0);
        let [min, avg, max, over] = sums;
        let get = |v: &Option<Vec<u64>>, name, i: usize| {
            v.as_ref().map(|v| v[i]).ok_or(HistError::Missing(name))
        };
        let mut columns = Vec::with_capacity(n);
        for i in 0..n {
            let mut counts = vec![0u64; len];
            for (b, v) in &rows {
                counts[*b] += v[i];
            }
            let max_us = get(&max, "Max Latencies", i)?;
            columns.push(Column {
                counts,
                min_us: get(&min, "Min Latencies", i).unwrap_or(0),
                avg_us: get(&avg, "Avg Latencies", i).unwrap_or(0),
                max_us,
                overflows: get(&over, "Histogram Overflows", i).unwrap_or(0),
                overflow_cycles: (cycles.len() == n).then(|| cycles[i].clone()),
            });
        }
        Ok(CyclicHist {
            columns,
            notes: Vec::new(),
        })
    }

    /// Writes [`CyclicHist::to_text`] to `path`.
    pub fn write(&self, path: &Path) -> Result<(), HistError> {
        std::fs::write(path, self.to_text()).map_err(|source| crate::RunFolderError::Write {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(())
    }

    /// Reads and parses `path`.
    pub fn read(path: &Path) -> Result<Self, HistError> {
        let text = std::fs::read_to_string(path).map_err(|source| crate::RunFolderError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text).map_err(|e| HistError::Parse {
            path: path.to_path_buf(),
            source: Box::new(e),
        })
    }
}

/// The summary lines after `# ` that carry one number per column, in the
/// order min, avg, max, overflows.
const SUMS: [&str; 4] = [
    "Min Latencies:",
    "Avg Latencies:",
    "Max Latencies:",
    "Histogram Overflows:",
];

/// Every whitespace-separated token of `s` as a number; `None` if one is not.
fn numbers(s: &str) -> Option<Vec<u64>> {
    s.split_whitespace().map(|t| t.parse().ok()).collect()
}

/// Quantile steps per halving of the distance to 100 % in [`percentile_points`].
pub const TICKS_PER_HALF_DISTANCE: u32 = 4;

/// (percent, value) points of a histogram: HdrHistogram's own percentile
/// distribution (the rows of a `.hgrm`), [`TICKS_PER_HALF_DISTANCE`] steps
/// per halving of 1 − q, up to the last quantile the sample count resolves,
/// which is the maximum at 100 %. Empty for an empty histogram.
pub fn percentile_points(h: &Histogram<u64>) -> Vec<(f64, f64)> {
    if h.is_empty() {
        return Vec::new();
    }
    h.iter_quantiles(TICKS_PER_HALF_DISTANCE)
        .map(|v| {
            (
                100.0 * v.quantile_iterated_to(),
                v.value_iterated_to() as f64,
            )
        })
        .collect()
}

#[cfg(test)]
mod tests;
