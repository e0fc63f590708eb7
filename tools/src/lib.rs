//! The `fnnpid` command line's library, as a facade: each job is a crate of
//! its own under `tools/`, re-exported here under its old path, so
//! `tools::launch::…` and the others resolve as before.
//!
//! * [`sim`] (`tools/sim`): the in-process closed loop, its fault injection
//!   and the robustness sweep;
//! * [`report`] (`tools/report`): the report of runs, its tables and plots;
//! * [`results`] (`tools/results`): the results page, from [`sim`] runs,
//!   drawn with [`report`]'s tables and charts;
//! * [`launch`] (`tools/launch`): the launcher of process runs, and [`soak`]
//!   (`launch::soak`), the long run built on it;
//! * [`replay`] (crate `fnnpid_replay`, `tools/replay`): a run's states
//!   replayed through a controller;
//! * [`doctor`] (`tools/doctor`): what the machine allows the loop.
//!
//! Order (no cycle): `sim`, `report` ← `results` ← `launch` ← `replay`;
//! `doctor` stands alone. Elsewhere: the run folder's format and metrics are
//! the `runfolder` crate, the logger process the `logger` crate, the
//! benchmarks the `bench` crate, and the device loop and its hardware
//! template the `device` crate (`shared/device`, `shared/device/template`).
//! The `fnnpid` binary (`tools/cli`) and `src/bin/replay.rs` are thin
//! wrappers around these crates.

pub use doctor;
pub use fnnpid_replay as replay;
pub use launch;
pub use launch::soak;
pub use report;
pub use results;
pub use sim;
