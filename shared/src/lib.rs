//! The contract between the processes of the FNN-PID test bench.
//!
//! What crosses a process boundary lives here and nowhere else:
//!
//! * [`scenario`]: the scenario file (TOML) every process reads, parsed into raw
//!   serde structs and validated into a [`Scenario`] before anything starts;
//! * [`msg`]: the `#[repr(C)]` zero-copy messages exchanged over iceoryx2;
//! * [`services`]: service names, the per-run prefix and the quality-of-service
//!   settings of every service;
//! * [`process`]: the clock every `stamp_ns` is read from, how a process is
//!   asked to stop, and the real-time settings of a plant's loop;
//! * [`pm_qos`]: the CPU-latency request every process on a clock holds;
//! * [`safety`]: the plant's command guard and the controller's input policy,
//!   pure state machines every peer and the fault simulation run.
//!
//! This crate does no I/O beyond reading a file it is asked to read, and keeps
//! no time: timing policy belongs to the processes.
#![deny(missing_docs)]

pub mod msg;
pub mod pm_qos;
pub mod process;
pub mod safety;
pub mod scenario;
pub mod services;

pub use scenario::{Scenario, ScenarioError};
