//! The interval log (`timing.hlog`): one set of per-second interval
//! histograms handed to a writer thread through bounded channels of
//! pre-allocated sets, so the loop neither allocates nor does I/O, written in
//! HdrHistogram's interval-log format.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime};

use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
use hdrhistogram::serialization::V2DeflateSerializer;

use crate::clock::{now_ns, HistSet, TickTiming};

/// One interval's histograms on their way to the writer thread.
struct Interval {
    start_ns: u64,
    end_ns: u64,
    hist: HistSet,
}

/// Number of pre-allocated interval sets (one being filled, the rest in flight).
const INTERVAL_SLOTS: usize = 4;

/// Per-second interval histograms, written by a background thread in
/// HdrHistogram's interval-log format (`timing.hlog`).
pub struct IntervalLog {
    current: Option<Box<Interval>>,
    interval_ns: u64,
    full_tx: Option<SyncSender<Box<Interval>>>,
    free_rx: Receiver<Box<Interval>>,
    writer: Option<JoinHandle<std::io::Result<()>>>,
    /// The file being written, if any ([`IntervalLog::discard`] removes it).
    path: Option<std::path::PathBuf>,
}

impl IntervalLog {
    /// Starts the writer thread on `path` (None: keep no interval log). Call
    /// before raising the loop thread's priority: the writer inherits it otherwise.
    pub fn start(path: Option<&Path>, interval: Duration) -> std::io::Result<Self> {
        let (full_tx, full_rx) = sync_channel::<Box<Interval>>(INTERVAL_SLOTS);
        let (free_tx, free_rx) = sync_channel::<Box<Interval>>(INTERVAL_SLOTS);
        let mut writer = None;
        if let Some(p) = path {
            let file = File::create(p)?;
            for _ in 0..INTERVAL_SLOTS - 1 {
                let _ = free_tx.try_send(Box::new(Interval {
                    start_ns: 0,
                    end_ns: 0,
                    hist: HistSet::new(),
                }));
            }
            writer = Some(
                std::thread::Builder::new()
                    .name("hlog-writer".into())
                    .spawn(move || write_intervals(file, full_rx, free_tx))?,
            );
        }
        let current = path.map(|_| {
            Box::new(Interval {
                start_ns: 0,
                end_ns: 0,
                hist: HistSet::new(),
            })
        });
        Ok(Self {
            path: path.map(Path::to_path_buf),
            current,
            interval_ns: interval.as_nanos() as u64,
            full_tx: Some(full_tx),
            free_rx,
            writer,
        })
    }

    /// Records one tick at time `now_ns`; at each interval boundary hands the
    /// interval to the writer (if a free set is ready; otherwise the interval
    /// simply grows). Never allocates, never blocks.
    pub fn record(&mut self, now_ns: u64, t: &TickTiming) {
        let Some(cur) = self.current.as_mut() else {
            return;
        };
        if cur.start_ns == 0 {
            cur.start_ns = now_ns;
        }
        cur.hist.record(t);
        cur.end_ns = now_ns;
        if now_ns.saturating_sub(cur.start_ns) >= self.interval_ns {
            self.rotate(now_ns);
        }
    }

    fn rotate(&mut self, now_ns: u64) {
        if let Ok(mut fresh) = self.free_rx.try_recv() {
            fresh.start_ns = now_ns;
            fresh.end_ns = now_ns;
            if let (Some(full), Some(tx)) = (self.current.replace(fresh), self.full_tx.as_ref()) {
                // Cannot be full: only INTERVAL_SLOTS sets exist.
                let _ = tx.try_send(full);
            }
        }
    }

    /// Stops the writer and removes its file: for a controller refused
    /// before its first tick, whose folder must not hold the timing file of
    /// a loop that never ran.
    pub fn discard(mut self) {
        let path = self.path.take();
        let _ = self.finish();
        if let Some(p) = path {
            let _ = std::fs::remove_file(p);
        }
    }

    /// Sends the last interval and waits for the writer to finish the file.
    pub fn finish(mut self) -> std::io::Result<()> {
        if let (Some(last), Some(tx)) = (self.current.take(), self.full_tx.as_ref()) {
            if last.start_ns != 0 {
                let _ = tx.send(last);
            }
        }
        self.full_tx = None; // closes the channel: the writer ends
        match self.writer.take() {
            Some(h) => h
                .join()
                .unwrap_or_else(|_| Err(std::io::Error::other("interval-log writer panicked"))),
            None => Ok(()),
        }
    }
}

fn write_intervals(
    file: File,
    full_rx: Receiver<Box<Interval>>,
    free_tx: SyncSender<Box<Interval>>,
) -> std::io::Result<()> {
    let mut out = BufWriter::new(file);
    let mut ser = V2DeflateSerializer::new();
    let wall = SystemTime::now();
    let mono0 = now_ns();
    let mut log = IntervalLogWriterBuilder::new()
        .add_comment(
            "fnnpid controller timing, values in ns; tags: lateness compute cycle state_age",
        )
        .with_start_time(wall)
        .with_base_time(wall)
        .begin_log_with(&mut out, &mut ser)?;
    loop {
        let mut iv = match full_rx.recv_timeout(Duration::from_millis(500)) {
            Ok(iv) => iv,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        let start = Duration::from_nanos(iv.start_ns.saturating_sub(mono0));
        let dur = Duration::from_nanos(iv.end_ns.saturating_sub(iv.start_ns));
        for (tag, h) in iv.hist.tagged() {
            if h.is_empty() {
                continue;
            }
            log.write_histogram(h, start, dur, Tag::new(tag))
                .map_err(|e| std::io::Error::other(format!("{e}")))?;
        }
        iv.hist.reset();
        let _ = free_tx.try_send(iv);
    }
    drop(log);
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interval_log_is_readable() {
        let dir = std::env::temp_dir().join(format!("fnnpid-hlog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("timing.hlog");
        let mut log = IntervalLog::start(Some(&path), Duration::from_nanos(1_000)).unwrap();
        for i in 0..10u64 {
            log.record(
                1_000_000 + i * 500,
                &TickTiming {
                    lateness_ns: 10 + i as i64,
                    compute_ns: 5,
                    cycle_ns: Some(500),
                    state_age_ns: 20,
                    fresh: true,
                },
            );
        }
        log.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let n = hdrhistogram::serialization::interval_log::IntervalLogIterator::new(&bytes)
            .filter(|e| {
                matches!(
                    e,
                    Ok(hdrhistogram::serialization::interval_log::LogEntry::Interval(_))
                )
            })
            .count();
        assert!(n >= 4, "expected interval histograms, got {n}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
