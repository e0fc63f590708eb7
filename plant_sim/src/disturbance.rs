//! The disturbance schedule: steps of force on the end-effector or torque on the
//! joints, each active on `[start_s, end_s)`.
//!
//! The integrator samples the schedule once per RK4 substep, at its midpoint
//! (see [`crate::integrator::Dynamics::rk4_step`]): an edge snaps to the nearest
//! substep boundary, and one lying on a boundary is exact.

use nalgebra::Vector2;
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
#[derive(Debug, Clone, Copy, PartialEq, Default)]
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
        let mut a = Active::default();
        for s in self.steps.iter().filter(|s| t >= s.start_s && t < s.end_s) {
            match s.kind {
                DisturbanceKind::EeForce => a.ee_force += s.value,
                DisturbanceKind::JointTorque => a.joint_torque += s.value,
            }
        }
        a
    }
}
