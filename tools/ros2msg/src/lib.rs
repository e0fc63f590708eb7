//! The ROS 2 form of the fnnpid contract, without any transport.
//!
//! * [`schema`] holds the `.msg` texts of package `fnnpid_msgs` (`msg/*.msg`)
//!   and of the standard types used (`msg/std/`), and each type's full
//!   `ros2msg` schema (its text followed by its dependencies, each after a
//!   `====` line and `MSG: pkg/Type`), as MCAP and rosbag2 carry it.
//! * [`cdr`] is CDR (XCDR1, little-endian, encapsulation `00 01 00 00`)
//!   encoding into a caller's reused `Vec<u8>` (no allocation once it has
//!   grown): our messages ([`cdr::encode_exact`]: the header followed by the
//!   message's own bytes, see docs/RECORDINGS.md "CDR"), and
//!   `sensor_msgs/msg/JointState` and `geometry_msgs/msg/WrenchStamped`.
//! * [`topics`] has the topic names of a recording.

pub mod cdr;
pub mod rihs01;
pub mod schema;

pub use cdr::{encode_exact, encode_joint_state, encode_wrench_stamped, JointStateRef, Time};
pub use schema::{Schema, JOINT_COMMAND, JOINT_STATE, PLANT_STATE, TELEMETRY, WRENCH_STAMPED};

/// The topic names of a recording (`run.mcap`, `metadata.yaml`).
pub mod topics {
    /// `fnnpid_msgs/msg/PlantState`, one per state sample.
    pub const STATE: &str = "/fnnpid/state";
    /// `fnnpid_msgs/msg/JointCommand`, one per command sample.
    pub const COMMAND: &str = "/fnnpid/command";
    /// `fnnpid_msgs/msg/Telemetry`, one per logged tick.
    pub const TELEMETRY: &str = "/fnnpid/telemetry";
    /// `sensor_msgs/msg/JointState` of the arm's two joints.
    pub const JOINT_STATES: &str = "/joint_states";
    /// `geometry_msgs/msg/WrenchStamped`: the measured contact force.
    pub const CONTACT_WRENCH: &str = "/contact_wrench";
}

/// The arm's joint names in a `JointState`.
pub const JOINT_NAMES: [&str; 2] = ["joint1", "joint2"];

/// The frame of the contact wrench (and of every world-frame quantity).
pub const WORLD_FRAME: &str = "world";
