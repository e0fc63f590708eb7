//! The plant: the paper's two-link planar manipulator in contact with a surface.
//!
//! A pure model first ([`model`], [`contact`], [`integrator`], [`sensor`],
//! [`disturbance`]), wrapped by [`Plant`], which advances one control period per
//! command. No IPC and no clock here: the `plant_sim` process (`src/main.rs`)
//! and the in-process simulation (`fnnpid sim`) both drive this same `Plant`,
//! which is what makes a lockstep run equal the in-process run bit for bit.
#![deny(missing_docs)]

use nalgebra::Vector2;
use shared::Scenario;

/// One measurement of the plant, taken at the start of a control tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantSample {
    /// Control tick this sample opens (0 at t = 0).
    pub tick: u64,
    /// Simulated time (s) = tick · period.
    pub t: f64,
    /// Joint angles (rad).
    pub q: Vector2<f64>,
    /// Joint velocities (rad/s).
    pub dq: Vector2<f64>,
    /// End-effector position (m), world frame.
    pub ee: Vector2<f64>,
    /// End-effector velocity (m/s), world frame.
    pub ee_vel: Vector2<f64>,
    /// Measured contact force on the end-effector (N, world frame, from the
    /// surface onto the arm), noise included, clipped to the sensor range.
    pub force: Vector2<f64>,
    /// Measured normal contact force (N, >= 0 when pressing): `force · n`.
    pub f_n: f64,
    /// True penetration depth (m, > 0 in contact). Not measured on hardware.
    pub penetration: f64,
    /// The sensor reading was clipped to its range.
    pub force_clipped: bool,
}

/// The simulated arm, surface, sensor and disturbances of one scenario.
pub struct Plant {
    _private: (),
}

impl Plant {
    /// Builds the plant in the scenario's initial state (tick 0).
    pub fn new(_scenario: &Scenario) -> Self {
        todo!("plant work")
    }

    /// The measurement at the current tick (the same value until the next `step`).
    pub fn sample(&self) -> PlantSample {
        todo!("plant work")
    }

    /// Integrates one control period with joint torques `tau` held constant,
    /// then takes the next measurement. Allocates nothing.
    pub fn step(&mut self, _tau: Vector2<f64>) {
        todo!("plant work")
    }
}
