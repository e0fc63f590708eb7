//! Reading a `run.mcap` back: the tick of every telemetry message, the
//! messages per topic and the metadata records; what `fnnpid report` or
//! `fnnpid replay` can take a run from, and what the tests check.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ros2msg::topics;

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be read.
    #[error("cannot read `{path}`: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file is not a valid MCAP.
    #[error("`{path}` is not a valid MCAP: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: mcap::McapError,
    },
    /// A telemetry message is too short to hold its tick.
    #[error("`{path}`: telemetry message {sequence} has {len} bytes")]
    Short {
        /// The file.
        path: PathBuf,
        /// The message's sequence number.
        sequence: u32,
        /// Its length.
        len: usize,
    },
}

/// What a recording holds, in short.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Read {
    /// The tick of every telemetry message, in file order.
    pub ticks: Vec<u64>,
    /// Messages per topic.
    pub counts: BTreeMap<String, u64>,
    /// Each metadata record's entries, by record name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The attachments' names.
    pub attachments: Vec<String>,
}

/// Reads every message of the MCAP at `path`.
pub fn read_recording(path: &Path) -> Result<Read, ReadError> {
    let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |source| ReadError::Mcap {
        path: path.to_path_buf(),
        source,
    };
    let mut out = Read::default();
    for m in mcap::MessageStream::new(&bytes).map_err(bad)? {
        let m = m.map_err(bad)?;
        *out.counts.entry(m.channel.topic.clone()).or_insert(0) += 1;
        if m.channel.topic == topics::TELEMETRY {
            // The CDR header, then Telemetry's first field: `uint64 tick`.
            let tick = m.data.get(4..12).and_then(|b| <[u8; 8]>::try_from(b).ok());
            let Some(tick) = tick else {
                return Err(ReadError::Short {
                    path: path.to_path_buf(),
                    sequence: m.sequence,
                    len: m.data.len(),
                });
            };
            out.ticks.push(u64::from_le_bytes(tick));
        }
    }
    if let Some(summary) = mcap::Summary::read(&bytes).map_err(bad)? {
        for index in &summary.metadata_indexes {
            let md = mcap::read::metadata(&bytes, index).map_err(bad)?;
            out.metadata.insert(md.name, md.metadata);
        }
        out.attachments = summary
            .attachment_indexes
            .iter()
            .map(|a| a.name.clone())
            .collect();
    }
    Ok(out)
}

/// The tick of every telemetry message of the MCAP at `path`, in file order:
/// the ticks logged.
pub fn read_ticks(path: &Path) -> Result<Vec<u64>, ReadError> {
    read_recording(path).map(|r| r.ticks)
}
