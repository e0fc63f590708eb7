//! What the machine did while the loop ran: a thread of the launcher (never
//! the controller's loop) reads `/proc` every [`Sampler::interval`] into a
//! buffer sized before it starts ([`Sample`]: steal, interrupt and softirq
//! time of the CPU the controller last ran on, the machine's interrupt and
//! context-switch counts, the controller's own switches and run-queue wait),
//! stamped on the contract's clock so that [`super::misses`] can join them
//! with `misses.csv` by time.
//!
//! Each sample reads four small files through handles opened once; on a
//! 2-vCPU VM that is some tens of µs of the launcher's CPU per sample.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// Jiffies (USER_HZ) to ns: `/proc/stat` counts in 1/100 s.
pub const JIFFY_NS: u64 = 10_000_000;

/// Samples kept at most (≈ 20 MB is never reached: 80 B each).
pub const MAX_SAMPLES: usize = 250_000;

/// One reading of `/proc` (counters are totals since boot).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Sample {
    /// When it was taken (ns, CLOCK_MONOTONIC, the contract's clock).
    pub t_ns: u64,
    /// The CPU the controller last ran on (`/proc/<pid>/stat` field 39).
    pub cpu: u32,
    /// Steal time of that CPU (jiffies).
    pub steal: u64,
    /// Interrupt time of that CPU (jiffies).
    pub irq: u64,
    /// Softirq time of that CPU (jiffies).
    pub softirq: u64,
    /// Interrupts of the machine (`/proc/stat` `intr`).
    pub intr: u64,
    /// Context switches of the machine (`/proc/stat` `ctxt`).
    pub ctxt: u64,
    /// The controller's voluntary context switches.
    pub vcsw: u64,
    /// The controller's nonvoluntary context switches.
    pub nvcsw: u64,
    /// The controller's time waiting on a run queue (ns, `/proc/<pid>/schedstat`).
    pub run_delay_ns: u64,
}

/// The sampler thread.
pub struct Sampler {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<Vec<Sample>>>,
    /// Time between samples.
    pub interval: Duration,
}

/// The interval for a loop of `seconds`: 1 ms, longer when the run would
/// fill [`MAX_SAMPLES`].
pub fn interval_for(seconds: f64) -> Duration {
    let per = (seconds.max(0.0) * 1.2 + 10.0) / MAX_SAMPLES as f64;
    Duration::from_secs_f64(per.max(1e-3))
}

impl Sampler {
    /// Starts sampling controller `pid` every `interval`; `None` when its
    /// `/proc` files cannot be opened (it already ended, or no `/proc`).
    pub fn start(pid: i32, interval: Duration, capacity: usize) -> Option<Self> {
        let mut files = Files::open(pid)?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = std::thread::Builder::new()
            .name("proc-sampler".into())
            .spawn(move || {
                let mut out = Vec::with_capacity(capacity.min(MAX_SAMPLES));
                let mut buf = vec![0u8; 64 * 1024];
                while !flag.load(Ordering::Relaxed) && out.len() < out.capacity() {
                    match files.read(&mut buf) {
                        Some(s) => out.push(s),
                        None => break,
                    }
                    std::thread::sleep(interval);
                }
                out
            })
            .ok()?;
        Some(Self {
            stop,
            handle: Some(handle),
            interval,
        })
    }

    /// Stops the thread and hands back its samples.
    pub fn finish(mut self) -> Vec<Sample> {
        self.stop.store(true, Ordering::Relaxed);
        self.handle
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default()
    }
}

impl Drop for Sampler {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// The files read per sample, opened once.
struct Files {
    stat: File,
    pid_stat: File,
    status: File,
    schedstat: File,
}

impl Files {
    fn open(pid: i32) -> Option<Self> {
        let f = |p: String| File::open(p).ok();
        Some(Self {
            stat: f("/proc/stat".into())?,
            pid_stat: f(format!("/proc/{pid}/stat"))?,
            status: f(format!("/proc/{pid}/status"))?,
            schedstat: f(format!("/proc/{pid}/schedstat"))?,
        })
    }

    /// One sample; `None` once the controller is gone.
    fn read(&mut self, buf: &mut [u8]) -> Option<Sample> {
        let t_ns = shared::clock::now_ns();
        let pid_stat = reread(&mut self.pid_stat, buf)?;
        let cpu = last_cpu(pid_stat)?;
        let mut s = Sample {
            t_ns,
            cpu,
            ..Sample::default()
        };
        (s.vcsw, s.nvcsw) = switches(reread(&mut self.status, buf)?);
        s.run_delay_ns = run_delay(reread(&mut self.schedstat, buf)?);
        stat_into(reread(&mut self.stat, buf)?, &mut s);
        Some(s)
    }
}

/// Reads the whole of `f` from its start into `buf` (a `/proc` file is
/// regenerated at offset 0).
fn reread<'a>(f: &mut File, buf: &'a mut [u8]) -> Option<&'a str> {
    f.seek(SeekFrom::Start(0)).ok()?;
    let mut n = 0;
    while n < buf.len() {
        match f.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(_) => return None,
        }
    }
    (n > 0).then_some(())?;
    std::str::from_utf8(&buf[..n]).ok()
}

/// Field 39 (`processor`) of `/proc/<pid>/stat`.
pub fn last_cpu(stat: &str) -> Option<u32> {
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(36)?.parse().ok()
}

/// `voluntary_ctxt_switches` and `nonvoluntary_ctxt_switches` of `/proc/<pid>/status`.
pub fn switches(status: &str) -> (u64, u64) {
    let get = |key: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or(0)
    };
    (
        get("voluntary_ctxt_switches:"),
        get("nonvoluntary_ctxt_switches:"),
    )
}

/// The run-queue wait (second field) of `/proc/<pid>/schedstat`.
pub fn run_delay(schedstat: &str) -> u64 {
    schedstat
        .split_whitespace()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// Fills the `/proc/stat` fields of `s` for its CPU.
pub fn stat_into(stat: &str, s: &mut Sample) {
    let first = |l: &str| -> u64 {
        l.split_whitespace()
            .nth(1)
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    };
    let cpu = format!("cpu{} ", s.cpu);
    for l in stat.lines() {
        if l.starts_with(&cpu) {
            // cpuN user nice system idle iowait irq softirq steal ...
            let f: Vec<u64> = l
                .split_whitespace()
                .skip(1)
                .map(|v| v.parse().unwrap_or(0))
                .collect();
            s.irq = f.get(5).copied().unwrap_or(0);
            s.softirq = f.get(6).copied().unwrap_or(0);
            s.steal = f.get(7).copied().unwrap_or(0);
        } else if l.starts_with("intr ") {
            s.intr = first(l);
        } else if l.starts_with("ctxt ") {
            s.ctxt = first(l);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proc_files_parse() {
        let stat =
            "cpu  1 2 3 4 5 6 7 8 0 0\ncpu0 10 0 5 100 0 3 4 9 0 0\ncpu1 1 0 1 1 0 30 40 90 0 0\n\
                    intr 12345 0 1 2\nctxt 777\nbtime 1\n";
        let mut s = Sample {
            cpu: 1,
            ..Sample::default()
        };
        stat_into(stat, &mut s);
        assert_eq!(
            (s.irq, s.softirq, s.steal, s.intr, s.ctxt),
            (30, 40, 90, 12345, 777)
        );
        let pid_stat = format!("42 (a (b) c) S {}1 0", "0 ".repeat(35));
        assert_eq!(last_cpu(&pid_stat), Some(1));
        assert_eq!(
            switches("Name:\tx\nvoluntary_ctxt_switches:\t5\nnonvoluntary_ctxt_switches:\t2\n"),
            (5, 2)
        );
        assert_eq!(run_delay("100 250 3\n"), 250);
    }

    #[test]
    fn this_process_can_be_sampled() {
        let Some(s) = Sampler::start(std::process::id() as i32, Duration::from_millis(1), 50)
        else {
            return; // no /proc here
        };
        std::thread::sleep(Duration::from_millis(20));
        let samples = s.finish();
        assert!(!samples.is_empty() && samples.len() <= 50);
        assert!(samples.windows(2).all(|w| w[0].t_ns < w[1].t_ns));
        assert!(samples.iter().all(|x| x.ctxt > 0));
    }

    #[test]
    fn long_runs_sample_less_often() {
        assert_eq!(interval_for(10.0), Duration::from_millis(1));
        assert!(interval_for(3600.0) > Duration::from_millis(10));
    }
}
