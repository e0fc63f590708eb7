//! Real-time settings of the control thread: SCHED_FIFO at a priority
//! ([`shared::process::sched_fifo`]), CPU affinity, `mlockall`, a pre-faulted stack and
//! the CPU-latency request ([`shared::pm_qos`]).
//!
//! Every setting is asked for, and what the kernel granted is read back. A
//! refusal never stops the run: it is listed as `degraded: <what>` on stderr and
//! in `timing.json`, and the loop runs on with what it has.

use serde::Serialize;
use shared::scenario::RuntimeSpec;
use shared::Mode;
use thread_priority::unix::{
    thread_native_id, thread_schedule_policy, thread_schedule_policy_param,
    RealtimeThreadSchedulePolicy, ThreadSchedulePolicy,
};

/// Stack pre-faulted before the loop (bytes).
pub const PREFAULT_STACK_BYTES: usize = 256 * 1024;

pub use runfolder::{RtAsked, RtGranted};

/// Asked vs granted, and what was refused.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RtReport {
    /// What was asked.
    pub asked: RtAsked,
    /// What is in effect.
    pub granted: RtGranted,
    /// One line per refused setting.
    pub degraded: Vec<String>,
}

/// Applies the scenario's real-time settings (`runtime.priority`, `cpu`,
/// `lock_memory`, `cpu_latency_us`) for a loop in `mode` to the calling
/// thread. SCHED_FIFO only on a clock: in lockstep a busy-polling SCHED_FIFO
/// thread would starve its peers on a small machine. The CPU-latency request
/// is returned as a guard: hold it for as long as the loop runs.
pub fn apply(
    rt: &RuntimeSpec,
    mode: Mode,
) -> (RtReport, Option<shared::pm_qos::CpuLatencyRequest>) {
    let lockstep = mode == Mode::Lockstep;
    let (priority, cpu, lock_memory) = (rt.priority, rt.cpu, rt.lock_memory);
    let fifo = !lockstep;
    let cpu_latency_us = rt.cpu_latency_for(lockstep);
    let asked = RtAsked {
        policy: if fifo { "SCHED_FIFO" } else { "SCHED_OTHER" }.to_string(),
        priority: if fifo { priority } else { 0 },
        cpu,
        mlockall: lock_memory,
        prefault_stack_bytes: if lock_memory { PREFAULT_STACK_BYTES } else { 0 },
        cpu_latency_us,
    };
    let mut degraded = Vec::new();
    let latency = shared::process::cpu_latency_request(cpu_latency_us, &mut degraded);

    if let Some(c) = cpu {
        if let Err(e) = shared::affinity::pin_to(&[c]) {
            degraded.push(format!("CPU affinity to CPU {c} refused: {e}"));
        }
    }
    if fifo {
        shared::process::sched_fifo(priority, &mut degraded);
    }
    let mut locked = false;
    let mut prefaulted = 0;
    if lock_memory {
        // In lockstep a page is locked when first touched: populating the
        // data segments up front would cost start-up in proportion to the
        // logger buffer, for no gain in simulated time.
        locked = shared::process::lock_memory(lockstep, &mut degraded);
        prefault_stack();
        prefaulted = PREFAULT_STACK_BYTES;
    }

    let (policy, prio) = current_policy();
    let granted = RtGranted {
        policy,
        priority: prio,
        cpus: shared::affinity::usable_cpus(),
        mlockall: locked,
        prefault_stack_bytes: prefaulted,
        cpu_latency_us: latency.as_ref().and_then(|r| r.effective_us()),
    };
    (
        RtReport {
            asked,
            granted,
            degraded,
        },
        latency,
    )
}

fn current_policy() -> (String, i32) {
    let policy = match thread_schedule_policy() {
        Ok(ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo)) => "SCHED_FIFO",
        Ok(ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::RoundRobin)) => "SCHED_RR",
        Ok(ThreadSchedulePolicy::Realtime(_)) => "realtime",
        Ok(ThreadSchedulePolicy::Normal(_)) => "SCHED_OTHER",
        Err(_) => "unknown",
    };
    let prio = thread_schedule_policy_param(thread_native_id())
        .map(|(_, p)| p.sched_priority)
        .unwrap_or(0);
    (policy.to_string(), prio)
}

/// Touches [`PREFAULT_STACK_BYTES`] of stack so the loop takes no page fault on it.
#[inline(never)]
fn prefault_stack() {
    let mut buf = [0u8; PREFAULT_STACK_BYTES];
    for i in (0..buf.len()).step_by(4096) {
        // volatile: the writes must happen
        // SAFETY: `i` is within `buf`.
        unsafe { std::ptr::write_volatile(buf.as_mut_ptr().add(i), 1) };
    }
    std::hint::black_box(&buf);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn never_fails_and_reports_what_it_asked() {
        // Runs in a test thread: ask only for harmless things.
        let harmless = RuntimeSpec {
            priority: 10,
            cpu: None,
            lock_memory: false,
            cpu_latency_us: None,
            ..RuntimeSpec::default()
        };
        // Lockstep: SCHED_OTHER and no CPU-latency request.
        let (r, latency) = apply(&harmless, Mode::Lockstep);
        assert!(latency.is_none());
        assert_eq!(r.granted.cpu_latency_us, None);
        assert_eq!(r.asked.policy, "SCHED_OTHER");
        assert_eq!(r.granted.policy, "SCHED_OTHER");
        assert!(r.degraded.is_empty());
        assert!(!r.granted.cpus.is_empty());
    }
}
