//! The contract's data: what the processes of the FNN-PID bench exchange and
//! record, with no IPC and no OS call, so that a pure crate (the arm model,
//! the control laws) builds without iceoryx2.
//!
//! * [`msg`]: the `#[repr(C)]` zero-copy messages; with the feature
//!   `iceoryx2` (turned on by `shared`) they are iceoryx2 payloads;
//! * [`Mode`]: who keeps time in a run (`--mode`);
//! * [`names`]: how the contract's unit enums are printed and parsed by name;
//! * [`delay`]: the loop delay a run measured, as `timing.json` and
//!   `summary.json` record it;
//! * [`say`]: `out!`, `outln!`, `errln!`: printing that a closed stream
//!   cannot turn into a panic;
//! * [`MAX_CPU_LATENCY_US`]: the largest CPU-latency request a scenario may
//!   make and the kernel accepts.
//!
//! `shared` re-exports every module under its old path (`shared::msg`, …).
#![deny(missing_docs)]

pub mod delay;
pub mod mode;
pub mod msg;
pub mod names;
pub mod say;

pub use mode::Mode;

/// Largest value the kernel's `/dev/cpu_dma_latency` accepts (µs): its
/// default, "no constraint"; also the bound of `runtime.cpu_latency_us`.
pub const MAX_CPU_LATENCY_US: u32 = 2_000_000_000;
