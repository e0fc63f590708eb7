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
    "applied_age",
    "delay_measured",
    "delay_used",
];

/// `applied_age` of a state that reported no command applied.
pub const NOT_REPORTED: f64 = -1.0;

/// The columns a `ticks.csv` written before contract v2 lacks: read as NaN
/// when missing ([`crate::read_ticks`]).
pub const DELAY_COLUMNS: &[&str] = &["applied_age", "delay_measured", "delay_used"];

/// Everything recorded of one tick. Every f64 is written with its shortest
/// round-trip digits ([`push_f64`]), so parsing the CSV gives back the same
/// bits.
#[derive(Debug, Clone, Copy, PartialEq)]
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
    /// The state's `applied_age` (periods): the age of the command the
    /// device applied over the period that produced it; −1 when the state
    /// reported none ([`NOT_REPORTED`]); NaN when there is no state (lost)
    /// or the folder predates the column.
    pub applied_age: f64,
    /// The controller's telemetry `delay_measured` (periods; NaN in a
    /// folder that predates it).
    pub delay_measured: f64,
    /// The controller's telemetry `delay_used` (periods; NaN in a folder
    /// that predates it).
    pub delay_used: f64,
}

impl Default for TickRecord {
    /// Every value 0, but the delay columns NaN (unknown).
    fn default() -> Self {
        Self {
            tick: 0,
            t: 0.0,
            q: [0.0; 2],
            dq: [0.0; 2],
            x: [0.0; 2],
            x_ref: [0.0; 2],
            x_cmd: [0.0; 2],
            f_n: 0.0,
            f_ref: 0.0,
            tau: [0.0; 2],
            gains_position: [0.0; 3],
            gains_force: [0.0; 3],
            penetration: 0.0,
            applied_age: f64::NAN,
            delay_measured: f64::NAN,
            delay_used: f64::NAN,
        }
    }
}

impl TickRecord {
    /// The `applied_age` cell of a state that reports `applied` (−1: none).
    pub fn applied_cell(applied: Option<u32>) -> f64 {
        applied.map_or(NOT_REPORTED, f64::from)
    }

    /// The state's `applied_age` as the state carried it: `None` when it
    /// reported none (or is unknown).
    pub fn applied(&self) -> Option<u32> {
        (self.applied_age.is_finite() && self.applied_age >= 0.0)
            .then(|| self.applied_age.min(f64::from(u32::MAX)) as u32)
    }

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
            self.applied_age,
            self.delay_measured,
            self.delay_used,
        ];
        for v in fields {
            out.push(',');
            push_f64(out, v);
        }
        out.push('\n');
    }
}
