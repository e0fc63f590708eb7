//! The run folder's JSON files and the logger's gap list, one type per file
//! (`ticks.csv` and `telemetry.csv` are [`crate::record`] and
//! [`crate::telemetry`]). The writer and every reader of a file use its type,
//! so no reader looks a field up by name.
//!
//! | file | type | written by |
//! | --- | --- | --- |
//! | `timing.json` | [`timing::TimingFile`] | the controller process |
//! | `log.json` | [`log::LogFile`] | the logger |
//! | `gaps.csv` | [`gaps::Gap`] rows ([`gaps::write_gaps`]) | the logger |
//! | `summary.json` | [`summary::Summary`] | `fnnpid sim`, `fnnpid run` |
//! | `summary.json` `misses` | [`misses::MissSummary`] (rows: `misses.csv`) | `fnnpid run` |

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::RunFolderError;

pub mod gaps;
pub mod log;
pub mod misses;
pub mod summary;
#[cfg(test)]
mod tests;
pub mod timing;

/// Writes `value` as pretty-printed JSON and a newline to `path`, via a
/// temporary file and a rename so that a reader never sees half a file.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), RunFolderError> {
    let mut text = serde_json::to_string_pretty(value).map_err(|source| RunFolderError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    text.push('\n');
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    crate::write_file(&tmp, text.as_bytes())?;
    std::fs::rename(&tmp, path).map_err(|source| RunFolderError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads the JSON file `path` as a `T`.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T, RunFolderError> {
    let text = std::fs::read_to_string(path).map_err(|source| RunFolderError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| RunFolderError::Json {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads the JSON file `path` as a `T`; `None` when there is no such file
/// (an optional file of the run folder: a run stopped before writing it).
pub fn read_json_if_present<T: DeserializeOwned>(path: &Path) -> Result<Option<T>, RunFolderError> {
    match read_json(path) {
        Err(RunFolderError::Read { source, .. })
            if source.kind() == std::io::ErrorKind::NotFound =>
        {
            Ok(None)
        }
        r => r.map(Some),
    }
}
