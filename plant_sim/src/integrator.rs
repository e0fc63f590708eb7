//! Fixed-step classical Runge–Kutta (RK4) of the arm in contact.
//!
//! The state is x = (q, q̇). Its derivative at time t under held motor torque τ:
//!
//! ```text
//! q̈ = M⁻¹(q)·(τ + Jᵀ(q)·(F_c(p, v) + F_d(t)) + τ_d(t) − C(q, q̇) − G(q) − B·q̇)
//! ```
//!
//! with F_c = −h_e the surface force on the end-effector (see [`crate::contact`]),
//! F_d and τ_d the scheduled end-effector force and joint torque disturbances.
//! One substep costs four derivative evaluations and allocates nothing.

use nalgebra::Vector2;

use crate::contact::{ContactForce, Surface};
use crate::disturbance::{Active, Schedule};
use crate::model::Arm;

/// Joint state (q, q̇).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Joint angles (rad).
    pub q: Vector2<f64>,
    /// Joint velocities (rad/s).
    pub dq: Vector2<f64>,
}

/// Everything the right-hand side depends on besides the state and τ.
#[derive(Debug, Clone, PartialEq)]
pub struct Dynamics {
    /// The arm.
    pub arm: Arm,
    /// The contact surface.
    pub surface: Surface,
    /// External disturbances.
    pub disturbances: Schedule,
}

impl Dynamics {
    /// Contact force on the end-effector in state `x`.
    pub fn contact(&self, x: &State) -> ContactForce {
        let p = self.arm.fk(&x.q);
        let v = self.arm.ee_velocity(&x.q, &x.dq);
        self.surface.force(&p, &v)
    }

    /// Joint accelerations in state `x` under motor torque `tau` and the
    /// disturbances `dist`.
    pub fn acceleration(&self, x: &State, tau: &Vector2<f64>, dist: &Active) -> Vector2<f64> {
        let j = self.arm.jacobian(&x.q);
        let p = self.arm.fk(&x.q);
        let v = j * x.dq;
        let f_ee = self.surface.force(&p, &v).force + dist.ee_force;
        let total = tau + j.transpose() * f_ee + dist.joint_torque;
        self.arm.forward_dynamics(&x.q, &x.dq, &total)
    }

    /// The state derivative (q̇, q̈).
    pub fn derivative(&self, x: &State, tau: &Vector2<f64>, dist: &Active) -> State {
        State {
            q: x.dq,
            dq: self.acceleration(x, tau, dist),
        }
    }

    /// One RK4 step of length `dt` from `(t, x)` with `tau` held.
    ///
    /// The disturbance schedule is sampled once, at the substep's midpoint
    /// `t + dt/2`, and held over the four stages: a step edge therefore snaps to
    /// the nearest substep boundary (exact when it lies on one) instead of
    /// falling inside an RK4 step, where the discontinuity would cost RK4 its
    /// order. State-dependent terms (Jᵀ of an end-effector force, contact) are
    /// evaluated at every stage.
    pub fn rk4_step(&self, t: f64, dt: f64, x: &State, tau: &Vector2<f64>) -> State {
        let d = self.disturbances.at(t + 0.5 * dt);
        let h2 = 0.5 * dt;
        let k1 = self.derivative(x, tau, &d);
        let k2 = self.derivative(&x.add_scaled(&k1, h2), tau, &d);
        let k3 = self.derivative(&x.add_scaled(&k2, h2), tau, &d);
        let k4 = self.derivative(&x.add_scaled(&k3, dt), tau, &d);
        let w = dt / 6.0;
        State {
            q: x.q + (k1.q + (k2.q + k3.q) * 2.0 + k4.q) * w,
            dq: x.dq + (k1.dq + (k2.dq + k3.dq) * 2.0 + k4.dq) * w,
        }
    }
}

impl State {
    /// x + h·k.
    fn add_scaled(&self, k: &State, h: f64) -> State {
        State {
            q: self.q + k.q * h,
            dq: self.dq + k.dq * h,
        }
    }

    /// Every component is finite.
    pub fn is_finite(&self) -> bool {
        self.q.iter().chain(self.dq.iter()).all(|v| v.is_finite())
    }
}
