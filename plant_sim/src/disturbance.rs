//! The disturbance schedule: steps of force on the end-effector or torque on the
//! joints, each active on `[start_s, end_s)`.
//!
//! Evaluated at every RK4 stage time, so a step that starts inside a control
//! period acts from the first stage at or after its start.

use nalgebra::{Matrix2, Vector2};
use shared::scenario::{Disturbance, DisturbanceKind};

/// One step, in the form the integrator evaluates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// What is pushed.
    pub kind: DisturbanceKind,
    /// Force (N, world frame, on the end-effector) or joint torques (N·m).
    pub value: Vector2<f64>,
    /// Start time (s), inclusive.
    pub start_s: f64,
    /// End time (s), exclusive; +∞ when the step lasts to the end.
    pub end_s: f64,
}

/// The whole schedule. Built once (allocates); evaluating it allocates nothing.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Schedule {
    steps: Vec<Step>,
}

/// The disturbances acting at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Active {
    /// Sum of end-effector forces (N, world frame).
    pub ee_force: Vector2<f64>,
    /// Sum of joint torques (N·m).
    pub joint_torque: Vector2<f64>,
}

impl Schedule {
    /// Builds the schedule from the scenario's `[[disturbance]]` entries.
    pub fn new(list: &[Disturbance]) -> Schedule {
        Schedule {
            steps: list
                .iter()
                .map(|d| Step {
                    kind: d.kind,
                    value: Vector2::new(d.value[0], d.value[1]),
                    start_s: d.start_s,
                    end_s: d.end_s.unwrap_or(f64::INFINITY),
                })
                .collect(),
        }
    }

    /// The steps, in file order.
    pub fn steps(&self) -> &[Step] {
        &self.steps
    }

    /// The disturbances active at time `t`.
    pub fn at(&self, t: f64) -> Active {
        let mut a = Active {
            ee_force: Vector2::zeros(),
            joint_torque: Vector2::zeros(),
        };
        for s in self.steps.iter().filter(|s| t >= s.start_s && t < s.end_s) {
            match s.kind {
                DisturbanceKind::EeForce => a.ee_force += s.value,
                DisturbanceKind::JointTorque => a.joint_torque += s.value,
            }
        }
        a
    }

    /// Generalised joint torque of the disturbances at `t` for Jacobian `j`:
    /// `τ_dist = Jᵀ·F_ee + τ_joint`.
    pub fn torque(&self, t: f64, j: &Matrix2<f64>) -> Vector2<f64> {
        if self.steps.is_empty() {
            return Vector2::zeros();
        }
        let a = self.at(t);
        j.transpose() * a.ee_force + a.joint_torque
    }
}
