//! The OS calls every process of the bench makes the same way, with no IPC:
//!
//! * [`clock`]: the clock every `stamp_ns` is read from, absolute sleeps and
//!   the polling wait;
//! * [`signal`]: how a process is asked to stop;
//! * [`affinity`]: reading and pinning the calling thread's CPUs;
//! * [`pm_qos`]: the CPU-latency request every process on a clock holds;
//! * [`rt`]: SCHED_FIFO, `mlockall` and the CPU-latency request of a loop
//!   thread, each refusal a `degraded` line.
//!
//! `shared` re-exports each under its old path (`shared::clock`, …;
//! [`rt`] through `shared::process`).
#![deny(missing_docs)]

pub mod affinity;
pub mod clock;
pub mod pm_qos;
pub mod rt;
pub mod signal;
