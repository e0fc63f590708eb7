//! cyclictest (Debian's `rt-tests`): the floor under the controller's wake-up.
//!
//! Run as `cyclictest -m -p PRIO -i INTERVAL -a CPU -h BUCKETS -l LOOPS -q`,
//! which writes 0 to `/dev/cpu_dma_latency` and holds it for the whole run
//! (the CPUs then stay out of deep idle states), or with `--laptop` added,
//! which makes no such request. Its histogram (one line per microsecond: `bucket count`) is read by
//! [`runfolder::hist`], the same reader as the loop's `lateness.hist`, into
//! an HdrHistogram so both sides of every comparison share one percentile code.
//! Installed with `apt-get install -y rt-tests` when missing.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use hdrhistogram::Histogram;
use runfolder::hist::{Column, CyclicHist};

use super::procs::Guard;
use super::stats;

/// Histogram buckets asked of cyclictest (µs); later wake-ups are overflows.
pub const BUCKETS_US: u64 = 20_000;

/// `apt-get ARGS`, its output appended to `log`.
fn apt_get(args: &[&str], log: &Path) -> std::io::Result<std::process::ExitStatus> {
    let f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)?;
    let f2 = f.try_clone()?;
    Command::new("apt-get")
        .args(args)
        .env("DEBIAN_FRONTEND", "noninteractive")
        .stdin(std::process::Stdio::null())
        .stdout(f)
        .stderr(f2)
        .status()
}

/// Finds `cyclictest` on the PATH, installing `rt-tests` if it is missing
/// (apt-get's output goes to `log`).
pub fn ensure_installed(log: &Path) -> Result<PathBuf> {
    if let Some(p) = find_on_path("cyclictest") {
        return Ok(p);
    }
    shared::errln!(
        "bench: cyclictest not found; installing rt-tests (apt-get install -y rt-tests, log in {})",
        log.display()
    );
    let status = apt_get(&["install", "-y", "-q", "rt-tests"], log);
    let ok = matches!(&status, Ok(s) if s.success());
    if !ok {
        // The package lists may be missing on a fresh machine.
        let _ = apt_get(&["update", "-q"], log);
        let again = apt_get(&["install", "-y", "-q", "rt-tests"], log);
        if !matches!(&again, Ok(s) if s.success()) {
            bail!(
                "cyclictest is missing and `apt-get install -y rt-tests` failed ({}; see {}); \
                 install rt-tests (Debian/Ubuntu) or put cyclictest on the PATH, then rerun",
                match again {
                    Ok(s) => s.to_string(),
                    Err(e) => e.to_string(),
                },
                log.display()
            );
        }
    }
    find_on_path("cyclictest").context("rt-tests installed but cyclictest is not on the PATH")
}

fn find_on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .chain([PathBuf::from("/usr/sbin"), PathBuf::from("/usr/bin")])
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// What one cyclictest run gave (or several, merged with [`Outcome::merge`]).
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Wake-up latencies (ns, 1 µs resolution; overflows recorded at the bucket limit).
    pub hist: Histogram<u64>,
    /// Largest latency cyclictest reported (ns).
    pub max_ns: u64,
    /// Wake-ups later than the histogram's range.
    pub overflows: u64,
    /// Wake-ups later than one interval.
    pub late_by_period: u64,
    /// Release slots those late wake-ups covered: a wake-up `L` late spans
    /// `⌊L / interval⌋` slots, as a loop that stalls that long misses that
    /// many releases (the loop counts every slot it skips as a miss).
    pub late_slots: u64,
    /// The command line run.
    pub command: String,
    /// The histogram as cyclictest printed it (runs merged: summed), for
    /// the bench's `cyclictest.hist`.
    pub column: Column,
}

/// Runs cyclictest for `loops` wake-ups at `interval_us`, one thread at
/// SCHED_FIFO `priority`, pinned to `cpu`, memory locked; holding the CPU
/// latency request (its default) unless `laptop`.
pub fn run(
    exe: &Path,
    interval_us: u64,
    loops: u64,
    priority: u8,
    cpu: usize,
    laptop: bool,
    log: &Path,
) -> Result<Outcome> {
    let mut args: Vec<String> = vec![
        "-m".into(),
        "-p".into(),
        priority.to_string(),
        "-i".into(),
        interval_us.to_string(),
        "-a".into(),
        cpu.to_string(),
        "-h".into(),
        BUCKETS_US.to_string(),
        "-l".into(),
        loops.to_string(),
        "-q".into(),
    ];
    if laptop {
        args.push("--laptop".into());
    }
    let command = format!("{} {}", exe.display(), args.join(" "));
    let mut cmd = Command::new(exe);
    cmd.args(&args);
    let mut g = Guard::spawn("cyclictest", &mut cmd, Some(log))?;
    let budget =
        Duration::from_micros(interval_us.saturating_mul(loops)) * 3 + Duration::from_secs(10);
    g.wait_ok(budget, || {})
        .with_context(|| format!("`{command}` failed; see {}", log.display()))?;
    let text =
        std::fs::read_to_string(log).with_context(|| format!("cannot read {}", log.display()))?;
    let mut o = parse(&text, interval_us)
        .with_context(|| format!("cannot read cyclictest's histogram in {}", log.display()))?;
    o.command = command;
    Ok(o)
}

impl Outcome {
    /// Adds `o` to the runs merged so far in `into` (none yet: `o` is the first).
    pub fn merge_into(into: &mut Option<Outcome>, o: Outcome) {
        match into {
            Some(a) => a.merge(&o),
            None => *into = Some(o),
        }
    }

    /// Adds another run's wake-ups (an interleaved repetition of the same run).
    pub fn merge(&mut self, other: &Outcome) {
        let _ = self.hist.add(&other.hist);
        self.max_ns = self.max_ns.max(other.max_ns);
        self.overflows += other.overflows;
        self.late_by_period += other.late_by_period;
        self.late_slots += other.late_slots;
        self.column.merge(&other.column);
        if self.command.is_empty() {
            self.command.clone_from(&other.command);
        }
    }

    /// Share of release slots that a wake-up later than one interval
    /// covered, over the slots cyclictest's run spanned (NaN without
    /// wake-ups): like with like against the loop's miss ratio, which counts
    /// every release a stall skipped, where cyclictest records one late
    /// wake-up for the whole stall.
    pub fn late_share(&self) -> f64 {
        if self.hist.is_empty() {
            f64::NAN
        } else {
            let slots = self.hist.len() + self.late_slots - self.late_by_period;
            self.late_slots as f64 / slots as f64
        }
    }

    /// Percentiles, with the max cyclictest reported (the histogram holds
    /// overflows at that value).
    pub fn percentiles(&self) -> stats::Percentiles {
        let mut p = stats::Percentiles::of(&self.hist);
        p.max = self.max_ns as f64;
        p
    }
}

/// Parses the `-h` output of cyclictest (one thread) with the one reader of
/// that format, [`runfolder::hist::CyclicHist`] (the loop's `lateness.hist`
/// is read by it too).
pub fn parse(text: &str, interval_us: u64) -> Result<Outcome> {
    let h = CyclicHist::parse(text)?;
    let Some(column) = h.columns.into_iter().next() else {
        bail!("no histogram column");
    };
    Ok(Outcome::of_column(column, interval_us))
}

impl Outcome {
    /// The wake-ups of one histogram column at `interval_us`: overflows are
    /// later than the histogram, counted at the reported max.
    pub fn of_column(column: Column, interval_us: u64) -> Outcome {
        let mut hist = stats::new_histogram();
        column.record_into(&mut hist, stats::MAX_NS);
        let iv = interval_us.max(1);
        let (mut late, mut late_slots) = (0, 0);
        for (b, &c) in column.counts.iter().enumerate() {
            let b = b as u64;
            if c > 0 && b > interval_us {
                late += c;
                late_slots += c * (b / iv);
            }
        }
        late += column.overflows;
        late_slots += column.overflows * (column.max_us / iv).max(1);
        Outcome {
            hist,
            max_ns: column.max_us * 1000,
            overflows: column.overflows,
            late_by_period: late,
            late_slots,
            command: String::new(),
            column,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "# /dev/cpu_dma_latency set to 0us\n\
        # Histogram\n\
        000000 000000\n\
        000001 000005\n\
        000002 000090\n\
        000003 000004\n\
        001500 000001\n\
        # Total: 000000100\n\
        # Min Latencies: 00001\n\
        # Avg Latencies: 00002\n\
        # Max Latencies: 01500\n\
        # Histogram Overflows: 00000\n\
        # Histogram Overflow at cycle number:\n\
        # Thread 0:\n";

    #[test]
    fn parses_buckets_max_and_late_wakeups() {
        let o = parse(SAMPLE, 1000).unwrap();
        assert_eq!(o.hist.len(), 100);
        assert_eq!(o.max_ns, 1_500_000);
        assert_eq!(o.late_by_period, 1);
        assert_eq!(o.late_slots, 1);
        assert_eq!(o.hist.value_at_quantile(0.5), 2000);
    }

    #[test]
    fn overflows_count_as_late_and_at_max() {
        let text = SAMPLE
            .replace("Overflows: 00000", "Overflows: 00002")
            .replace("01500", "30000");
        let o = parse(&text, 1000).unwrap();
        assert_eq!(o.overflows, 2);
        assert_eq!(o.hist.len(), 102);
        assert_eq!(o.late_by_period, 3);
        // The late bucket became 30 ms too: three wake-ups of 30 slots each.
        assert_eq!(o.late_slots, 90);
        assert!((o.late_share() - 90.0 / (102.0 + 90.0 - 3.0)).abs() < 1e-12);
    }

    #[test]
    fn merged_runs_add_wakeups_and_keep_the_worst() {
        let mut a = parse(SAMPLE, 1000).unwrap();
        a.command = "ct".into();
        let b = parse(&SAMPLE.replace("01500", "02500"), 1000).unwrap();
        a.merge(&b);
        assert_eq!(a.hist.len(), 200);
        assert_eq!(a.late_by_period, 2);
        // 1.5 ms covers one 1 ms slot, 2.5 ms two.
        assert_eq!(a.late_slots, 3);
        assert_eq!(a.max_ns, 2_500_000);
        assert_eq!(a.command, "ct");
        assert!((a.late_share() - 3.0 / 201.0).abs() < 1e-12);
        assert_eq!(a.percentiles().max, 2_500_000.0);
    }

    #[test]
    fn refuses_output_without_histogram() {
        assert!(parse("# Max Latencies: 00010\n", 1000).is_err());
    }
}
