//! What every process of the bench does the same way, by name: the contract's
//! clock ([`crate::clock`]), the stop request ([`crate::signal`]) and the
//! plant's real-time settings ([`realtime_settings`]).

pub use crate::clock::now_ns;
pub use crate::signal::{install_stop_signals, stop_signal};

/// SCHED_FIFO at `runtime.priority` and `mlockall` (when `runtime.lock_memory`)
/// for the calling thread of a plant or device loop; returns what was refused,
/// each with how to grant it. The loop runs on without it ("degraded").
pub fn realtime_settings(rt: &crate::scenario::RuntimeSpec) -> Vec<String> {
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
    degraded
}
