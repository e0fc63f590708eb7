//! Reading a `run.mcap` back (feature `mcap`; docs/RECORDINGS.md): the
//! messages per topic, the metadata records, the attachments, the telemetry
//! and the `ticks.csv` rows joined from it as the logger joined them
//! ([`crate::join`]), so `fnnpid report` and `fnnpid replay` take a run
//! from `ticks.csv` or from `run.mcap` alike ([`read_run`]); and adding an
//! attachment to a finished recording ([`add_attachment`]); recovering one
//! its writer did not finish ([`recover`], [`salvage`]).
//!
//! The one reader of the recordings: the logger's tests and the launcher
//! use it too. It links `mcap` and the topic names of `ros2msg`, nothing of
//! iceoryx2 or Zenoh.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use ros2msg::topics;
use shared::msg::{PlantState, Telemetry};

use crate::join::Join;
use crate::record::TickRecord;
use crate::telemetry::{read_telemetry, TelemetryRow, TELEMETRY_FILE};
use crate::{read_ticks as read_ticks_csv, RunFolderError, MCAP_FILE, TICKS_FILE};

mod attach;
mod recover;
pub mod rosbag;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_recover;

pub use attach::add_attachment;
pub use recover::{recover, salvage, Recovered, Salvage, Salvaged, RECOVERED_METADATA};

/// Uncompressed bytes per chunk of `run.mcap` (about 1.7 s of a 1 kHz run):
/// the logger's, and a rewrite's ([`add_attachment`]).
pub const CHUNK_SIZE: u64 = 1 << 20;

/// The CDR encapsulation header every contract message starts with
/// (XCDR1, little-endian).
const CDR_HEADER: [u8; 4] = [0, 1, 0, 0];

/// Why a recording could not be read (or written to).
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be read or written.
    #[error("cannot read `{path}`: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file is not a valid MCAP (truncated, corrupt, not an MCAP).
    #[error("`{path}` is not a valid MCAP (truncated or corrupt?): {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: mcap::McapError,
    },
    /// A contract message is not the CDR header and the sample's bytes.
    #[error("`{path}`: message {sequence} on `{topic}` has {len} bytes, not a CDR `{topic}` sample of {want}")]
    Message {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: &'static str,
        /// The message's sequence number.
        sequence: u32,
        /// Its length.
        len: usize,
        /// The length of a sample (with the CDR header).
        want: usize,
    },
    /// The recording could not be rewritten (a temporary file beside it,
    /// then renamed over it).
    #[error("cannot write `{path}`: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The MCAP writer failed on the rewritten recording.
    #[error("cannot write `{path}`: {source}")]
    McapWrite {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: mcap::McapError,
    },
    /// A recording with nothing to recover: no header, or no complete
    /// chunk of messages ([`recover`]).
    #[error("`{path}` cannot be recovered: {why}")]
    Unrecoverable {
        /// The file.
        path: PathBuf,
        /// What is missing.
        why: String,
    },
    /// A file of the run folder (`ticks.csv`, `telemetry.csv`) could not be read.
    #[error(transparent)]
    Folder(#[from] RunFolderError),
    /// The run folder has neither file the run's ticks are read from.
    #[error("run folder `{dir}` has neither `{TICKS_FILE}` nor `{MCAP_FILE}`")]
    NoTicks {
        /// The folder.
        dir: PathBuf,
    },
}

impl ReadError {
    /// True when the error is about what the user gave (a missing, truncated
    /// or corrupt file) rather than a failure to write.
    pub fn is_input(&self) -> bool {
        match self {
            ReadError::Write { .. } | ReadError::McapWrite { .. } => false,
            ReadError::Folder(e) => e.is_input(),
            _ => true,
        }
    }
}

/// One attachment of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Attachment {
    /// Its name (`scenario.toml`, `log.json`, `summary.json`).
    pub name: String,
    /// Its media type.
    pub media_type: String,
    /// Its bytes.
    pub data: Vec<u8>,
}

/// What a recording holds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Read {
    /// Messages per topic.
    pub counts: BTreeMap<String, u64>,
    /// Each metadata record's entries, by record name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The attachments, in file order.
    pub attachments: Vec<Attachment>,
    /// Every telemetry message, in file order: `telemetry.csv`'s rows.
    pub telemetry: Vec<TelemetryRow>,
    /// The `ticks.csv` rows, joined from the states and the telemetry.
    pub rows: Vec<TickRecord>,
    /// Rows without their state (`log.json`'s `rows_incomplete`).
    pub rows_incomplete: u64,
}

impl Read {
    /// The tick of every telemetry message, in file order: the ticks logged.
    pub fn ticks(&self) -> Vec<u64> {
        self.telemetry.iter().map(|t| t.tick).collect()
    }

    /// The attachments' names, in file order.
    pub fn attachment_names(&self) -> Vec<&str> {
        self.attachments.iter().map(|a| a.name.as_str()).collect()
    }

    /// The attachment called `name`, the last one if several are.
    pub fn attachment(&self, name: &str) -> Option<&Attachment> {
        self.attachments.iter().rev().find(|a| a.name == name)
    }
}

/// A sample of `T` from a contract message: the CDR header, then exactly
/// its `#[repr(C)]` bytes.
fn sample<T: bytemuck::Pod>(
    path: &Path,
    m: &mcap::Message,
    topic: &'static str,
) -> Result<T, ReadError> {
    let want = CDR_HEADER.len() + std::mem::size_of::<T>();
    let bad = || ReadError::Message {
        path: path.to_path_buf(),
        topic,
        sequence: m.sequence,
        len: m.data.len(),
        want,
    };
    match m.data.split_at_checked(CDR_HEADER.len()) {
        Some((header, body)) if header == CDR_HEADER => {
            bytemuck::try_pod_read_unaligned(body).map_err(|_| bad())
        }
        _ => Err(bad()),
    }
}

/// The bytes of the file at `path`.
fn read_bytes(path: &Path) -> Result<Vec<u8>, ReadError> {
    std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads the whole MCAP at `path`.
pub fn read_recording(path: &Path) -> Result<Read, ReadError> {
    let bytes = read_bytes(path)?;
    let bad = |source| ReadError::Mcap {
        path: path.to_path_buf(),
        source,
    };
    let mut out = Read::default();
    let mut join = Join::new();
    for m in mcap::MessageStream::new(&bytes).map_err(bad)? {
        let m = m.map_err(bad)?;
        *out.counts.entry(m.channel.topic.clone()).or_insert(0) += 1;
        match m.channel.topic.as_str() {
            topics::STATE => join.state(&sample::<PlantState>(path, &m, topics::STATE)?),
            topics::TELEMETRY => {
                let t: Telemetry = sample(path, &m, topics::TELEMETRY)?;
                join.telemetry(&t);
                out.telemetry.push(TelemetryRow {
                    tick: t.tick,
                    state_tick: t.state_tick,
                    flags: t.flags,
                });
            }
            _ => {}
        }
    }
    (out.rows, out.rows_incomplete) = join.finish();
    if let Some(summary) = mcap::Summary::read(&bytes).map_err(bad)? {
        for index in &summary.metadata_indexes {
            let md = mcap::read::metadata(&bytes, index).map_err(bad)?;
            out.metadata.insert(md.name, md.metadata);
        }
        for index in &summary.attachment_indexes {
            let a = mcap::read::attachment(&bytes, index).map_err(bad)?;
            out.attachments.push(Attachment {
                name: a.name,
                media_type: a.media_type,
                data: a.data.into_owned(),
            });
        }
    }
    Ok(out)
}

/// The tick of every telemetry message of the MCAP at `path`, in file order:
/// the ticks logged.
pub fn read_ticks(path: &Path) -> Result<Vec<u64>, ReadError> {
    read_recording(path).map(|r| r.ticks())
}

/// Which file a run's ticks are read from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Source {
    /// `ticks.csv` when the folder has one, else `run.mcap`.
    #[default]
    Auto,
    /// `ticks.csv` (and `telemetry.csv` when present).
    Csv,
    /// `run.mcap`.
    Mcap,
}

impl FromStr for Source {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Source::Auto),
            "csv" => Ok(Source::Csv),
            "mcap" => Ok(Source::Mcap),
            _ => Err(format!("`{s}`: expected auto, csv or mcap")),
        }
    }
}

impl std::fmt::Display for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Source::Auto => "auto",
            Source::Csv => "csv",
            Source::Mcap => "mcap",
        })
    }
}

/// A run's ticks, read from one file.
#[derive(Debug, Clone)]
pub struct RunTicks {
    /// The `ticks.csv` rows.
    pub rows: Vec<TickRecord>,
    /// `telemetry.csv`'s rows (`None`: a CSV folder without it).
    pub telemetry: Option<Vec<TelemetryRow>>,
    /// The file they were read from (`ticks.csv` or `run.mcap`).
    pub file: PathBuf,
    /// The recording's attachments, when they were read from `run.mcap`
    /// (`scenario.toml`, `log.json`, `summary.json`).
    pub attachments: Vec<Attachment>,
}

/// Reads the ticks of the run folder `dir` from `source`.
pub fn read_run(dir: &Path, source: Source) -> Result<RunTicks, ReadError> {
    let csv = dir.join(TICKS_FILE);
    let mcap = dir.join(MCAP_FILE);
    let from_mcap = match source {
        Source::Csv => false,
        Source::Mcap => true,
        Source::Auto if csv.is_file() => false,
        Source::Auto if mcap.is_file() => true,
        Source::Auto => {
            return Err(ReadError::NoTicks {
                dir: dir.to_path_buf(),
            })
        }
    };
    if from_mcap {
        let r = read_recording(&mcap)?;
        return Ok(RunTicks {
            rows: r.rows,
            telemetry: Some(r.telemetry),
            file: mcap,
            attachments: r.attachments,
        });
    }
    let tel = dir.join(TELEMETRY_FILE);
    Ok(RunTicks {
        rows: read_ticks_csv(&csv)?,
        telemetry: if tel.is_file() {
            Some(read_telemetry(&tel)?)
        } else {
            None
        },
        file: csv,
        attachments: Vec::new(),
    })
}
