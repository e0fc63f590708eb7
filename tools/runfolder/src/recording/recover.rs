//! Salvaging a `run.mcap` its writer did not finish (the logger killed by
//! SIGKILL, the OOM killer, a crash): the file has no summary or footer, and
//! its last chunk keeps the writer's placeholder length, so other readers
//! fail on it. [`recover`] reads it leniently, keeps every complete record up
//! to the first broken one (schemas, channels, the messages of every complete
//! chunk, metadata, attachments: a prefix of what was written) and rewrites
//! the file ([`super::attach`]'s copy) with a summary, a footer, a
//! [`RECOVERED_METADATA`] record and the bag's [`rosbag::RECORD`];
//! [`salvage`] also writes `metadata.yaml` beside it.

use std::collections::BTreeMap;
use std::path::Path;

use mcap::read::Options;
use mcap::records::{Metadata, Record};

use super::attach::{copy, create, finish, replace};
use super::{read_bytes, rosbag, ReadError};
use crate::{MCAP_FILE, ROSBAG_METADATA_FILE};

/// The MCAP metadata record a recovered recording gets.
pub const RECOVERED_METADATA: &str = "fnnpid.recovered";
/// The logger's metadata record written when the recording starts.
const RUN_METADATA: &str = "fnnpid.run";

/// What was kept of a recording that was not finished.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Salvage {
    /// Messages kept (every message of every complete chunk).
    pub messages: u64,
    /// Messages kept per topic.
    pub counts: BTreeMap<String, u64>,
    /// The size of the file as it was left.
    pub file_bytes: u64,
    /// Why the reading stopped: the first broken record.
    pub stopped: String,
    /// The bag's metadata (`metadata.yaml`).
    pub bag: rosbag::Metadata,
}

/// What [`recover`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Recovered {
    /// The file was complete: left untouched.
    Complete,
    /// The file was rewritten with what could be read of it.
    Rewritten(Salvage),
}

/// What [`salvage`] did to a run folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Salvaged {
    /// The folder has no `run.mcap`.
    NoRecording,
    /// `run.mcap` was complete; `metadata.yaml` was written from it when
    /// it was missing (`true`).
    Complete(bool),
    /// `run.mcap` was recovered and `metadata.yaml` written.
    Recovered(Salvage),
}

/// The messages, channels and metadata seen while copying.
#[derive(Default)]
struct Tally {
    topics: BTreeMap<u16, String>,
    counts: BTreeMap<String, u64>,
    messages: u64,
    bounds: Option<(u64, u64)>,
    custom: BTreeMap<String, String>,
}

impl Tally {
    fn see(&mut self, record: &Record) {
        match record {
            Record::Channel(c) => {
                self.topics.insert(c.id, c.topic.clone());
            }
            Record::Message { header, .. } => {
                let topic = self.topics.get(&header.channel_id).cloned();
                *self.counts.entry(topic.unwrap_or_default()).or_insert(0) += 1;
                self.messages += 1;
                let t = header.log_time;
                self.bounds = Some(self.bounds.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
            }
            Record::Metadata(m) if m.name == RUN_METADATA => {
                self.custom.extend(m.metadata.clone());
            }
            _ => {}
        }
    }
}

/// True when `bytes` read as a whole MCAP: every message and the summary.
fn complete(bytes: &[u8]) -> bool {
    mcap::Summary::read(bytes).is_ok()
        && mcap::MessageStream::new(bytes).is_ok_and(|mut s| s.all(|m| m.is_ok()))
}

/// Recovers the MCAP at `path` when it is not complete (see the module).
/// A complete file is left untouched ([`Recovered::Complete`]); one with no
/// complete message is [`ReadError::Unrecoverable`].
pub fn recover(path: &Path) -> Result<Recovered, ReadError> {
    let bytes = read_bytes(path)?;
    if complete(&bytes) {
        return Ok(Recovered::Complete);
    }
    let nothing = |why: String| ReadError::Unrecoverable {
        path: path.to_path_buf(),
        why,
    };
    let mut reader =
        mcap::read::LinearReader::new_with_options(&bytes, Options::IgnoreEndMagic.into())
            .map_err(|e| nothing(e.to_string()))?;
    let mut profile = None;
    let mut kept: Vec<Record<'static>> = Vec::new();
    let mut stopped = "the end of the file".to_string();
    loop {
        match reader.next() {
            None => break,
            Some(Err(e)) => {
                stopped = e.to_string();
                break;
            }
            Some(Ok(Record::Header(h))) => {
                profile.get_or_insert(h.profile);
            }
            Some(Ok(Record::Chunk { header, data })) => {
                // A chunk is kept whole or not at all.
                let inner = mcap::read::ChunkReader::new(header, &data).and_then(|c| {
                    c.map(|r| r.map(Record::into_owned))
                        .collect::<Result<Vec<_>, _>>()
                });
                match inner {
                    Ok(records) => kept.extend(records),
                    Err(e) => {
                        stopped = format!("a chunk that does not read: {e}");
                        break;
                    }
                }
            }
            Some(Ok(Record::DataEnd(_))) => break,
            Some(Ok(other)) => kept.push(other.into_owned()),
        }
        if profile.is_none() {
            return Err(nothing("no MCAP header".to_string()));
        }
    }
    let profile = profile.ok_or_else(|| nothing(format!("no MCAP header ({stopped})")))?;
    let mut tally = Tally::default();
    kept.iter().for_each(|r| tally.see(r));
    if tally.messages == 0 {
        return Err(nothing(format!(
            "no complete chunk of messages ({stopped})"
        )));
    }
    let entries = BTreeMap::from([
        ("messages_kept".to_string(), tally.messages.to_string()),
        ("file_bytes".to_string(), bytes.len().to_string()),
        ("stopped_at".to_string(), stopped.clone()),
        (
            "tail".to_string(),
            "lost: the writer died before ending the file; the records after the last \
             complete chunk are gone"
                .to_string(),
        ),
    ]);
    tally
        .custom
        .insert("recovered".to_string(), "true".to_string());
    tally.custom.insert(
        "recovered_messages_kept".to_string(),
        tally.messages.to_string(),
    );
    let (start, end) = tally.bounds.unwrap_or((0, 0));
    let bag = rosbag::Metadata {
        file: MCAP_FILE,
        starting_time_ns: start,
        duration_ns: end - start,
        topics: tally
            .counts
            .iter()
            .filter_map(|(t, n)| rosbag::Topic::known(t, *n))
            .collect(),
        custom: std::mem::take(&mut tally.custom),
    };
    replace(path, |tmp| {
        let wrote = |source| ReadError::McapWrite {
            path: tmp.to_path_buf(),
            source,
        };
        let mut w = create(tmp, &profile)?;
        let mut last_time = 0;
        for record in kept {
            copy(&mut w, record, None, &mut last_time).map_err(wrote)?;
        }
        for (name, metadata) in [
            (RECOVERED_METADATA, entries),
            (
                rosbag::RECORD,
                BTreeMap::from([(
                    "serialized_metadata".to_string(),
                    rosbag::inner(&bag.to_yaml()),
                )]),
            ),
        ] {
            w.write_metadata(&Metadata {
                name: name.to_string(),
                metadata,
            })
            .map_err(wrote)?;
        }
        finish(tmp, w)
    })?;
    Ok(Recovered::Rewritten(Salvage {
        messages: tally.messages,
        counts: tally.counts,
        file_bytes: bytes.len() as u64,
        stopped,
        bag,
    }))
}

/// Recovers the run folder `dir`'s `run.mcap` ([`recover`]) and writes its
/// `metadata.yaml`: for a recovered file, and for a complete one without it
/// (from the bag's record in the file).
pub fn salvage(dir: &Path) -> Result<Salvaged, ReadError> {
    let path = dir.join(MCAP_FILE);
    if !path.is_file() {
        return Ok(Salvaged::NoRecording);
    }
    let yaml_path = dir.join(ROSBAG_METADATA_FILE);
    let write = |yaml: &str| {
        std::fs::write(&yaml_path, yaml).map_err(|source| ReadError::Write {
            path: yaml_path.clone(),
            source,
        })
    };
    match recover(&path)? {
        Recovered::Rewritten(s) => {
            write(&s.bag.to_yaml())?;
            Ok(Salvaged::Recovered(s))
        }
        Recovered::Complete if yaml_path.is_file() => Ok(Salvaged::Complete(false)),
        Recovered::Complete => {
            let r = super::read_recording(&path)?;
            let inner = r
                .metadata
                .get(rosbag::RECORD)
                .and_then(|m| m.get("serialized_metadata"));
            match inner {
                Some(inner) => {
                    write(&rosbag::outer(inner))?;
                    Ok(Salvaged::Complete(true))
                }
                None => Ok(Salvaged::Complete(false)),
            }
        }
    }
}
