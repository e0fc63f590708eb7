//! The `[trajectory]` table: the end-effector reference the controller
//! follows (none, hold, or a minimum-jerk line), checked against the arm's
//! reach and the run's length.

use serde::{Deserialize, Serialize};

use super::{ArmParams, Timing, Validator};

/// How the reference moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrajectoryKind {
    /// No reference (passive runs).
    None,
    /// Hold `start` for the whole run.
    Hold,
    /// From `start` to `end` along a straight line between `t_start_s` and
    /// `t_end_s` with a quintic (minimum-jerk) time law; holds before and after.
    Line,
}

/// The end-effector reference, world frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectorySpec {
    /// Shape of the reference.
    pub kind: TrajectoryKind,
    /// First point (m).
    #[serde(default, deserialize_with = "super::fixed::exact")]
    pub start: [f64; 2],
    /// Last point (m), for `line`.
    #[serde(default, deserialize_with = "super::fixed::exact")]
    pub end: [f64; 2],
    /// When the motion starts (s).
    #[serde(default)]
    pub t_start_s: f64,
    /// When the motion ends (s).
    #[serde(default)]
    pub t_end_s: f64,
}

impl TrajectorySpec {
    pub(super) fn validate(&self, v: &mut Validator, arm: &ArmParams, timing: &Timing) {
        if self.kind == TrajectoryKind::None {
            return;
        }
        let (r_in, r_out) = arm.reach();
        let mut point = |key: &str, p: [f64; 2]| {
            if v.finite_all(key, &p) {
                let r = p[0].hypot(p[1]);
                v.check(
                    r > r_in + 1e-6 && r < r_out - 1e-6,
                    key,
                    format!("{p:?} (distance {r:.4} m from joint 1)"),
                    &format!(
                        "must be strictly inside the reachable annulus {r_in} m < r < {r_out} m"
                    ),
                );
            }
        };
        point("trajectory.start", self.start);
        if self.kind == TrajectoryKind::Line {
            point("trajectory.end", self.end);
            if v.non_negative("trajectory.t_start_s", self.t_start_s, "s")
                && v.finite("trajectory.t_end_s", self.t_end_s)
            {
                v.check(
                    self.t_end_s > self.t_start_s,
                    "trajectory.t_end_s",
                    self.t_end_s,
                    "must be > trajectory.t_start_s",
                );
                v.check(
                    self.t_start_s <= timing.duration_s,
                    "trajectory.t_start_s",
                    self.t_start_s,
                    "must be <= timing.duration_s",
                );
            }
        }
    }
}
