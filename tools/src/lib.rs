//! Everything of the test bench that is not a control process: the in-process
//! simulation, the run folder, metrics, plots, the launcher and the benchmarks.
//! The `fnnpid` binary (`src/main.rs`) and the `logger` process
//! (`src/bin/logger.rs`) are thin wrappers around these modules.

pub mod bench;
pub mod hwio;
pub mod launch;
pub mod logger;
pub mod metrics;
pub mod record;
pub mod replay;
pub mod report;
pub mod results;
pub mod runfolder;
pub mod sim;
pub mod soak;
