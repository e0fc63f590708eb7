//! The control side: PID, fuzzy PID and FNN-PID laws, the reference trajectory,
//! and (in the process) the real-time loop.
//!
//! [`Controller`] is the pure part: one [`Controller::step`] per tick turns an
//! [`Observation`] into joint torques, allocates nothing and is deterministic.
//! The `controller` process (`src/main.rs`) only moves messages and keeps time.
#![deny(missing_docs)]

pub mod law;
pub mod trajectory;

use nalgebra::Vector2;
use shared::scenario::ControllerKind;
use shared::Scenario;

/// What the controller sees at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Tick number of the sample.
    pub tick: u64,
    /// Sample time (s).
    pub t: f64,
    /// Joint angles (rad).
    pub q: Vector2<f64>,
    /// Joint velocities (rad/s).
    pub dq: Vector2<f64>,
    /// Measured normal contact force (N).
    pub f_n: f64,
}

/// The gains in use at one tick, per channel: `[kp, ki, kd]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Gains {
    /// Trajectory (position) channel.
    pub position: [f64; 3],
    /// Constant-force channel.
    pub force: [f64; 3],
}

/// What one tick produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Joint torques (N·m), saturated to the configured limit.
    pub tau: Vector2<f64>,
    /// Nominal end-effector reference (m).
    pub x_ref: Vector2<f64>,
    /// Force-adjusted reference actually tracked (m).
    pub x_cmd: Vector2<f64>,
    /// Force set-point (N).
    pub f_ref: f64,
    /// Gains in use.
    pub gains: Gains,
    /// The torque was saturated this tick.
    pub saturated: bool,
}

/// Why a controller could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// A parameter combination the law cannot run with.
    #[error("controller cannot be built: {0}")]
    Config(String),
}

/// A control law with its trajectory, ready to step.
pub struct Controller {
    _private: (),
}

impl Controller {
    /// Builds the law `kind` (overriding the scenario's) for a scenario.
    pub fn new(_scenario: &Scenario, _kind: ControllerKind) -> Result<Self, ControllerError> {
        todo!("controller work")
    }

    /// One control tick. Allocates nothing, locks nothing.
    pub fn step(&mut self, _obs: &Observation) -> ControlOutput {
        todo!("controller work")
    }

    /// The command to send when the loop must stop safely (zero torque).
    pub fn safe_output(&self) -> ControlOutput {
        todo!("controller work")
    }
}
