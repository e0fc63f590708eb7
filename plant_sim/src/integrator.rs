//! Fixed-step classical Runge–Kutta (RK4) of the arm in contact.
//!
//! The state is x = (q, q̇). Its derivative at time t under held motor torque τ:
//!
//! ```text
//! q̈ = M⁻¹(q)·(τ + Jᵀ(q)·F_c(p, v) + τ_dist(t) − C(q, q̇) − G(q) − B·q̇)
//! ```
//!
//! with F_c = −h_e the surface force on the end-effector (see [`crate::contact`]).
//! One substep costs four derivative evaluations and allocates nothing.

use nalgebra::Vector2;

use crate::contact::{ContactForce, Surface};
use crate::disturbance::Schedule;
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

    /// Joint accelerations at time `t`, state `x`, motor torque `tau`.
    pub fn acceleration(&self, t: f64, x: &State, tau: &Vector2<f64>) -> Vector2<f64> {
        let j = self.arm.jacobian(&x.q);
        let p = self.arm.fk(&x.q);
        let v = j * x.dq;
        let f_c = self.surface.force(&p, &v).force;
        let total = tau + j.transpose() * f_c + self.disturbances.torque(t, &j);
        self.arm.forward_dynamics(&x.q, &x.dq, &total)
    }

    /// The state derivative (q̇, q̈).
    pub fn derivative(&self, t: f64, x: &State, tau: &Vector2<f64>) -> State {
        State {
            q: x.dq,
            dq: self.acceleration(t, x, tau),
        }
    }

    /// One RK4 step of length `dt` from `(t, x)` with `tau` held.
    pub fn rk4_step(&self, t: f64, dt: f64, x: &State, tau: &Vector2<f64>) -> State {
        let h2 = 0.5 * dt;
        let k1 = self.derivative(t, x, tau);
        let k2 = self.derivative(t + h2, &x.add_scaled(&k1, h2), tau);
        let k3 = self.derivative(t + h2, &x.add_scaled(&k2, h2), tau);
        let k4 = self.derivative(t + dt, &x.add_scaled(&k3, dt), tau);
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
