//! The `fnnpid` command line's library: the in-process simulation, plots and
//! reports, the launcher, the benchmarks, replay, soak and the hardware I/O
//! template. The run folder's format and metrics are the `runfolder` crate; the
//! logger process is the `logger` crate. The binaries in `src/bin/` and
//! `src/main.rs` are thin wrappers around these modules.

pub mod doctor;
pub mod launch;
pub mod replay;
pub mod report;
pub mod results;
pub mod sim;
pub mod soak;
