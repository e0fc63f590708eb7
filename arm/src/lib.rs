//! The rigid two-link planar arm: kinematics and Lagrangian dynamics.
//!
//! One home for the model both sides need: the simulator (`plant_sim`)
//! integrates it, and the controller uses it for its model-based terms, so a
//! controller for real hardware links the model and not the simulator.
//!
//! Convention (docs/MODEL.md §1): θ1 measured from the +x axis, θ2 relative to
//! link 1, gravity along −y, joint 1 at the origin. With it the Jacobian is the
//! paper's eq. (15) as printed, and
//!
//! ```text
//! M(q) q̈ + C(q, q̇) + G(q) = τ − Jᵀ(q) h_e + τ_dist − B q̇
//! ```
//!
//! Every function here is pure, allocation-free and uses fixed-size nalgebra
//! types, so the integrator can call it at every RK4 stage. The public methods
//! are `#[inline]`: they sit in the plant's inner loop in another crate, and
//! the release profile has no LTO.
#![deny(missing_docs)]

use nalgebra::{Matrix2, Vector2};
use scenario::ArmParams;

/// The arm's parameters in the form the equations use: the link lengths,
/// the joint damping and the constant groups of M(q) and G(q), computed once
/// from [`ArmParams`] (which holds the masses, centres and inertias).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm {
    /// Length of link 1 (m).
    pub l1: f64,
    /// Length of link 2 (m).
    pub l2: f64,
    /// Viscous joint damping B = diag(b1, b2) (N·m·s/rad).
    pub joint_damping: Vector2<f64>,
    // Constant groups of the inertia matrix (eq. (9), (11), (13) corrected;
    // `ArmParams::inertia_groups`): M11 = a + b + 2c·cos θ2,
    // M12 = b + c·cos θ2, M22 = b.
    a: f64,
    b: f64,
    c: f64,
    // Gravity groups: G1 = ga·cos θ1 + gb·cos(θ1+θ2), G2 = gb·cos(θ1+θ2).
    ga: f64,
    gb: f64,
}

impl Arm {
    /// Builds the arm from scenario parameters (Table 1 by default).
    #[inline]
    pub fn new(p: &ArmParams) -> Arm {
        let (a, b, c) = p.inertia_groups();
        Arm {
            l1: p.l1,
            l2: p.l2,
            joint_damping: Vector2::new(p.joint_damping[0], p.joint_damping[1]),
            a,
            b,
            c,
            ga: (p.m1 * p.p1 + p.m2 * p.l1) * p.g,
            gb: p.m2 * p.p2 * p.g,
        }
    }

    /// End-effector position (x, y) (m).
    #[inline]
    pub fn fk(&self, q: &Vector2<f64>) -> Vector2<f64> {
        self.fk_t(&Trig::new(q))
    }

    /// Position Jacobian ∂(x, y)/∂q, eq. (15).
    #[inline]
    pub fn jacobian(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        self.jacobian_t(&Trig::new(q))
    }

    /// J̇(q, q̇)·q̇: the end-effector acceleration at q̈ = 0.
    #[inline]
    pub fn jdot_qdot(&self, q: &Vector2<f64>, dq: &Vector2<f64>) -> Vector2<f64> {
        let t = Trig::new(q);
        let w1 = dq.x * dq.x;
        let w12 = (dq.x + dq.y) * (dq.x + dq.y);
        Vector2::new(
            -self.l1 * t.c1 * w1 - self.l2 * t.c12 * w12,
            -self.l1 * t.s1 * w1 - self.l2 * t.s12 * w12,
        )
    }

    /// End-effector velocity J(q)·q̇ (m/s).
    #[inline]
    pub fn ee_velocity(&self, q: &Vector2<f64>, dq: &Vector2<f64>) -> Vector2<f64> {
        self.jacobian(q) * dq
    }

    /// Inertia matrix M(q), centroid inertias of eq. (13) included; symmetric.
    #[inline]
    pub fn mass(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        self.mass_t(&Trig::new(q))
    }

    /// Coriolis and centripetal torques C(q, q̇) (a vector, eq. (12) corrected):
    /// C1 = −c·sin θ2·(2θ̇1θ̇2 + θ̇2²), C2 = c·sin θ2·θ̇1², c = m2·l1·p2.
    #[inline]
    pub fn coriolis(&self, q: &Vector2<f64>, dq: &Vector2<f64>) -> Vector2<f64> {
        self.coriolis_t(&Trig::new(q), dq)
    }

    /// Gravity torques G(q) = ∂Ep/∂q:
    /// G1 = (m1·p1 + m2·l1)·g·cos θ1 + m2·p2·g·cos(θ1+θ2), G2 = m2·p2·g·cos(θ1+θ2).
    #[inline]
    pub fn gravity(&self, q: &Vector2<f64>) -> Vector2<f64> {
        self.gravity_t(&Trig::new(q))
    }

    /// Joint viscous damping torques B·q̇ (the dynamics subtract them).
    #[inline]
    pub fn damping(&self, dq: &Vector2<f64>) -> Vector2<f64> {
        self.joint_damping.component_mul(dq)
    }

    /// Everything the dynamics need at one state, with each sine and cosine
    /// computed once (the integrator's path; 3 `sin_cos` per evaluation).
    #[inline]
    pub fn terms(&self, q: &Vector2<f64>, dq: &Vector2<f64>) -> Terms {
        let t = Trig::new(q);
        let jacobian = self.jacobian_t(&t);
        Terms {
            ee: self.fk_t(&t),
            ee_vel: jacobian * dq,
            jacobian,
            mass: self.mass_t(&t),
            bias: self.coriolis_t(&t, dq) + self.gravity_t(&t) + self.damping(dq),
        }
    }

    #[inline]
    fn fk_t(&self, t: &Trig) -> Vector2<f64> {
        Vector2::new(
            self.l1 * t.c1 + self.l2 * t.c12,
            self.l1 * t.s1 + self.l2 * t.s12,
        )
    }

    #[inline]
    fn jacobian_t(&self, t: &Trig) -> Matrix2<f64> {
        Matrix2::new(
            -self.l1 * t.s1 - self.l2 * t.s12,
            -self.l2 * t.s12,
            self.l1 * t.c1 + self.l2 * t.c12,
            self.l2 * t.c12,
        )
    }

    #[inline]
    fn mass_t(&self, t: &Trig) -> Matrix2<f64> {
        let cc = self.c * t.c2;
        let m12 = self.b + cc;
        Matrix2::new(self.a + self.b + 2.0 * cc, m12, m12, self.b)
    }

    #[inline]
    fn coriolis_t(&self, t: &Trig, dq: &Vector2<f64>) -> Vector2<f64> {
        let h = self.c * t.s2;
        Vector2::new(-h * (2.0 * dq.x * dq.y + dq.y * dq.y), h * dq.x * dq.x)
    }

    #[inline]
    fn gravity_t(&self, t: &Trig) -> Vector2<f64> {
        Vector2::new(self.ga * t.c1 + self.gb * t.c12, self.gb * t.c12)
    }

    /// Kinetic energy ½ q̇ᵀ M(q) q̇ (J).
    #[inline]
    pub fn kinetic_energy(&self, q: &Vector2<f64>, dq: &Vector2<f64>) -> f64 {
        0.5 * dq.dot(&(self.mass(q) * dq))
    }

    /// Potential energy m1·g·y_c1 + m2·g·y_c2 (J), zero at y = 0.
    #[inline]
    pub fn potential_energy(&self, q: &Vector2<f64>) -> f64 {
        self.ga * q.x.sin() + self.gb * (q.x + q.y).sin()
    }

    /// Joint accelerations q̈ = M⁻¹(q)·(τ_total − C − G − B q̇), where `tau_total`
    /// already holds every generalised force (motor, contact, disturbance).
    #[inline]
    pub fn forward_dynamics(
        &self,
        q: &Vector2<f64>,
        dq: &Vector2<f64>,
        tau_total: &Vector2<f64>,
    ) -> Vector2<f64> {
        self.terms(q, dq).acceleration(tau_total)
    }
}

/// The sines and cosines one configuration needs.
#[derive(Debug, Clone, Copy)]
struct Trig {
    s1: f64,
    c1: f64,
    s2: f64,
    c2: f64,
    s12: f64,
    c12: f64,
}

impl Trig {
    #[inline]
    fn new(q: &Vector2<f64>) -> Trig {
        let (s1, c1) = q.x.sin_cos();
        let (s2, c2) = q.y.sin_cos();
        let (s12, c12) = (q.x + q.y).sin_cos();
        Trig {
            s1,
            c1,
            s2,
            c2,
            s12,
            c12,
        }
    }
}

/// Kinematic and dynamic terms at one state (q, q̇); see [`Arm::terms`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms {
    /// End-effector position (m).
    pub ee: Vector2<f64>,
    /// End-effector velocity (m/s).
    pub ee_vel: Vector2<f64>,
    /// Jacobian J(q).
    pub jacobian: Matrix2<f64>,
    /// Inertia matrix M(q).
    pub mass: Matrix2<f64>,
    /// C(q, q̇) + G(q) + B·q̇.
    pub bias: Vector2<f64>,
}

impl Terms {
    /// q̈ = M⁻¹·(τ_total − bias), solved in closed form for the 2×2 case. M is
    /// positive definite for every scenario that passed validation
    /// (det M = a·b − c²·cos²θ2 > 0, see docs/MODEL.md).
    #[inline]
    pub fn acceleration(&self, tau_total: &Vector2<f64>) -> Vector2<f64> {
        let m = &self.mass;
        let r = tau_total - self.bias;
        let det = m.m11 * m.m22 - m.m12 * m.m21;
        Vector2::new(
            (m.m22 * r.x - m.m12 * r.y) / det,
            (m.m11 * r.y - m.m21 * r.x) / det,
        )
    }
}
