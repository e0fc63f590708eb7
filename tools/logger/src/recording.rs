//! `run.mcap`: the run as one self-describing MCAP file (docs/RECORDINGS.md),
//! with `metadata.yaml` beside it so the run folder is a rosbag2 directory.
//!
//! Five channels, every message CDR (`cdr` message encoding) with its
//! `ros2msg` schema in the file: the three contract streams
//! (`fnnpid_msgs/msg/PlantState`, `JointCommand`, `Telemetry`: each message
//! is the CDR header followed by the sample's own `#[repr(C)]` bytes,
//! [`ros2msg::encode_exact`]) and, from every state, a
//! `sensor_msgs/msg/JointState` and a `geometry_msgs/msg/WrenchStamped`.
//!
//! Exactly the samples the logger counts are written: a telemetry message for
//! each tick logged (none out of order, none beyond the last tick), so the
//! telemetry channel holds `ticks_logged` messages and `logged + lost =
//! ticks` reads off the MCAP as off the CSV; the accounting itself is the
//! metadata record `fnnpid.accounting`, written at the end.
//!
//! Log times are the samples' stamps (`stamp_ns`, CLOCK_MONOTONIC). A
//! telemetry sample has none: it takes the stamp of the command of its tick
//! (published just before it, and taken before it in every pass), else (a
//! skipped release publishes no command) the previous telemetry's, so the
//! telemetry's log times never go back. Messages are encoded into one reused buffer;
//! the MCAP writer compresses a chunk (LZ4) every [`CHUNK_SIZE`] bytes.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, WriteOptions, Writer};
use ros2msg::{Time, JOINT_NAMES, WORLD_FRAME};
use shared::msg::{JointCommand, PlantState, Telemetry};

use crate::LoggerError;

pub mod rosbag;

/// The reader of `run.mcap` (`fnnpid report` and `fnnpid replay` read a run
/// from it): `runfolder`'s, which links no transport.
pub use runfolder::recording::{read_recording, read_ticks, Read, ReadError};

/// The MCAP file of a run folder, and the rosbag2 metadata file beside it
/// (their names live in `runfolder`, with every run file's).
pub use runfolder::{MCAP_FILE, ROSBAG_METADATA_FILE as METADATA_FILE};
/// The MCAP metadata record written when the recording starts.
pub const RUN_METADATA: &str = "fnnpid.run";
/// The MCAP metadata record of the accounting, written at the end.
pub const ACCOUNTING_METADATA: &str = "fnnpid.accounting";
/// Uncompressed bytes per chunk (about 1.7 s of a 1 kHz run).
pub use runfolder::recording::CHUNK_SIZE;
/// The git revision the logger was built from (`FNNPID_GIT_REV` or `git
/// rev-parse HEAD` at build time), or "unknown".
pub const GIT_REVISION: &str = match option_env!("FNNPID_GIT_REV") {
    Some(r) => r,
    None => "unknown",
};

/// The channels, in the order of [`CHANNELS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// `/fnnpid/state`.
    State = 0,
    /// `/fnnpid/command`.
    Command = 1,
    /// `/fnnpid/telemetry`.
    Telemetry = 2,
    /// `/joint_states`.
    JointStates = 3,
    /// `/contact_wrench`.
    ContactWrench = 4,
}

/// Each channel's topic and type: the one table, also `metadata.yaml`'s.
pub use runfolder::recording::rosbag::CHANNELS;

/// What the recording carries besides the samples.
#[derive(Debug, Clone, Default)]
pub struct RecordingInfo {
    /// Entries of the `fnnpid.run` metadata record (contract version, git
    /// revision, scenario, mode, real-time settings...).
    pub metadata: BTreeMap<String, String>,
    /// Attachments written at the start, as `(name, media type, bytes)`.
    pub attachments: Vec<(String, String, Vec<u8>)>,
}

impl RecordingInfo {
    /// The entries every recording has: the contract version and the git
    /// revision; the caller adds the run's.
    pub fn new() -> Self {
        let mut metadata = BTreeMap::new();
        metadata.insert(
            "contract_version".to_string(),
            shared::msg::CONTRACT_VERSION.to_string(),
        );
        metadata.insert("git_revision".to_string(), GIT_REVISION.to_string());
        metadata.insert("clock".to_string(), "CLOCK_MONOTONIC".to_string());
        Self {
            metadata,
            attachments: Vec::new(),
        }
    }
}

/// Per channel: its MCAP id and the messages written (the next sequence).
#[derive(Debug, Clone, Copy, Default)]
struct Chan {
    id: u16,
    count: u64,
}

/// Commands' stamps by tick, for the telemetry's log time.
const STAMPS: usize = 1 << 10;

/// The open `run.mcap` of a run.
pub struct Recording {
    dir: PathBuf,
    path: PathBuf,
    writer: Writer<BufWriter<File>>,
    chans: [Chan; 5],
    buf: Vec<u8>,
    command_stamps: Vec<(u64, u64)>,
    bounds: Option<(u64, u64)>,
    last_time: u64,
    telemetry_time: u64,
    custom: BTreeMap<String, String>,
}

fn mcap_err(path: &Path) -> impl FnOnce(mcap::McapError) -> LoggerError + '_ {
    move |e| LoggerError::Mcap {
        path: path.to_path_buf(),
        source: e,
    }
}

impl Recording {
    /// Creates `dir/run.mcap` with its schemas, channels, `fnnpid.run`
    /// metadata and the attachments of `info`.
    pub fn create(dir: &Path, info: &RecordingInfo) -> Result<Self, LoggerError> {
        let path = dir.join(MCAP_FILE);
        let file = File::create(&path).map_err(|source| LoggerError::Io {
            path: path.clone(),
            source,
        })?;
        let opts = WriteOptions::new()
            .profile("ros2")
            .compression(Some(mcap::Compression::Lz4))
            .chunk_size(Some(CHUNK_SIZE));
        let mut writer = opts
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(mcap_err(&path))?;
        let mut chans = [Chan::default(); 5];
        for (chan, (topic, schema)) in chans.iter_mut().zip(CHANNELS) {
            let sid = writer
                .add_schema(schema.name, "ros2msg", schema.schema.as_bytes())
                .map_err(mcap_err(&path))?;
            let mut meta = BTreeMap::new();
            meta.insert(
                "offered_qos_profiles".to_string(),
                rosbag::QOS_PROFILES.to_string(),
            );
            if let Ok(h) = ros2msg::rihs01::type_hash(&schema) {
                meta.insert("topic_type_hash".to_string(), h);
            }
            chan.id = writer
                .add_channel(sid, topic, "cdr", &meta)
                .map_err(mcap_err(&path))?;
        }
        writer
            .write_metadata(&Metadata {
                name: RUN_METADATA.to_string(),
                metadata: info.metadata.clone(),
            })
            .map_err(mcap_err(&path))?;
        for (name, media_type, data) in &info.attachments {
            writer
                .attach(&Attachment {
                    log_time: 0,
                    create_time: 0,
                    name: name.clone(),
                    media_type: media_type.clone(),
                    data: data.as_slice().into(),
                })
                .map_err(mcap_err(&path))?;
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            path,
            writer,
            chans,
            buf: Vec::with_capacity(512),
            command_stamps: vec![(u64::MAX, 0); STAMPS],
            bounds: None,
            last_time: 0,
            telemetry_time: 0,
            custom: info.metadata.clone(),
        })
    }

    /// Messages written on `c` so far.
    pub fn count(&self, c: Channel) -> u64 {
        self.chans[c as usize].count
    }

    /// Writes `self.buf` as the next message of `c` at `time`.
    fn put(&mut self, c: Channel, time: u64) -> Result<(), LoggerError> {
        let chan = &mut self.chans[c as usize];
        let header = MessageHeader {
            channel_id: chan.id,
            sequence: chan.count as u32,
            log_time: time,
            publish_time: time,
        };
        chan.count += 1;
        self.bounds = Some(
            self.bounds
                .map_or((time, time), |(a, b)| (a.min(time), b.max(time))),
        );
        self.last_time = self.last_time.max(time);
        self.writer
            .write_to_known_channel(&header, &self.buf)
            .map_err(mcap_err(&self.path))
    }

    /// A state: its `PlantState`, `JointState` and `WrenchStamped`.
    pub fn state(&mut self, s: &PlantState) -> Result<(), LoggerError> {
        ros2msg::encode_exact(bytemuck::bytes_of(s), &mut self.buf);
        self.put(Channel::State, s.stamp_ns)?;
        let names = JOINT_NAMES;
        ros2msg::encode_joint_state(
            &ros2msg::JointStateRef {
                stamp: Time::from_ns(s.stamp_ns),
                frame_id: "",
                name: &names,
                position: &s.q,
                velocity: &s.dq,
                effort: &[],
            },
            &mut self.buf,
        );
        self.put(Channel::JointStates, s.stamp_ns)?;
        ros2msg::encode_wrench_stamped(
            Time::from_ns(s.stamp_ns),
            WORLD_FRAME,
            [s.force[0], s.force[1], 0.0],
            [0.0; 3],
            &mut self.buf,
        );
        self.put(Channel::ContactWrench, s.stamp_ns)
    }

    /// A command.
    pub fn command(&mut self, c: &JointCommand) -> Result<(), LoggerError> {
        self.command_stamps[(c.tick as usize) % STAMPS] = (c.tick, c.stamp_ns);
        ros2msg::encode_exact(bytemuck::bytes_of(c), &mut self.buf);
        self.put(Channel::Command, c.stamp_ns)
    }

    /// A telemetry sample of a logged tick.
    pub fn telemetry(&mut self, t: &Telemetry) -> Result<(), LoggerError> {
        let time = match self.command_stamps[(t.tick as usize) % STAMPS] {
            (tick, stamp) if tick == t.tick => stamp,
            _ => self.telemetry_time,
        };
        self.telemetry_time = self.telemetry_time.max(time);
        ros2msg::encode_exact(bytemuck::bytes_of(t), &mut self.buf);
        self.put(Channel::Telemetry, time)
    }

    /// Writes the `fnnpid.accounting` metadata record and the attachments
    /// given (the logger's `log.json`), ends the MCAP and writes
    /// `metadata.yaml` beside it.
    pub fn finish(
        mut self,
        accounting: BTreeMap<String, String>,
        attachments: &[(&str, &str, &[u8])],
    ) -> Result<(), LoggerError> {
        self.custom.extend(accounting.clone());
        self.writer
            .write_metadata(&Metadata {
                name: ACCOUNTING_METADATA.to_string(),
                metadata: accounting,
            })
            .map_err(mcap_err(&self.path))?;
        for (name, media_type, data) in attachments {
            self.writer
                .attach(&Attachment {
                    log_time: self.last_time,
                    create_time: self.last_time,
                    name: name.to_string(),
                    media_type: media_type.to_string(),
                    data: (*data).into(),
                })
                .map_err(mcap_err(&self.path))?;
        }
        let (start, end) = self.bounds.unwrap_or((0, 0));
        let topics: Vec<rosbag::Topic> = CHANNELS
            .iter()
            .zip(&self.chans)
            .map(|((topic, schema), c)| rosbag::Topic {
                name: topic,
                type_name: schema.name,
                type_hash: ros2msg::rihs01::type_hash(schema).unwrap_or_default(),
                count: c.count,
            })
            .collect();
        let meta = rosbag::Metadata {
            file: MCAP_FILE,
            starting_time_ns: start,
            duration_ns: end - start,
            topics,
            custom: std::mem::take(&mut self.custom),
        };
        let yaml = meta.to_yaml();
        // As rosbag2's own MCAP storage does: the bag's metadata in the file,
        // which its reader takes the QoS format version from.
        self.writer
            .write_metadata(&Metadata {
                name: "rosbag2".to_string(),
                metadata: BTreeMap::from([(
                    "serialized_metadata".to_string(),
                    rosbag::inner(&yaml),
                )]),
            })
            .map_err(mcap_err(&self.path))?;
        self.writer.finish().map_err(mcap_err(&self.path))?;
        let path = self.dir.join(METADATA_FILE);
        std::fs::write(&path, yaml).map_err(|source| LoggerError::Io { path, source })
    }
}

#[cfg(test)]
mod tests;
