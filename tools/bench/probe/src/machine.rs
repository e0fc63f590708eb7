//! The machine a bench ran on, and what real-time settings it grants.

use serde::{Deserialize, Serialize};

/// What the figures depend on, beyond the code.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Machine {
    /// CPU model name from `/proc/cpuinfo`.
    pub cpu_model: String,
    /// Online CPUs.
    pub cores: usize,
    /// Kernel release (`uname -r`).
    pub kernel: String,
    /// Kernel version string (`uname -v`), which names the preemption model.
    pub kernel_version: String,
    /// The kernel is PREEMPT_RT (`/sys/kernel/realtime` or `PREEMPT_RT` in `uname -v`).
    pub preempt_rt: bool,
    /// Preemption model as the kernel reports it (`PREEMPT_DYNAMIC`, `PREEMPT_RT`, …).
    pub preemption: String,
    /// Clock source of CLOCK_MONOTONIC.
    pub clocksource: String,
    /// Running under a hypervisor (`hypervisor` CPU flag).
    pub virtualized: bool,
    /// CPUs isolated from the scheduler (`isolcpus=`/`nohz_full=` on the kernel command line).
    pub isolated_cpus: String,
    /// `sched_rt_runtime_us`: real-time throttling (-1: none).
    pub sched_rt_runtime_us: i64,
}

fn read(path: &str) -> String {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .trim()
        .to_string()
}

impl Machine {
    /// Reads the machine from `/proc` and `/sys`.
    pub fn detect() -> Self {
        let cpuinfo = read("/proc/cpuinfo");
        let field = |k: &str| {
            cpuinfo
                .lines()
                .find(|l| l.starts_with(k))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
                .unwrap_or_default()
        };
        let kernel_version = read("/proc/sys/kernel/version");
        let preempt_rt =
            read("/sys/kernel/realtime") == "1" || kernel_version.contains("PREEMPT_RT");
        let preemption = ["PREEMPT_RT", "PREEMPT_DYNAMIC", "PREEMPT"]
            .iter()
            .find(|p| kernel_version.contains(*p))
            .map_or("none (voluntary or server)", |p| p)
            .to_string();
        let cmdline = read("/proc/cmdline");
        let isolated: Vec<&str> = cmdline
            .split_whitespace()
            .filter(|w| w.starts_with("isolcpus=") || w.starts_with("nohz_full="))
            .collect();
        Self {
            cpu_model: field("model name"),
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            kernel: read("/proc/sys/kernel/osrelease"),
            kernel_version,
            preempt_rt,
            preemption,
            clocksource: read("/sys/devices/system/clocksource/clocksource0/current_clocksource"),
            virtualized: field("flags").split_whitespace().any(|f| f == "hypervisor"),
            isolated_cpus: if isolated.is_empty() {
                "none".into()
            } else {
                isolated.join(" ")
            },
            sched_rt_runtime_us: read("/proc/sys/kernel/sched_rt_runtime_us")
                .parse()
                .unwrap_or(0),
        }
    }
}

/// Whether this process may use the real-time settings the bench asks for.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RtProbe {
    /// Effective user id is 0.
    pub root: bool,
    /// `RLIMIT_RTPRIO` soft limit (the highest SCHED_FIFO priority allowed
    /// without CAP_SYS_NICE); `u64::MAX` is unlimited.
    pub rlimit_rtprio: u64,
    /// `RLIMIT_MEMLOCK` soft limit (bytes; `u64::MAX` is unlimited).
    pub rlimit_memlock: u64,
    /// A thread could switch to SCHED_FIFO at the bench priority.
    pub sched_fifo: bool,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` succeeded (then undone).
    pub mlockall: bool,
}

fn rlimit(res: libc::__rlimit_resource_t) -> u64 {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes into the struct we pass.
    if unsafe { libc::getrlimit(res, &mut r) } == 0 {
        r.rlim_cur
    } else {
        0
    }
}

impl RtProbe {
    /// Probes on a short-lived thread, so the caller's own scheduling is untouched.
    pub fn probe(priority: u8) -> Self {
        let sched_fifo = std::thread::spawn(move || {
            let p = libc::sched_param {
                sched_priority: i32::from(priority),
            };
            // SAFETY: sets the policy of this short-lived thread only.
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &p) == 0 }
        })
        .join()
        .unwrap_or(false);
        // SAFETY: mlockall/munlockall take flags only.
        let mlockall = unsafe {
            let ok = libc::mlockall(libc::MCL_CURRENT) == 0;
            if ok {
                libc::munlockall();
            }
            ok
        };
        Self {
            // SAFETY: geteuid has no preconditions.
            root: unsafe { libc::geteuid() } == 0,
            rlimit_rtprio: rlimit(libc::RLIMIT_RTPRIO),
            rlimit_memlock: rlimit(libc::RLIMIT_MEMLOCK),
            sched_fifo,
            mlockall,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detect_finds_cores_and_kernel() {
        let m = Machine::detect();
        assert!(m.cores >= 1);
        assert!(!m.kernel.is_empty());
    }
}
