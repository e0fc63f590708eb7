//! `metadata.yaml`: what makes the run folder a rosbag2 directory (format
//! version 8, storage `mcap`), readable by `ros2 bag info` / `ros2 bag play`
//! (Humble and later) and by the Python `rosbags` package. The logger writes
//! it at the end of a run; [`super::salvage`] for a recording the logger did
//! not finish.

use std::collections::BTreeMap;
use std::fmt::Write;

use ros2msg::{topics, Schema};

/// The topics a recording of the bench has, with their types: the logger's
/// channels, and what a recovered recording's topics are looked up in.
pub const CHANNELS: [(&str, Schema); 5] = [
    (topics::STATE, ros2msg::PLANT_STATE),
    (topics::COMMAND, ros2msg::JOINT_COMMAND),
    (topics::TELEMETRY, ros2msg::TELEMETRY),
    (topics::JOINT_STATES, ros2msg::JOINT_STATE),
    (topics::CONTACT_WRENCH, ros2msg::WRENCH_STAMPED),
];

/// The name of the MCAP metadata record holding the bag's metadata
/// ([`inner`]), as rosbag2's own MCAP storage writes it.
pub const RECORD: &str = "rosbag2";

/// The QoS profile every topic is offered with, as rosbag2 (format 8)
/// serializes it: reliable, volatile, keep-last 10, automatic liveliness,
/// no deadline, lifespan or lease (Humble's "infinite").
pub const QOS_PROFILES: &str = "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  \
deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    \
nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    \
nsec: 854775807\n  avoid_ros_namespace_conventions: false";

/// One topic of the bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topic {
    /// Its name.
    pub name: &'static str,
    /// `pkg/msg/Type`.
    pub type_name: &'static str,
    /// Its RIHS01 type hash ("" if unknown).
    pub type_hash: String,
    /// Messages recorded.
    pub count: u64,
}

/// The contents of `metadata.yaml`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Metadata {
    /// The one storage file (`run.mcap`), relative to the folder.
    pub file: &'static str,
    /// The earliest log time (ns; CLOCK_MONOTONIC for our runs).
    pub starting_time_ns: u64,
    /// Latest minus earliest log time (ns).
    pub duration_ns: u64,
    /// The topics with their counts.
    pub topics: Vec<Topic>,
    /// `custom_data` (string to string).
    pub custom: BTreeMap<String, String>,
}

/// The bag information of a `metadata.yaml` text without its top key
/// (`rosbag2_bagfile_information:`, each line two spaces less): the
/// `serialized_metadata` of rosbag2's `rosbag2` MCAP metadata record.
pub fn inner(yaml: &str) -> String {
    let mut out = String::with_capacity(yaml.len());
    for line in yaml.lines().skip(1) {
        out.push_str(line.strip_prefix("  ").unwrap_or(line));
        out.push('\n');
    }
    out
}

/// The `metadata.yaml` text of the bag information `inner` (what [`inner`]
/// took it from).
pub fn outer(inner: &str) -> String {
    let mut out = String::with_capacity(inner.len() + 64);
    out.push_str("rosbag2_bagfile_information:\n");
    for line in inner.lines() {
        out.push_str("  ");
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// `s` as a YAML double-quoted scalar.
fn quoted(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c if c.is_control() => {
                let _ = write!(out, "\\x{:02x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

impl Metadata {
    /// All messages.
    pub fn message_count(&self) -> u64 {
        self.topics.iter().map(|t| t.count).sum()
    }

    /// The YAML text of `metadata.yaml`.
    pub fn to_yaml(&self) -> String {
        let mut y = String::with_capacity(4096);
        let n = self.message_count();
        let (start, dur) = (self.starting_time_ns, self.duration_ns);
        let _ = write!(
            y,
            "rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: mcap\n  \
             duration:\n    nanoseconds: {dur}\n  starting_time:\n    \
             nanoseconds_since_epoch: {start}\n  message_count: {n}\n  \
             topics_with_message_count:\n"
        );
        for t in &self.topics {
            let _ = write!(
                y,
                "    - topic_metadata:\n        name: {}\n        type: {}\n        \
                 serialization_format: cdr\n        offered_qos_profiles: {}\n        \
                 type_description_hash: {}\n      message_count: {}\n",
                quoted(t.name),
                quoted(t.type_name),
                quoted(QOS_PROFILES),
                quoted(&t.type_hash),
                t.count
            );
        }
        let _ = write!(
            y,
            "  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    \
             - {f}\n  files:\n    - path: {f}\n      starting_time:\n        \
             nanoseconds_since_epoch: {start}\n      duration:\n        nanoseconds: {dur}\n      \
             message_count: {n}\n",
            f = quoted(self.file)
        );
        if self.custom.is_empty() {
            y.push_str("  custom_data: ~\n");
        } else {
            y.push_str("  custom_data:\n");
            for (k, v) in &self.custom {
                let _ = writeln!(y, "    {}: {}", quoted(k), quoted(v));
            }
        }
        y.push_str("  ros_distro: \"\"\n");
        y
    }
}

impl Topic {
    /// The topic `name` of [`CHANNELS`] with `count` messages; `None` for a
    /// topic the bench does not record.
    pub fn known(name: &str, count: u64) -> Option<Topic> {
        CHANNELS
            .iter()
            .find(|(topic, _)| *topic == name)
            .map(|(topic, schema)| Topic {
                name: topic,
                type_name: schema.name,
                type_hash: ros2msg::rihs01::type_hash(schema).unwrap_or_default(),
                count,
            })
    }
}
