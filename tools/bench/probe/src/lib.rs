//! The measurements `fnnpid bench` is built from, with no dependency on its
//! stages: `bench` re-exports each module under its old path
//! (`bench::stats`, `bench::procs`, …).
//!
//! * [`stats`]: percentile summaries and ratios; [`nan`]: NaN read back from
//!   bench.json's `null`;
//! * [`procs`]: child processes (own group, `/proc` usage, guard on drop);
//! * floors: [`cyclictest`] (wake-up), [`ipc`] (bare iceoryx2 ping-pong) and
//!   [`uds`] (Unix-socket ping-pong), the `pingpong` binary's halves;
//! * the loop: [`variant`] (the scenario as the bench runs it), [`looprun`]
//!   (`plant_sim` and `controller` under a fresh prefix), [`runfiles`] (what
//!   a run wrote), [`misses`] (late ticks by cause), [`rtt`] and [`oneway`]
//!   (stage 1: round trip and one-way hops against the floors);
//! * [`compute`] (stage 5: per-tick compute) and [`machine`] (the machine and
//!   its real-time rights).

pub mod compute;
pub mod cyclictest;
pub mod ipc;
pub mod looprun;
pub mod machine;
pub mod misses;
pub mod nan;
pub mod oneway;
pub mod procs;
pub mod rtt;
pub mod runfiles;
pub mod stats;
pub mod uds;
pub mod variant;
