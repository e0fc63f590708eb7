//! The contact surface: a straight line in the arm's plane that pushes back
//! only when the end-effector penetrates it.
//!
//! Normal force (Kelvin–Voigt, never pulling): with penetration
//! δ = offset − n·p and δ̇ = −n·v,
//! `f_n = max(0, k·δ + d·δ̇)` when δ > 0, else 0.
//! Tangential friction, only in contact, along t = (−n_y, n_x):
//! `f_t = −(μ·f_n·tanh(v_t / v_s) + c_v·v_t)`, v_t = t·v.
//! Along the surface the material may change: `[[surface.segment]]` entries
//! replace k and d from a tangential position t·p on (foam, then a plate).
//! The force on the arm is `f_n·n + f_t·t`; the force the end-effector exerts on
//! the environment (the paper's h_e) is its opposite.

use nalgebra::Vector2;
use shared::scenario::{SurfaceParams, SurfaceSegment, MAX_SURFACE_SEGMENTS};

/// The surface as the integrator evaluates it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    /// false: no surface, the force is always zero.
    pub enabled: bool,
    /// Unit outward normal n (towards the free side).
    pub normal: Vector2<f64>,
    /// Unit tangent t = (−n_y, n_x).
    pub tangent: Vector2<f64>,
    /// The line is {p : n·p = offset} (m).
    pub offset: f64,
    /// Stiffness k (N/m).
    pub stiffness: f64,
    /// Damping d (N·s/m).
    pub damping: f64,
    /// Coulomb coefficient μ.
    pub mu: f64,
    /// Viscous tangential friction c_v (N·s/m).
    pub viscous: f64,
    /// Smoothing speed v_s of the Coulomb term (m/s).
    pub smoothing: f64,
    /// Materials along the surface (`[[surface.segment]]`), in increasing
    /// `from`; the first `segment_count` entries are used, the rest are
    /// never read (a fixed array keeps `Surface` `Copy` and the force
    /// evaluation allocation-free).
    pub segments: [SurfaceSegment; MAX_SURFACE_SEGMENTS],
    /// Number of segments in use.
    pub segment_count: usize,
}

/// The contact force on the end-effector at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactForce {
    /// Force of the surface on the arm (N, world frame); −h_e.
    pub force: Vector2<f64>,
    /// Normal component f_n ≥ 0 (N).
    pub normal: f64,
    /// Penetration δ (m, > 0 inside the material; 0 when there is no surface).
    pub penetration: f64,
}

impl ContactForce {
    /// No contact.
    pub const ZERO: ContactForce = ContactForce {
        force: Vector2::new(0.0, 0.0),
        normal: 0.0,
        penetration: 0.0,
    };
}

impl Surface {
    /// Builds the surface from validated scenario parameters.
    pub fn new(p: &SurfaceParams) -> Surface {
        let [nx, ny] = p.unit_normal();
        let mut segments = [SurfaceSegment::default(); MAX_SURFACE_SEGMENTS];
        let n = p.segments.len().min(MAX_SURFACE_SEGMENTS);
        segments[..n].copy_from_slice(&p.segments[..n]);
        // A validated scenario has a non-zero normal; guard anyway so a bad one
        // can never produce NaN forces.
        let (normal, enabled) = if nx.is_finite() && ny.is_finite() {
            (Vector2::new(nx, ny), p.enabled)
        } else {
            (Vector2::new(0.0, 1.0), false)
        };
        Surface {
            enabled,
            normal,
            tangent: Vector2::new(-normal.y, normal.x),
            offset: p.offset,
            stiffness: p.stiffness,
            damping: p.damping,
            mu: p.friction_coulomb,
            viscous: p.friction_viscous,
            smoothing: p.friction_smoothing,
            segments,
            segment_count: n,
        }
    }

    /// Stiffness and damping of the material at tangential position `s` (m):
    /// the last segment whose `from` is <= s, else the surface's own.
    pub fn material(&self, s: f64) -> (f64, f64) {
        let mut out = (self.stiffness, self.damping);
        for seg in &self.segments[..self.segment_count] {
            if s >= seg.from {
                out = (seg.stiffness, seg.damping);
            } else {
                break;
            }
        }
        out
    }

    /// Penetration δ = offset − n·p (m); 0 when the surface is disabled.
    pub fn penetration(&self, p: &Vector2<f64>) -> f64 {
        if self.enabled {
            self.offset - self.normal.dot(p)
        } else {
            0.0
        }
    }

    /// Contact force on the end-effector at position `p`, velocity `v`.
    pub fn force(&self, p: &Vector2<f64>, v: &Vector2<f64>) -> ContactForce {
        if !self.enabled {
            return ContactForce::ZERO;
        }
        let delta = self.offset - self.normal.dot(p);
        if delta <= 0.0 {
            return ContactForce {
                penetration: delta,
                ..ContactForce::ZERO
            };
        }
        let delta_dot = -self.normal.dot(v);
        let (k, d) = self.material(self.tangent.dot(p));
        let f_n = (k * delta + d * delta_dot).max(0.0);
        let v_t = self.tangent.dot(v);
        let f_t = -(self.mu * f_n * (v_t / self.smoothing).tanh() + self.viscous * v_t);
        ContactForce {
            force: self.normal * f_n + self.tangent * f_t,
            normal: f_n,
            penetration: delta,
        }
    }

    /// Elastic energy stored in the contact spring, ½·k·δ² for δ > 0 (J).
    pub fn spring_energy(&self, p: &Vector2<f64>) -> f64 {
        let delta = self.penetration(p);
        if delta > 0.0 {
            0.5 * self.material(self.tangent.dot(p)).0 * delta * delta
        } else {
            0.0
        }
    }
}
