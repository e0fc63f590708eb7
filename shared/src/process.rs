//! What every process of the bench does the same way: the contract's clock and
//! how a process is asked to stop.
//!
//! * [`now_ns`] is CLOCK_MONOTONIC in nanoseconds, the time base of every
//!   `stamp_ns` in [`crate::msg`]: all peers on one machine must read the same
//!   clock for state ages and lateness to mean anything.
//! * [`install_stop_signals`] turns SIGINT and SIGTERM into a flag that the
//!   loops poll with [`stop_signal`]; the handler does nothing else, and
//!   without `SA_RESTART` a sleeping loop wakes with `EINTR` and looks.

use std::sync::atomic::{AtomicI32, Ordering};

/// CLOCK_MONOTONIC in ns.
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (ts.tv_sec as u64) * 1_000_000_000 + ts.tv_nsec as u64
}

static STOP: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    STOP.store(sig, Ordering::Relaxed);
}

/// Installs handlers for SIGINT and SIGTERM that only record the signal.
pub fn install_stop_signals() {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe;
    // `sa` is fully initialised (zeroed, then set) before use.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
        libc::sigemptyset(&mut sa.sa_mask);
        sa.sa_flags = 0; // no SA_RESTART: sleeps return EINTR and the loop looks
        libc::sigaction(libc::SIGINT, &sa, std::ptr::null_mut());
        libc::sigaction(libc::SIGTERM, &sa, std::ptr::null_mut());
    }
}

/// The signal that asked this process to stop, if any.
pub fn stop_signal() -> Option<i32> {
    match STOP.load(Ordering::Relaxed) {
        0 => None,
        s => Some(s),
    }
}

/// What a plant or device loop was granted by [`realtime_settings`].
#[derive(Debug, Default)]
pub struct RealtimeGrant {
    /// What was refused, each with how to grant it (`degraded: …` lines).
    pub degraded: Vec<String>,
    /// The CPU-latency request, held until this is dropped (`None` when off
    /// or refused).
    pub cpu_latency: Option<crate::pm_qos::CpuLatencyRequest>,
}

/// SCHED_FIFO at `runtime.priority`, `mlockall` (when `runtime.lock_memory`)
/// and the CPU-latency request (`runtime.cpu_latency_us`) for the calling
/// thread of a plant or device loop on a clock. What was refused is listed,
/// each with how to grant it; the loop runs on without it ("degraded"). Keep
/// the returned grant alive for as long as the loop runs: dropping it ends
/// the CPU-latency request.
pub fn realtime_settings(rt: &crate::scenario::RuntimeSpec) -> RealtimeGrant {
    let mut degraded = Vec::new();
    // SAFETY: plain syscalls on the calling thread with a valid parameter struct.
    unsafe {
        let p = libc::sched_param {
            sched_priority: i32::from(rt.priority),
        };
        if libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) != 0 {
            degraded.push(format!(
                "no real-time priority: SCHED_FIFO {} refused: {} (run as root or grant CAP_SYS_NICE / an rtprio limit)",
                rt.priority,
                std::io::Error::last_os_error()
            ));
        }
        if rt.lock_memory && libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) != 0 {
            degraded.push(format!(
                "mlockall refused: {} (raise `ulimit -l` or grant CAP_IPC_LOCK)",
                std::io::Error::last_os_error()
            ));
        }
    }
    let cpu_latency = cpu_latency_request(rt.cpu_latency_for(false), &mut degraded);
    RealtimeGrant {
        degraded,
        cpu_latency,
    }
}

/// Makes the CPU-latency request `us` (none when `None`); a refusal is
/// pushed to `degraded` as a `cpu latency request refused: …` line.
pub fn cpu_latency_request(
    us: Option<u32>,
    degraded: &mut Vec<String>,
) -> Option<crate::pm_qos::CpuLatencyRequest> {
    let us = us?;
    match crate::pm_qos::CpuLatencyRequest::new(us) {
        Ok(r) => Some(r),
        Err(e) => {
            degraded.push(format!(
                "cpu latency request refused: {e}; idle CPUs may enter deep idle states and wake up later"
            ));
            None
        }
    }
}
