//! The contract between the processes of the FNN-PID test bench.
//!
//! What crosses a process boundary lives here and nowhere else:
//!
//! * [`scenario`]: the scenario file (TOML) every process reads, parsed into raw
//!   serde structs and validated into a [`Scenario`] before anything starts;
//! * [`msg`]: the `#[repr(C)]` zero-copy messages exchanged over iceoryx2;
//! * [`services`]: service names, the per-run prefix and the quality-of-service
//!   settings of every service;
//! * [`feed`]: a run's messages as they arrive, for observers (the monitor):
//!   the transport-independent [`feed::Feed`] and its iceoryx2 implementation;
//! * [`namespace`]: the iceoryx2 root directory and `/dev/shm` prefix of a
//!   user, the config every node, listing and clean-up uses;
//! * [`ports`]: the plant's and the controller's ports, created in handshake
//!   order, and the start-up handshake;
//! * [`clock`]: the clock every `stamp_ns` is read from, absolute sleeps and
//!   the polling wait;
//! * [`delay`]: the loop delay a run measured, as `timing.json` and
//!   `summary.json` record it;
//! * [`signal`]: how a process is asked to stop;
//! * [`say`]: `out!`, `outln!`, `errln!`: printing that a closed stream
//!   cannot turn into a panic;
//! * [`Mode`]: who keeps time in a run (`--mode`);
//! * [`names`]: how [`Mode`] and [`scenario::ControllerKind`] are printed and
//!   parsed by name;
//! * [`process`]: the real-time settings of a plant's loop, and (feature
//!   `cli`) the `main` every process binary shares;
//! * [`pm_qos`]: the CPU-latency request every process on a clock holds;
//! * [`affinity`]: reading and pinning the calling thread's CPUs;
//! * [`safety`]: the plant's command guard and the controller's input policy,
//!   pure state machines every peer and the fault simulation run.
//!
//! With the `cli` feature, [`Mode`] and [`scenario::ControllerKind`] are also
//! `clap::ValueEnum`s, so every command line parses them the same way.
//!
//! Its I/O is what every peer must do the same way: reading the scenario
//! file, the user's iceoryx2 root directory, the iceoryx2 ports, the real-time requests of a loop thread
//! (SCHED_FIFO, `mlockall`, CPU affinity, `/dev/cpu_dma_latency`) and, in
//! [`process::main`] (feature `cli`), a process's exit lines. Periods,
//! deadlines and timeouts come from the scenario; the only timing constants
//! here are the contract's defaults (`scenario::runtime`) and the polling
//! wait's steps ([`clock`]).
#![deny(missing_docs)]

pub mod affinity;
pub mod clock;
pub mod delay;
pub mod feed;
pub mod mode;
pub mod msg;
pub mod names;
pub mod namespace;
pub mod pm_qos;
pub mod ports;
pub mod process;
pub mod safety;
pub mod say;
pub mod scenario;
pub mod services;
pub mod signal;

pub use mode::Mode;
pub use scenario::{Scenario, ScenarioError};
