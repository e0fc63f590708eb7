//! The plant: the paper's two-link planar manipulator in contact with a surface.
//!
//! A pure model first ([`model`], re-exported from the `arm` crate, [`contact`], [`integrator`], [`sensor`],
//! [`disturbance`]), wrapped by [`Plant`], which advances one control period per
//! command. No IPC and no clock here: the `plant_sim` process (`src/main.rs`)
//! and the in-process simulation (`fnnpid sim`) both drive this same `Plant`,
//! which is what makes a lockstep run equal the in-process run bit for bit.
//!
//! Convention: θ1 from +x, θ2 relative to link 1, gravity along −y, joint 1 at
//! the origin; `M q̈ + C + G = τ − Jᵀ h_e + τ_dist − B q̇`, h_e the force the
//! end-effector exerts on the surface. Every equation, the errata of the paper
//! and the integrator's step choice are in docs/MODEL.md.
#![deny(missing_docs)]

pub mod contact;
pub mod disturbance;
pub mod integrator;
pub mod sensor;

/// The arm model (kinematics and dynamics), from its own crate [`arm`], which
/// the controller uses too.
pub use arm as model;

use nalgebra::Vector2;
use shared::msg::{state_flags, PlantState};
use shared::scenario::MAX_COMMAND_DELAY;
use shared::Scenario;

pub use integrator::{Dynamics, State};
use sensor::Sensor;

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
    /// True penetration depth (m, > 0 in contact; on the free side, minus the
    /// distance to the surface; 0 when the surface is disabled). Not measured
    /// on hardware.
    pub penetration: f64,
    /// The sensor reading was clipped to its range.
    pub force_clipped: bool,
    /// The tick of the command applied over the period that produced this
    /// sample (`None`: no command: tick 0, the zero torque of a command
    /// delay's first periods, or the device's safe torque).
    pub applied_tick: Option<u64>,
}

impl PlantSample {
    /// The age of the command applied over the period that produced this
    /// sample (`tick` minus its tick, periods): the state's `applied_age`.
    pub fn applied_age(&self) -> Option<u32> {
        self.applied_tick
            .map(|a| u32::try_from(self.tick.saturating_sub(a)).unwrap_or(u32::MAX))
    }

    /// The contract's state message of this sample, stamped `stamp_ns`, with
    /// `flags`, `FORCE_CLIPPED` when the reading was clipped and
    /// `APPLIED_REPORTED` with `applied_age` when a command was applied.
    pub fn to_state(&self, stamp_ns: u64, flags: u32) -> PlantState {
        let clipped = if self.force_clipped {
            state_flags::FORCE_CLIPPED
        } else {
            0
        };
        let (reported, applied_age) = match self.applied_age() {
            Some(age) => (state_flags::APPLIED_REPORTED, age),
            None => (0, 0),
        };
        PlantState {
            tick: self.tick,
            stamp_ns,
            t: self.t,
            q: [self.q.x, self.q.y],
            dq: [self.dq.x, self.dq.y],
            ee: [self.ee.x, self.ee.y],
            ee_vel: [self.ee_vel.x, self.ee_vel.y],
            force: [self.force.x, self.force.y],
            f_n: self.f_n,
            penetration: self.penetration,
            flags: flags | clipped | reported,
            applied_age,
        }
    }
}

/// The simulated arm, surface, sensor and disturbances of one scenario.
#[derive(Debug, Clone)]
pub struct Plant {
    dynamics: Dynamics,
    sensor: Sensor,
    state: State,
    tick: u64,
    period: f64,
    substeps: u32,
    dt: f64,
    sample: PlantSample,
    /// Commands waiting to be applied (`device.command_delay_periods`), each
    /// with the tick of the command it is, oldest at `delay_head`; a fixed
    /// ring, so `step` allocates nothing.
    delayed: [(Vector2<f64>, Option<u64>); MAX_COMMAND_DELAY as usize],
    delay: usize,
    delay_head: usize,
}

impl Plant {
    /// Builds the plant in the scenario's initial state (tick 0).
    pub fn new(scenario: &Scenario) -> Self {
        let dynamics = Dynamics {
            arm: model::Arm::new(&scenario.arm),
            surface: contact::Surface::new(&scenario.surface),
            disturbances: disturbance::Schedule::new(&scenario.disturbances),
        };
        let state = State {
            q: Vector2::from(scenario.initial.q),
            dq: Vector2::from(scenario.initial.dq),
        };
        let period = scenario.timing.period_s;
        let substeps = scenario.timing.substeps.max(1);
        let mut plant = Plant {
            dynamics,
            sensor: Sensor::new(&scenario.sensor),
            state,
            tick: 0,
            period,
            substeps,
            dt: period / f64::from(substeps),
            sample: PlantSample {
                tick: 0,
                t: 0.0,
                q: state.q,
                dq: state.dq,
                ee: Vector2::zeros(),
                ee_vel: Vector2::zeros(),
                force: Vector2::zeros(),
                f_n: 0.0,
                penetration: 0.0,
                force_clipped: false,
                applied_tick: None,
            },
            delayed: [(Vector2::zeros(), None); MAX_COMMAND_DELAY as usize],
            delay: (scenario.device.command_delay_periods as usize).min(MAX_COMMAND_DELAY as usize),
            delay_head: 0,
        };
        plant.sample = plant.measure();
        plant
    }

    /// The measurement at the current tick (the same value until the next `step`).
    pub fn sample(&self) -> PlantSample {
        self.sample
    }

    /// [`step_command`](Self::step_command) with `tau` the command answering
    /// the current tick (what a controller computes from this sample).
    pub fn step(&mut self, tau: Vector2<f64>) {
        self.step_command(tau, Some(self.tick));
    }

    /// Integrates one control period with joint torques `tau` held constant,
    /// then takes the next measurement. `command` is the tick of the command
    /// `tau` is (`None`: no command, the device's own safe torque); the next
    /// sample reports the command applied over the period
    /// ([`PlantSample::applied_tick`]). Allocates nothing. With
    /// `device.command_delay_periods = d > 0` the torque held is the one
    /// passed `d` steps earlier (zero, and no command, for the first `d`
    /// steps) and `tau` waits its turn: a command answering tick k is first
    /// applied in the sample of tick k + 1 + d.
    pub fn step_command(&mut self, tau: Vector2<f64>, command: Option<u64>) {
        let (tau, applied) = if self.delay == 0 {
            (tau, command)
        } else {
            let out = self.delayed[self.delay_head];
            self.delayed[self.delay_head] = (tau, command);
            self.delay_head = (self.delay_head + 1) % self.delay;
            out
        };
        let t0 = self.time();
        let mut x = self.state;
        for i in 0..self.substeps {
            let t = t0 + f64::from(i) * self.dt;
            x = self.dynamics.rk4_step(t, self.dt, &x, &tau);
        }
        self.state = x;
        self.tick += 1;
        self.sample = self.measure();
        self.sample.applied_tick = applied;
    }

    /// The current control tick (0 before the first `step`).
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Simulated time of the current tick, `tick · period` (s).
    pub fn time(&self) -> f64 {
        self.tick as f64 * self.period
    }

    /// The true joint state.
    pub fn state(&self) -> State {
        self.state
    }

    /// Replaces the joint state at the current tick and re-measures (the new
    /// sample draws sensor noise like any other).
    pub fn set_state(&mut self, state: State) {
        let applied = self.sample.applied_tick;
        self.state = state;
        self.sample = self.measure();
        self.sample.applied_tick = applied;
    }

    /// The model the plant integrates.
    pub fn dynamics(&self) -> &Dynamics {
        &self.dynamics
    }

    /// Integration step (s): period / substeps.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Total mechanical energy: kinetic + gravitational + contact spring (J).
    /// Constant in a passive run without damping or friction.
    pub fn energy(&self) -> f64 {
        let arm = &self.dynamics.arm;
        let (q, dq) = (&self.state.q, &self.state.dq);
        arm.kinetic_energy(q, dq)
            + arm.potential_energy(q)
            + self.dynamics.surface.spring_energy(&arm.fk(q))
    }

    /// Whether the state is still finite (a NaN torque or a diverging run makes
    /// it not; the plant never panics on either).
    pub fn is_finite(&self) -> bool {
        self.state.is_finite()
    }

    fn measure(&mut self) -> PlantSample {
        let arm = &self.dynamics.arm;
        let State { q, dq } = self.state;
        let ee = arm.fk(&q);
        let ee_vel = arm.ee_velocity(&q, &dq);
        let contact = self.dynamics.surface.force(&ee, &ee_vel);
        let reading = self.sensor.measure(&contact.force);
        PlantSample {
            tick: self.tick,
            t: self.time(),
            q,
            dq,
            ee,
            ee_vel,
            force: reading.force,
            f_n: reading.force.dot(&self.dynamics.surface.normal),
            penetration: self.dynamics.surface.penetration(&ee),
            force_clipped: reading.clipped,
            applied_tick: None,
        }
    }
}
