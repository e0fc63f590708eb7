//! The `[arm]` table: the two-link arm's link parameters (Table 1 of the
//! paper by default), the quantities derived from them that validation needs
//! (reach, inertia groups, extreme inertias) and their checks.

use serde::{Deserialize, Serialize};

use super::Validator;

/// Link parameters of the two-link arm. Defaults are Table 1 of the paper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmParams {
    /// Mass of link 1 (kg).
    pub m1: f64,
    /// Mass of link 2 (kg).
    pub m2: f64,
    /// Length of link 1 (m).
    pub l1: f64,
    /// Length of link 2 (m).
    pub l2: f64,
    /// Distance from joint 1 to the centre of mass of link 1 (m).
    pub p1: f64,
    /// Distance from joint 2 to the centre of mass of link 2 (m).
    pub p2: f64,
    /// Centroid inertia of link 1 (kg·m²).
    pub i1: f64,
    /// Centroid inertia of link 2 (kg·m²).
    pub i2: f64,
    /// Gravity (m/s²), acting along −y.
    pub g: f64,
    /// Viscous joint friction (N·m·s/rad), one per joint. Not in the paper: 0 by default.
    #[serde(deserialize_with = "super::fixed::exact")]
    pub joint_damping: [f64; 2],
}

impl Default for ArmParams {
    fn default() -> Self {
        Self {
            m1: 0.1,
            m2: 0.1,
            l1: 0.8,
            l2: 0.4,
            p1: 0.4,
            p2: 0.2,
            i1: 0.064,
            i2: 0.016,
            g: 9.81,
            joint_damping: [0.0, 0.0],
        }
    }
}

impl ArmParams {
    /// End-effector position for joint angles `q` (θ1 from +x, θ2 relative).
    pub fn tip(&self, q: [f64; 2]) -> [f64; 2] {
        let (a, b) = (q[0], q[0] + q[1]);
        [
            self.l1 * a.cos() + self.l2 * b.cos(),
            self.l1 * a.sin() + self.l2 * b.sin(),
        ]
    }

    /// Inner and outer radius of the reachable annulus (m).
    pub fn reach(&self) -> (f64, f64) {
        ((self.l1 - self.l2).abs(), self.l1 + self.l2)
    }

    /// Constant groups of the inertia matrix (docs/MODEL.md §2):
    /// M11 = a + b + 2c·cos θ2, M12 = b + c·cos θ2, M22 = b.
    pub fn inertia_groups(&self) -> (f64, f64, f64) {
        (
            self.i1 + self.m1 * self.p1 * self.p1 + self.m2 * self.l1 * self.l1,
            self.i2 + self.m2 * self.p2 * self.p2,
            self.m2 * self.l1 * self.p2,
        )
    }

    /// Whether the inertia matrix M(q) is positive definite for every q:
    /// b > 0 and det M = a·b − c²·cos²θ2 > 0, i.e. a·b > c².
    pub fn inertia_positive_definite(&self) -> bool {
        let (a, b, c) = self.inertia_groups();
        b > 0.0 && a * b > c * c && a.is_finite() && b.is_finite()
    }

    /// Over all configurations, the smallest eigenvalue of M(q) (kg·m²) and the
    /// smallest effective mass of the end-effector, 1/λ_max(J M⁻¹ Jᵀ) (kg).
    /// Both depend on θ2 only; evaluated on a grid of 3600 values of θ2.
    /// Meaningful only when [`Self::inertia_positive_definite`] holds.
    pub fn extreme_inertias(&self) -> (f64, f64) {
        let (a, b, c) = self.inertia_groups();
        let (mut joint, mut tip) = (f64::INFINITY, f64::INFINITY);
        for i in 0..3600 {
            let q2 = std::f64::consts::PI * (f64::from(i) / 1800.0 - 1.0);
            let (s2, c2) = q2.sin_cos();
            let (m11, m12, m22) = (a + b + 2.0 * c * c2, b + c * c2, b);
            let det = m11 * m22 - m12 * m12;
            let (tr, half) = (
                m11 + m22,
                ((m11 - m22) * (m11 - m22) / 4.0 + m12 * m12).sqrt(),
            );
            joint = joint.min(tr / 2.0 - half);
            // θ1 = 0 (the eigenvalues are invariant under rotation about joint 1).
            let j = [
                [-self.l2 * s2, -self.l2 * s2],
                [self.l1 + self.l2 * c2, self.l2 * c2],
            ];
            let inv = [[m22 / det, -m12 / det], [-m12 / det, m11 / det]];
            let mut l = [[0.0; 2]; 2];
            for (r, row) in l.iter_mut().enumerate() {
                for (k, cell) in row.iter_mut().enumerate() {
                    for u in 0..2 {
                        for w in 0..2 {
                            *cell += j[r][u] * inv[u][w] * j[k][w];
                        }
                    }
                }
            }
            let (ltr, ldet) = (l[0][0] + l[1][1], l[0][0] * l[1][1] - l[0][1] * l[1][0]);
            let lmax = ltr / 2.0 + (ltr * ltr / 4.0 - ldet).max(0.0).sqrt();
            tip = tip.min(1.0 / lmax);
        }
        (joint, tip)
    }

    pub(super) fn validate(&self, v: &mut Validator) {
        for (key, m) in [("arm.m1", self.m1), ("arm.m2", self.m2)] {
            if v.positive(key, m, "kg") {
                v.check(m <= 1e6, key, m, "must be at most 1e6 kg");
            }
        }
        v.positive("arm.l1", self.l1, "m");
        v.positive("arm.l2", self.l2, "m");
        for (key, p, link, l) in [
            ("arm.p1", self.p1, "arm.l1", self.l1),
            ("arm.p2", self.p2, "arm.l2", self.l2),
        ] {
            if v.non_negative(key, p, "m") {
                let rule = format!("must be <= {link} (the centre of mass lies on the link)");
                v.check(p <= l, key, p, &rule);
            }
        }
        v.in_range("arm.i1", self.i1, 0.0, 1e6, "kg·m²");
        v.in_range("arm.i2", self.i2, 0.0, 1e6, "kg·m²");
        v.in_range("arm.g", self.g, 0.0, 100.0, "m/s²");
        for (i, b) in self.joint_damping.iter().enumerate() {
            v.in_range(
                &format!("arm.joint_damping[{i}]"),
                *b,
                0.0,
                1e6,
                "N·m·s/rad",
            );
        }
        let all = [
            self.m1, self.m2, self.l1, self.l2, self.p1, self.p2, self.i1, self.i2,
        ];
        if all.iter().all(|x| x.is_finite() && *x >= 0.0) {
            let (a, b, c) = self.inertia_groups();
            if v.check(
                b > 0.0,
                "arm.i2",
                self.i2,
                "link 2 needs inertia about joint 2: arm.i2 + arm.m2·arm.p2² must be > 0",
            ) {
                v.check(
                    a * b > c * c,
                    "arm.i1",
                    self.i1,
                    &format!(
                        "the inertia matrix must be positive definite: \
                         (i1 + m1·p1² + m2·l1²)·(i2 + m2·p2²) = {:.6e} must be > (m2·l1·p2)² = {:.6e}",
                        a * b,
                        c * c
                    ),
                );
            }
        }
    }
}
