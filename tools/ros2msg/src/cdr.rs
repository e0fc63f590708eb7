//! CDR encoding (XCDR1 / plain CDR, little-endian): what ROS 2's `cdr`
//! serialization format and MCAP's `cdr` message encoding are.
//!
//! A message is the encapsulation header `00 01 00 00` (CDR_LE) followed by
//! its fields in order, each primitive aligned to its own size counted from
//! the byte after the header; a fixed array is its elements; a sequence is a
//! `u32` count then its elements; a string is a `u32` length counting its
//! NUL, its bytes, and the NUL. Every encoder clears `out` and writes one
//! whole message into it: reusing one `Vec` allocates nothing once it has
//! grown to the largest message.

/// The encapsulation header of a little-endian plain-CDR message.
pub const HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A `builtin_interfaces/msg/Time`: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds past `sec`, below 1e9.
    pub nanosec: u32,
}

impl Time {
    /// The time `ns` nanoseconds after the clock's zero (seconds saturate at
    /// `i32::MAX`, some 68 years).
    pub fn from_ns(ns: u64) -> Self {
        Self {
            sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// Writes CDR primitives into a message buffer that starts with [`HEADER`].
struct Writer<'a> {
    out: &'a mut Vec<u8>,
}

impl<'a> Writer<'a> {
    fn start(out: &'a mut Vec<u8>) -> Self {
        out.clear();
        out.extend_from_slice(&HEADER);
        Self { out }
    }

    /// Pads with zeros to a multiple of `n` counted after the header.
    fn align(&mut self, n: usize) {
        let body = self.out.len() - HEADER.len();
        let pad = (n - body % n) % n;
        self.out.resize(self.out.len() + pad, 0);
    }

    fn u32(&mut self, v: u32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }

    fn i32(&mut self, v: i32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }

    fn f64(&mut self, v: f64) {
        self.align(8);
        self.out.extend_from_slice(&v.to_le_bytes());
    }

    fn len(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }

    fn string(&mut self, s: &str) {
        self.len(s.len() + 1);
        self.out.extend_from_slice(s.as_bytes());
        self.out.push(0);
    }

    fn f64_seq(&mut self, v: &[f64]) {
        self.len(v.len());
        for x in v {
            self.f64(*x);
        }
    }

    /// A `std_msgs/msg/Header`.
    fn header(&mut self, stamp: Time, frame_id: &str) {
        self.i32(stamp.sec);
        self.u32(stamp.nanosec);
        self.string(frame_id);
    }
}

/// Encodes a message whose `#[repr(C)]` bytes already are its CDR body
/// (`PlantState`, `JointCommand`, `Telemetry`: `as_bytes()` of one, on a
/// little-endian host; docs/RECORDINGS.md "CDR" says why): the header,
/// then `body`.
pub fn encode_exact(body: &[u8], out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&HEADER);
    out.extend_from_slice(body);
}

/// The fields of a `sensor_msgs/msg/JointState`, borrowed.
#[derive(Debug, Clone, Copy)]
pub struct JointStateRef<'a> {
    /// Header stamp.
    pub stamp: Time,
    /// Header frame.
    pub frame_id: &'a str,
    /// Joint names.
    pub name: &'a [&'a str],
    /// Joint positions (rad).
    pub position: &'a [f64],
    /// Joint velocities (rad/s).
    pub velocity: &'a [f64],
    /// Joint efforts (N·m).
    pub effort: &'a [f64],
}

/// Encodes a `sensor_msgs/msg/JointState` into `out`.
pub fn encode_joint_state(js: &JointStateRef<'_>, out: &mut Vec<u8>) {
    let mut w = Writer::start(out);
    w.header(js.stamp, js.frame_id);
    w.len(js.name.len());
    for n in js.name {
        w.string(n);
    }
    w.f64_seq(js.position);
    w.f64_seq(js.velocity);
    w.f64_seq(js.effort);
}

/// Encodes a `geometry_msgs/msg/WrenchStamped` (force N, torque N·m) into `out`.
pub fn encode_wrench_stamped(
    stamp: Time,
    frame_id: &str,
    force: [f64; 3],
    torque: [f64; 3],
    out: &mut Vec<u8>,
) {
    let mut w = Writer::start(out);
    w.header(stamp, frame_id);
    for x in force.iter().chain(&torque) {
        w.f64(*x);
    }
}

#[cfg(test)]
mod tests;
