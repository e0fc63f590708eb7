//! Child processes of the bench: spawned in their own process group, watched
//! through `/proc`, and always killed and reaped, on every path (guard on drop).
//!
//! An unreaped child keeps its iceoryx2 node alive, so every [`Guard`] reaps its
//! child when dropped, after SIGTERM to the whole group (the child and anything
//! it started), then SIGKILL if it has not gone after a grace period.

use std::collections::BTreeMap;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};

mod cpus;
mod proc_fs;

use cpus::CHILD_CPUS;
pub use cpus::{child_cpus, keep_off, OffCpu};
pub use proc_fs::descendants;
use proc_fs::{read_kb, read_stat};

/// Makes SIGINT and SIGTERM set a flag instead of ending the bench at once, so
/// that every guard runs and no child outlives the bench.
pub fn catch_interrupts() {
    shared::signal::install_stop_signals();
}

/// Fails if the user asked the bench to stop.
pub fn check_interrupt() -> Result<()> {
    if shared::signal::stop_requested() {
        bail!("interrupted");
    }
    Ok(())
}

/// CPU time and memory of one process, read from `/proc`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ProcUsage {
    /// User + system CPU time (s), from `/proc/<pid>/stat` utime + stime.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub cpu_s: f64,
    /// Peak resident set (kB), `VmHWM`.
    pub vm_hwm_kb: u64,
    /// Resident shared memory (kB), `RssShmem`, largest seen.
    pub rss_shmem_kb: u64,
    /// Proportional share of shared memory (kB), `Pss_Shmem`, largest seen.
    pub pss_shmem_kb: u64,
}

/// A spawned child in its own process group, killed and reaped on drop.
pub struct Guard {
    name: String,
    child: Option<Child>,
    /// Processes seen below the child, by pid: (comm, start time, usage).
    seen: BTreeMap<u32, (String, u64, ProcUsage)>,
    /// When the child was started.
    spawned: Instant,
    /// When `smaps_rollup` was last read.
    smaps_read: Option<Instant>,
}

/// `smaps_rollup` (for `Pss_Shmem`) walks the page tables of the process it
/// reports on, a walk over every iceoryx2 segment the loop maps. Read every
/// 20 ms it raised the 10 kHz loop's lateness p99 from 11–19 µs to 24–36 µs;
/// read once a second from another CPU, 12–23 µs (docs/BENCHMARKS.md, "The
/// bench's own sampling", `tools/scripts/ab.py` with `proc_sampler.py`). So it is read
/// [`SMAPS_FIRST`] after the start (the loops have mapped their segments by
/// then) and every [`SMAPS_EVERY`] after that; `stat` and `status`, which
/// walk nothing, are read at every sample.
pub const SMAPS_EVERY: Duration = Duration::from_secs(1);

/// The first `smaps_rollup` read, this long after the child's start.
pub const SMAPS_FIRST: Duration = Duration::from_millis(250);

impl Guard {
    /// Spawns `cmd` (stdout and stderr to `log` if given) in a new process
    /// group, on the CPUs of [`keep_off`] when the bench has moved itself.
    pub fn spawn(name: &str, cmd: &mut Command, log: Option<&Path>) -> Result<Self> {
        cmd.process_group(0).stdin(Stdio::null());
        if let Some(cpus) = CHILD_CPUS.get() {
            let set = shared::affinity::cpu_set(cpus);
            // SAFETY: affinity::apply is async-signal-safe (one system
            // call), as a pre_exec between fork and exec must be.
            unsafe {
                cmd.pre_exec(move || shared::affinity::apply(&set));
            }
        }
        if let Some(log) = log {
            let f = std::fs::File::create(log)
                .with_context(|| format!("cannot create {}", log.display()))?;
            let f2 = f.try_clone()?;
            cmd.stdout(f).stderr(f2);
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("cannot start {name} ({:?})", cmd.get_program()))?;
        Ok(Self {
            name: name.to_string(),
            child: Some(child),
            seen: BTreeMap::new(),
            spawned: Instant::now(),
            smaps_read: None,
        })
    }

    /// The child's pid.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// The name given at spawn.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Reads CPU time and memory of the child and everything below it.
    pub fn sample(&mut self) {
        if self.child.is_none() {
            return;
        }
        let smaps = self.smaps_due(Instant::now());
        if smaps {
            self.smaps_read = Some(Instant::now());
        }
        for pid in descendants(self.pid()) {
            let Some((comm, cpu, start)) = read_stat(pid) else {
                continue;
            };
            let e = self
                .seen
                .entry(pid)
                .or_insert_with(|| (comm.clone(), start, ProcUsage::default()));
            if e.1 != start {
                *e = (comm, start, ProcUsage::default());
            } else {
                // A child is sampled as its parent's name between fork and exec.
                e.0 = comm;
            }
            let u = &mut e.2;
            u.cpu_s = u.cpu_s.max(cpu);
            let status = format!("/proc/{pid}/status");
            if let Some(v) = read_kb(&status, "VmHWM:") {
                u.vm_hwm_kb = u.vm_hwm_kb.max(v);
            }
            if let Some(v) = read_kb(&status, "RssShmem:") {
                u.rss_shmem_kb = u.rss_shmem_kb.max(v);
            }
            if !smaps {
                continue;
            }
            if let Some(v) = read_kb(&format!("/proc/{pid}/smaps_rollup"), "Pss_Shmem:") {
                u.pss_shmem_kb = u.pss_shmem_kb.max(v);
            }
        }
    }

    /// Is a `smaps_rollup` read due at `now` ([`SMAPS_FIRST`], [`SMAPS_EVERY`])?
    fn smaps_due(&self, now: Instant) -> bool {
        match self.smaps_read {
            None => now.duration_since(self.spawned) >= SMAPS_FIRST,
            Some(last) => now.duration_since(last) >= SMAPS_EVERY,
        }
    }

    /// Usage of every process seen under the child, by command name (`comm`,
    /// at most 15 characters). The child itself is included.
    pub fn usage(&self) -> BTreeMap<String, ProcUsage> {
        let mut out = BTreeMap::new();
        for (comm, _, u) in self.seen.values() {
            out.insert(comm.clone(), *u);
        }
        out
    }

    /// Command names of the processes running under the child now (the
    /// child included); empty once it is reaped.
    pub fn running(&self) -> std::collections::BTreeSet<String> {
        if self.child.is_none() {
            return std::collections::BTreeSet::new();
        }
        descendants(self.pid())
            .into_iter()
            .filter_map(|pid| read_stat(pid).map(|s| s.0))
            .collect()
    }

    /// Has the child exited (or been reaped)?
    pub fn has_exited(&self) -> bool {
        self.child.is_none() || self.exited()
    }

    /// Has the child exited? Does not reap it, so that `/proc/<pid>/stat`
    /// still gives its final CPU time.
    fn exited(&self) -> bool {
        let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
        // SAFETY: waitid with WNOWAIT only inspects the child's state.
        let r = unsafe {
            libc::waitid(
                libc::P_PID,
                self.pid() as libc::id_t,
                &mut info,
                libc::WEXITED | libc::WNOHANG | libc::WNOWAIT,
            )
        };
        // SAFETY: si_pid is set by waitid when a child changed state.
        r == 0 && unsafe { info.si_pid() } != 0
    }

    /// Waits for the child to exit within `timeout`, sampling `/proc` every
    /// `every` and calling `tick` (for progress) between samples. Kills it and
    /// fails if it does not finish in time or the bench is interrupted.
    pub fn wait(
        &mut self,
        timeout: Duration,
        every: Duration,
        mut tick: impl FnMut(),
    ) -> Result<ExitStatus> {
        let start = Instant::now();
        loop {
            self.sample();
            if self.exited() {
                self.sample();
                break;
            }
            tick();
            if let Err(e) = check_interrupt() {
                self.kill();
                return Err(e);
            }
            if start.elapsed() > timeout {
                self.kill();
                bail!(
                    "{} did not finish within {:.0} s; killed",
                    self.name,
                    timeout.as_secs_f64()
                );
            }
            std::thread::sleep(every);
        }
        let child = self.child.as_mut().context("child already reaped")?;
        let status = child
            .wait()
            .with_context(|| format!("cannot reap {}", self.name))?;
        self.child = None;
        self.kill_strays();
        Ok(status)
    }

    /// Waits and fails unless the child exited with status 0.
    pub fn wait_ok(&mut self, timeout: Duration, tick: impl FnMut()) -> Result<()> {
        let status = self.wait(timeout, Duration::from_millis(20), tick)?;
        if !status.success() {
            bail!("{} failed: {status}", self.name);
        }
        Ok(())
    }

    /// SIGTERM to the group, a grace period, SIGKILL, then reap.
    pub fn kill(&mut self) {
        if let Some(mut child) = self.child.take() {
            let pgid = child.id() as libc::pid_t;
            // SAFETY: signalling our own child's process group.
            unsafe { libc::killpg(pgid, libc::SIGTERM) };
            let deadline = Instant::now() + Duration::from_secs(3);
            while Instant::now() < deadline {
                if matches!(child.try_wait(), Ok(Some(_))) {
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            // SAFETY: as above; harmless if the group is gone.
            unsafe { libc::killpg(pgid, libc::SIGKILL) };
            let _ = child.kill();
            let _ = child.wait();
        }
        self.kill_strays();
    }

    /// SIGKILL to any process seen below the child that still runs (same pid
    /// and same start time, so a reused pid is never hit).
    fn kill_strays(&mut self) {
        let own = self.child.as_ref().map(Child::id);
        for (pid, (_, start, _)) in &self.seen {
            if Some(*pid) == own {
                continue;
            }
            if let Some((_, _, now_start)) = read_stat(*pid) {
                if now_start == *start {
                    // SAFETY: a process this bench started (indirectly).
                    unsafe { libc::kill(*pid as libc::pid_t, libc::SIGKILL) };
                }
            }
        }
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        self.kill();
    }
}

/// A prefix unique to this bench run and stage: `fnnpid-bench-<pid>-<n>-<tag>`.
pub fn unique_prefix(tag: &str) -> String {
    use std::sync::atomic::AtomicU32;
    static N: AtomicU32 = AtomicU32::new(0);
    let n = N.fetch_add(1, Ordering::SeqCst);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!(
        "fbench-{}-{n}-{:x}-{tag}",
        std::process::id(),
        nanos & 0xffff
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guard_kills_and_reaps_on_drop() {
        let mut cmd = Command::new("sleep");
        cmd.arg("30");
        let g = Guard::spawn("sleep", &mut cmd, None).unwrap();
        let pid = g.pid();
        assert!(Path::new(&format!("/proc/{pid}")).exists());
        drop(g);
        // Reaped: no zombie left under that pid.
        assert!(read_stat(pid).is_none());
    }

    #[test]
    fn wait_reports_cpu_of_a_finished_child() {
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "i=0; while [ $i -lt 20000 ]; do i=$((i+1)); done"]);
        let mut g = Guard::spawn("sh", &mut cmd, None).unwrap();
        g.wait_ok(Duration::from_secs(30), || {}).unwrap();
        let u = g.usage();
        assert!(u.contains_key("sh"));
        assert!(u["sh"].vm_hwm_kb > 0);
    }

    #[test]
    fn smaps_is_read_after_the_start_and_then_once_a_second() {
        let mut cmd = Command::new("sleep");
        cmd.arg("30");
        let mut g = Guard::spawn("sleep", &mut cmd, None).unwrap();
        let t0 = g.spawned;
        assert!(!g.smaps_due(t0));
        assert!(g.smaps_due(t0 + SMAPS_FIRST));
        g.smaps_read = Some(t0 + SMAPS_FIRST);
        assert!(!g.smaps_due(t0 + SMAPS_FIRST + SMAPS_EVERY / 2));
        assert!(g.smaps_due(t0 + SMAPS_FIRST + SMAPS_EVERY));
        // A sample before the first read is due reads the rest, not smaps
        // (a start an hour ahead: never due, however slow this machine is).
        g.smaps_read = None;
        g.spawned = Instant::now() + Duration::from_secs(3600);
        g.sample();
        assert!(g.smaps_read.is_none());
        assert!(g.usage()["sleep"].vm_hwm_kb > 0);
        g.spawned = Instant::now() - SMAPS_FIRST;
        g.sample();
        assert!(g.smaps_read.is_some());
    }

    #[test]
    fn running_lists_the_child_and_ends_with_it() {
        let mut cmd = Command::new("sleep");
        cmd.arg("30");
        let mut g = Guard::spawn("sleep", &mut cmd, None).unwrap();
        assert!(g.running().contains("sleep"));
        assert!(!g.has_exited());
        g.kill();
        assert!(g.running().is_empty());
        assert!(g.has_exited());
    }

    #[test]
    fn prefixes_are_unique_and_valid() {
        let a = unique_prefix("x");
        let b = unique_prefix("x");
        assert_ne!(a, b);
        assert!(shared::services::validate_prefix(&a).is_ok());
    }
}
