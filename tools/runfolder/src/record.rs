//! One row of `ticks.csv`: what both the in-process simulation and the logger
//! record for every tick, so the two run folders can be compared value by value.

use crate::csv::{push_f64, push_int};

/// The columns of `ticks.csv`, in order.
pub const COLUMNS: &[&str] = &[
    "tick",
    "t",
    "q1",
    "q2",
    "dq1",
    "dq2",
    "x",
    "y",
    "x_ref",
    "y_ref",
    "x_cmd",
    "y_cmd",
    "f_n",
    "f_ref",
    "tau1",
    "tau2",
    "kp",
    "ki",
    "kd",
    "kp_f",
    "ki_f",
    "kd_f",
    "penetration",
];

/// Everything recorded of one tick. Every f64 is written with its shortest
/// round-trip digits ([`push_f64`]), so parsing the CSV gives back the same
/// bits.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickRecord {
    /// Tick number.
    pub tick: u64,
    /// Sample time (s).
    pub t: f64,
    /// Joint angles (rad).
    pub q: [f64; 2],
    /// Joint velocities (rad/s).
    pub dq: [f64; 2],
    /// End-effector position (m).
    pub x: [f64; 2],
    /// Nominal reference (m).
    pub x_ref: [f64; 2],
    /// Force-adjusted reference (m).
    pub x_cmd: [f64; 2],
    /// Measured normal force (N).
    pub f_n: f64,
    /// Force set-point (N).
    pub f_ref: f64,
    /// Commanded torques (N·m).
    pub tau: [f64; 2],
    /// Position gains [kp, ki, kd].
    pub gains_position: [f64; 3],
    /// Force gains [kp, ki, kd].
    pub gains_force: [f64; 3],
    /// True penetration (m).
    pub penetration: f64,
}

impl TickRecord {
    /// The header line (no newline).
    pub fn header() -> String {
        COLUMNS.join(",")
    }

    /// Appends this record as one CSV line (with newline) to `out`.
    pub fn write_csv(&self, out: &mut String) {
        push_int(out, self.tick);
        let fields = [
            self.t,
            self.q[0],
            self.q[1],
            self.dq[0],
            self.dq[1],
            self.x[0],
            self.x[1],
            self.x_ref[0],
            self.x_ref[1],
            self.x_cmd[0],
            self.x_cmd[1],
            self.f_n,
            self.f_ref,
            self.tau[0],
            self.tau[1],
            self.gains_position[0],
            self.gains_position[1],
            self.gains_position[2],
            self.gains_force[0],
            self.gains_force[1],
            self.gains_force[2],
            self.penetration,
        ];
        for v in fields {
            out.push(',');
            push_f64(out, v);
        }
        out.push('\n');
    }
}
