//! The real-time requests of a loop thread: SCHED_FIFO ([`sched_fifo`]),
//! `mlockall` ([`lock_memory`]) and the CPU-latency request
//! ([`cpu_latency_request`]). Each returns what it got and pushes what was
//! refused, with how to grant it, to a list of `degraded` lines: the loop
//! runs on without it.

/// SCHED_FIFO at `priority` for the calling thread (through the
/// thread-priority crate): true when granted, else a `no real-time priority:
/// …` line with how to grant it is pushed to `degraded` and the thread runs
/// on under SCHED_OTHER.
pub fn sched_fifo(priority: u8, degraded: &mut Vec<String>) -> bool {
    use thread_priority::unix::{
        set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy,
        ThreadSchedulePolicy,
    };
    use thread_priority::{ThreadPriority, ThreadPriorityValue};
    let set = ThreadPriorityValue::try_from(priority)
        .map_err(|e| format!("{e:?}"))
        .and_then(|v| {
            set_thread_priority_and_policy(
                thread_native_id(),
                ThreadPriority::Crossplatform(v),
                ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
            )
            .map_err(|e| match e {
                // As `std::io::Error` says it: "Operation not permitted (os error 1)".
                thread_priority::Error::OS(code) => {
                    std::io::Error::from_raw_os_error(code).to_string()
                }
                e => e.to_string(),
            })
        });
    match set {
        Ok(()) => true,
        Err(e) => {
            degraded.push(format!(
                "no real-time priority: SCHED_FIFO {priority} refused ({e}); running SCHED_OTHER \
                 (run as root or grant CAP_SYS_NICE / an rtprio limit)"
            ));
            false
        }
    }
}

/// `mlockall(MCL_CURRENT | MCL_FUTURE)`, with `MCL_ONFAULT` when `on_fault`:
/// true when memory is locked, else a `mlockall refused: …` line with how to
/// grant it is pushed to `degraded`.
///
/// Without `MCL_ONFAULT` every mapping is populated when it is made, so a
/// loop on a clock takes no page fault later; the price is paid at start-up
/// for every page of every iceoryx2 data segment, in proportion to
/// `runtime.logger_buffer`. With it, a page is locked when it is first
/// touched: what a lockstep run wants, whose simulated time a fault cannot
/// disturb (a 110 000-sample buffer cost 0.2 s of start-up populated). A
/// kernel without `MCL_ONFAULT` (before 4.4) gets the populating lock.
pub fn lock_memory(on_fault: bool, degraded: &mut Vec<String>) -> bool {
    let populate = libc::MCL_CURRENT | libc::MCL_FUTURE;
    // SAFETY: mlockall has no memory-safety preconditions.
    if on_fault && unsafe { libc::mlockall(populate | libc::MCL_ONFAULT) } == 0 {
        return true;
    }
    // Without `on_fault`, or on a kernel without MCL_ONFAULT (before 4.4,
    // EINVAL): every mapping populated.
    // SAFETY: as above.
    if unsafe { libc::mlockall(populate) } == 0 {
        return true;
    }
    degraded.push(format!(
        "mlockall refused: {} (raise `ulimit -l` or grant CAP_IPC_LOCK)",
        std::io::Error::last_os_error()
    ));
    false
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
