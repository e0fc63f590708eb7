//! Why a run folder could not be written or read.

use std::path::PathBuf;

use crate::LOCK_FILE;

/// Why a run folder could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RunFolderError {
    /// The directory could not be created.
    #[error("cannot create run folder `{path}`: {source}")]
    Create {
        /// The directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The directory exists but files cannot be written into it.
    #[error("run folder `{path}` is not writable: {source}")]
    NotWritable {
        /// The directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Writing a file failed.
    #[error("cannot write `{path}`: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Another process holds the folder's lock ([`RunFolder::lock`]).
    #[error(
        "run folder `{path}` is being written by another run (it holds `{LOCK_FILE}` there); \
         wait for that run to end, or give another folder"
    )]
    Busy {
        /// The directory.
        path: PathBuf,
    },
    /// Reading a file failed (missing, unreadable).
    #[error("cannot read `{path}`: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// `ticks.csv` is not what [`TickRecord::header`] describes.
    #[error("`{path}` line {line}: {message}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A JSON file of the folder could not be encoded or decoded.
    #[error("`{path}` is not valid: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: serde_json::Error,
    },
}

impl RunFolderError {
    /// True when the error is about what the user gave (a missing or malformed
    /// file, a directory that cannot be created) rather than a failure mid-run.
    pub fn is_input(&self) -> bool {
        !matches!(self, RunFolderError::Write { .. })
    }
}
