//! The run folder: what one run leaves on disk, the same layout whether it was
//! written by the in-process `fnnpid sim` or by the logger of a process run.
//!
//! | file | content |
//! | --- | --- |
//! | `scenario.toml` | the scenario exactly as run ([`Scenario::to_toml`]) |
//! | `ticks.csv` | one [`TickRecord`] per tick, header [`TickRecord::header`] |
//! | `summary.json` | a [`Summary`]: run identity, `metrics`, `timing`, `delay`, `rt`, `log` |
//! | `timing.json` | optional (process runs): the controller's [`TimingFile`] |
//! | `log.json`, `gaps.csv` | optional (process runs): the logger's [`LogFile`] and its [`Gap`]s |
//! | `telemetry.csv` | optional (process runs): the controller's per-tick telemetry ([`telemetry`]) |
//! | `timing.hlog` | optional (process runs): HdrHistogram interval log, one interval a second |
//! | `lateness.hgrm` | optional: lateness percentile distribution (HdrHistogram text) |
//! | `lateness.hist` | optional (`fnnpid run`): lateness in `cyclictest -h`'s format ([`hist`]) |
//! | `run.mcap`, `metadata.yaml` | optional (process runs): the logger's recording, read back by `recording` (feature `mcap`), its rows joined as `ticks.csv`'s ([`join`]) |
//!
//! Every f64 in `ticks.csv` is written with its shortest round-trip digits, so
//! [`read_ticks`] gives back the same bits; that is what lets two runs be compared
//! value by value.

use std::fs::File;
use std::path::{Path, PathBuf};

use shared::Scenario;

pub mod csv;
mod error;
pub mod files;
pub mod hist;
pub mod join;
pub mod metrics;
pub mod record;
#[cfg(feature = "mcap")]
pub mod recording;
pub mod telemetry;
mod ticks;

pub use error::RunFolderError;
pub use files::gaps::{read_gaps, write_gaps, Gap, GAPS_HEADER};
pub use files::log::{Decimation, EndReason, LogFile};
pub use files::misses::{Cause, MissSummary, MISSES_FILE};
pub use files::summary::{Summary, SummaryMetrics};
pub use files::timing::{
    delay_line, Percentiles, Phases, Rt, RtAsked, RtGranted, Timing, TimingFile,
};
pub use files::{read_json, read_json_if_present, write_json};
pub use hist::LATENESS_HIST_FILE;
pub(crate) use ticks::read_ticks_columns;
pub use ticks::{read_ticks, TicksWriter};

/// File name of the scenario as run.
pub const SCENARIO_FILE: &str = "scenario.toml";
/// File name of the per-tick records.
pub const TICKS_FILE: &str = "ticks.csv";
/// File name of the run summary ([`Summary`]).
pub const SUMMARY_FILE: &str = "summary.json";
/// File name of the controller's end-of-run timing ([`TimingFile`]).
pub const TIMING_FILE: &str = "timing.json";
/// File name of the logger's account of the run ([`LogFile`]).
pub const LOG_FILE: &str = "log.json";
/// File name of the logger's lost runs of ticks ([`Gap`] rows).
pub const GAPS_FILE: &str = "gaps.csv";
/// File name of the optional lateness percentile distribution.
pub const LATENESS_FILE: &str = "lateness.hgrm";
/// File name of the controller's HdrHistogram interval log (process runs; tags
/// `lateness`, `compute`, `cycle`, `state_age`, values in ns).
pub const TIMING_HLOG_FILE: &str = "timing.hlog";
/// File name of the logger's MCAP recording (docs/RECORDINGS.md).
pub const MCAP_FILE: &str = "run.mcap";
/// File name of the rosbag2 metadata beside [`MCAP_FILE`].
pub const ROSBAG_METADATA_FILE: &str = "metadata.yaml";
pub use telemetry::TELEMETRY_FILE;

/// Files a run writes into its folder, the one list of their names; an
/// earlier run's are replaced.
pub const RUN_FILES: &[&str] = &[
    SCENARIO_FILE,
    TICKS_FILE,
    TELEMETRY_FILE,
    GAPS_FILE,
    LOG_FILE,
    TIMING_FILE,
    SUMMARY_FILE,
    TIMING_HLOG_FILE,
    MISSES_FILE,
    LATENESS_HIST_FILE,
    MCAP_FILE,
    ROSBAG_METADATA_FILE,
];

/// The name `summary.json` gives a run of `scenario`, read from `file`: the
/// scenario's `name`, else the file's stem.
pub fn scenario_name(scenario: &Scenario, file: &Path) -> String {
    if scenario.name.is_empty() {
        file.file_stem()
            .map_or_else(String::new, |s| s.to_string_lossy().into_owned())
    } else {
        scenario.name.clone()
    }
}

/// A run folder being written.
#[derive(Debug, Clone)]
pub struct RunFolder {
    dir: PathBuf,
}

/// The lock file of a run folder being written ([`RunFolder::lock`]).
pub const LOCK_FILE: &str = ".fnnpid.lock";

/// A run folder's lock: held until dropped (or the process ends, whatever
/// ends it: the kernel releases an `flock`).
#[derive(Debug)]
pub struct FolderLock(#[allow(dead_code)] File);

impl RunFolder {
    /// Locks the folder for one writer: two runs given the same folder
    /// would write into each other's files. Fails with
    /// [`RunFolderError::Busy`] when another process holds it.
    pub fn lock(&self) -> Result<FolderLock, RunFolderError> {
        let path = self.dir.join(LOCK_FILE);
        let f = File::create(&path).map_err(|source| RunFolderError::Write {
            path: path.clone(),
            source,
        })?;
        match f.try_lock() {
            Ok(()) => Ok(FolderLock(f)),
            Err(std::fs::TryLockError::WouldBlock) => Err(RunFolderError::Busy {
                path: self.dir.clone(),
            }),
            Err(std::fs::TryLockError::Error(source)) => {
                Err(RunFolderError::Write { path, source })
            }
        }
    }

    /// Creates `dir` (and its parents) and checks that files can be written in it.
    pub fn create(dir: &Path) -> Result<RunFolder, RunFolderError> {
        std::fs::create_dir_all(dir).map_err(|source| RunFolderError::Create {
            path: dir.to_path_buf(),
            source,
        })?;
        let probe = dir.join(".fnnpid-write-test");
        File::create(&probe)
            .and_then(|_| std::fs::remove_file(&probe))
            .map_err(|source| RunFolderError::NotWritable {
                path: dir.to_path_buf(),
                source,
            })?;
        Ok(RunFolder {
            dir: dir.to_path_buf(),
        })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Writes `scenario.toml`: the scenario as run, every default filled in.
    pub fn write_scenario(&self, scenario: &Scenario) -> Result<(), RunFolderError> {
        write_file(&self.dir.join(SCENARIO_FILE), scenario.to_toml().as_bytes())
    }

    /// Opens `ticks.csv` for writing and writes its header.
    pub fn ticks_writer(&self) -> Result<TicksWriter, RunFolderError> {
        TicksWriter::create(&self.dir.join(TICKS_FILE))
    }

    /// Writes `summary.json` (pretty-printed, via a temporary file and a rename so
    /// a reader never sees half a summary).
    pub fn write_summary(&self, summary: &Summary) -> Result<(), RunFolderError> {
        write_json(&self.dir.join(SUMMARY_FILE), summary)
    }
}

pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), RunFolderError> {
    std::fs::write(path, bytes).map_err(|source| RunFolderError::Write {
        path: path.to_path_buf(),
        source,
    })
}
/// Reads `summary.json`.
pub fn read_summary(path: &Path) -> Result<Summary, RunFolderError> {
    read_json(path)
}

/// Reads a run folder's `timing.json`; `None` when it has none.
pub fn read_timing(dir: &Path) -> Result<Option<TimingFile>, RunFolderError> {
    read_json_if_present(&dir.join(TIMING_FILE))
}

/// Reads a run folder's `log.json`; `None` when it has none.
pub fn read_log(dir: &Path) -> Result<Option<LogFile>, RunFolderError> {
    read_json_if_present(&dir.join(LOG_FILE))
}
