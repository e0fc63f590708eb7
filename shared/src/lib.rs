//! The processes' IPC over iceoryx2, and the one path (`shared::…`) to the
//! contract's pure crates.
//!
//! Its own modules are the I/O every peer must do the same way:
//!
//! * [`services`]: service names, the per-run prefix and the quality-of-service
//!   settings of every service;
//! * [`feed`]: a run's messages as they arrive, for observers (the monitor):
//!   the transport-independent [`feed::Feed`] and its iceoryx2 implementation;
//! * [`namespace`]: the iceoryx2 root directory and `/dev/shm` prefix of a
//!   user, the config every node, listing and clean-up uses;
//! * [`ports`]: the plant's and the controller's ports, created in handshake
//!   order, and the start-up handshake;
//! * [`process`]: the real-time settings of a plant's loop, and (feature
//!   `cli`) the `main` every process binary shares.
//!
//! Re-exported under their old paths, from crates that build without
//! iceoryx2 (docs/ARCHITECTURE.md, "Crates"):
//!
//! * `contract`: [`msg`] (the `#[repr(C)]` messages, iceoryx2 payloads
//!   here), [`Mode`], [`names`], [`delay`], [`say`] (`out!`, `outln!`,
//!   `errln!`);
//! * `scenario`: [`scenario`], the scenario file, validated into a
//!   [`Scenario`];
//! * `safety`: [`safety`], the command guard, input policy and envelope;
//! * `os`: [`clock`], [`signal`], [`affinity`], [`pm_qos`] (and the
//!   real-time requests in [`process`]).
//!
//! With the `cli` feature, [`Mode`] and [`scenario::ControllerKind`] are also
//! `clap::ValueEnum`s, so every command line parses them the same way.
//! Periods, deadlines and timeouts come from the scenario; the only timing
//! constants are the contract's defaults (`scenario::runtime`) and the
//! polling wait's steps ([`clock`]).
#![deny(missing_docs)]

pub mod feed;
pub mod namespace;
pub mod ports;
pub mod process;
pub mod services;

pub use contract::{delay, errln, mode, msg, names, out, outln, say, Mode};
pub use os::{affinity, clock, pm_qos, signal};
pub use safety;
pub use scenario;
pub use scenario::{Scenario, ScenarioError};
