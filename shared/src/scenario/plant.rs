//! Scenario sections the plant reads: arm, initial state, surface, sensor,
//! disturbances and timing.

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

    pub(super) fn validate(&self, v: &mut Validator) {
        for (key, m) in [("arm.m1", self.m1), ("arm.m2", self.m2)] {
            if v.positive(key, m, "kg") {
                v.check(m <= 1e6, key, m, "must be at most 1e6 kg");
            }
        }
        v.positive("arm.l1", self.l1, "m");
        v.positive("arm.l2", self.l2, "m");
        if v.non_negative("arm.p1", self.p1, "m") {
            v.check(self.p1 <= self.l1, "arm.p1", self.p1, "must be <= arm.l1 (the centre of mass lies on the link)");
        }
        if v.non_negative("arm.p2", self.p2, "m") {
            v.check(self.p2 <= self.l2, "arm.p2", self.p2, "must be <= arm.l2 (the centre of mass lies on the link)");
        }
        v.in_range("arm.i1", self.i1, 0.0, 1e6, "kg·m²");
        v.in_range("arm.i2", self.i2, 0.0, 1e6, "kg·m²");
        v.in_range("arm.g", self.g, 0.0, 100.0, "m/s²");
        v.in_range("arm.joint_damping[0]", self.joint_damping[0], 0.0, 1e6, "N·m·s/rad");
        v.in_range("arm.joint_damping[1]", self.joint_damping[1], 0.0, 1e6, "N·m·s/rad");
    }
}

/// Joint state at t = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialState {
    /// Joint angles (rad): θ1 from the +x axis, θ2 relative to link 1.
    pub q: [f64; 2],
    /// Joint velocities (rad/s).
    #[serde(default)]
    pub dq: [f64; 2],
}

impl InitialState {
    pub(super) fn validate(&self, v: &mut Validator) {
        v.finite_all("initial.q", &self.q);
        v.finite_all("initial.dq", &self.dq);
        for (i, q) in self.q.iter().enumerate() {
            v.check(q.abs() <= 100.0, &format!("initial.q[{i}]"), q, "must be within ±100 rad");
        }
        for (i, w) in self.dq.iter().enumerate() {
            v.check(w.abs() <= 1000.0, &format!("initial.dq[{i}]"), w, "must be within ±1000 rad/s");
        }
    }
}

/// A straight surface in the arm's plane: the points `p` with `normal·p = offset`.
/// `normal` points out of the material, towards the free side; the surface pushes
/// back only when penetrated (`offset − normal·p > 0`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceParams {
    /// false: no surface at all (free motion).
    #[serde(default = "yes")]
    pub enabled: bool,
    /// Outward normal (normalised on load; must not be zero).
    pub normal: [f64; 2],
    /// Signed distance of the surface from the origin along `normal` (m).
    pub offset: f64,
    /// Contact stiffness k (N/m).
    pub stiffness: f64,
    /// Contact damping d (N·s/m), Kelvin–Voigt; the normal force never pulls.
    #[serde(default)]
    pub damping: f64,
    /// Coulomb friction coefficient μ (tangential force ≤ μ·f_n).
    #[serde(default)]
    pub friction_coulomb: f64,
    /// Viscous tangential friction (N·s/m), acting only in contact.
    #[serde(default)]
    pub friction_viscous: f64,
    /// Sliding speed (m/s) over which Coulomb friction is smoothed (tanh); > 0.
    #[serde(default = "default_friction_smoothing")]
    pub friction_smoothing: f64,
    /// Deepest penetration (m) the initial state may have.
    #[serde(default = "default_max_initial_penetration")]
    pub max_initial_penetration: f64,
}

fn yes() -> bool {
    true
}
fn default_friction_smoothing() -> f64 {
    1e-3
}
fn default_max_initial_penetration() -> f64 {
    0.005
}

impl SurfaceParams {
    /// The unit outward normal.
    pub fn unit_normal(&self) -> [f64; 2] {
        let n = self.normal[0].hypot(self.normal[1]);
        [self.normal[0] / n, self.normal[1] / n]
    }

    /// Penetration depth of point `p` (m, > 0 inside the material).
    pub fn penetration(&self, p: [f64; 2]) -> f64 {
        let n = self.unit_normal();
        self.offset - (n[0] * p[0] + n[1] * p[1])
    }

    pub(super) fn validate(&self, v: &mut Validator, arm: &ArmParams, init: &InitialState) {
        let nn = self.normal[0].hypot(self.normal[1]);
        let normal_ok = v.finite_all("surface.normal", &self.normal)
            && v.check(nn > 1e-9, "surface.normal", format!("{:?}", self.normal), "must be a non-zero vector");
        let offset_ok = v.finite("surface.offset", self.offset);
        v.in_range("surface.stiffness", self.stiffness, 1.0, 1e6, "N/m");
        v.in_range("surface.damping", self.damping, 0.0, 1e4, "N·s/m");
        v.in_range("surface.friction_coulomb", self.friction_coulomb, 0.0, 2.0, "");
        v.in_range("surface.friction_viscous", self.friction_viscous, 0.0, 1e4, "N·s/m");
        v.in_range("surface.friction_smoothing", self.friction_smoothing, 1e-9, 1.0, "m/s");
        v.in_range("surface.max_initial_penetration", self.max_initial_penetration, 0.0, 0.1, "m");
        if !(self.enabled && normal_ok && offset_ok) {
            return;
        }
        let (r_in, r_out) = arm.reach();
        // Distance from the base (joint 1, at the origin) to the line.
        let dist = self.offset.abs();
        v.check(
            dist < r_out,
            "surface.offset",
            self.offset,
            &format!("the surface must be reachable: |offset| must be < l1 + l2 = {r_out} m"),
        );
        let _ = r_in;
        if init.q.iter().all(|q| q.is_finite()) {
            let pen = self.penetration(arm.tip(init.q));
            v.check(
                pen <= self.max_initial_penetration,
                "initial.q",
                format!("{:?} (tip {:.4} m inside the surface)", init.q, pen),
                &format!(
                    "the initial end-effector must not be deeper inside the surface than surface.max_initial_penetration = {} m",
                    self.max_initial_penetration
                ),
            );
        }
    }
}

/// The force sensor at the end-effector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorParams {
    /// Standard deviation of additive Gaussian noise on each force component (N).
    pub noise_std: f64,
    /// Seed of the noise generator (same seed, same run, bit for bit).
    pub seed: u64,
    /// Full-scale range (N): readings beyond it are clipped by the sensor and
    /// flagged as out of range.
    pub range: f64,
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            noise_std: 0.0,
            seed: 1,
            range: 200.0,
        }
    }
}

impl SensorParams {
    pub(super) fn validate(&self, v: &mut Validator) {
        v.in_range("sensor.noise_std", self.noise_std, 0.0, 100.0, "N");
        v.in_range("sensor.range", self.range, 1e-3, 1e5, "N");
    }
}

/// What a disturbance pushes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DisturbanceKind {
    /// A force on the end-effector, world frame (N): `value = [fx, fy]`.
    EeForce,
    /// Torques on the joints (N·m): `value = [tau1, tau2]`.
    JointTorque,
}

/// A step disturbance: `value` applied from `start_s` until `end_s` (or the end).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbance {
    /// What is pushed.
    pub kind: DisturbanceKind,
    /// Force (N) or torques (N·m).
    pub value: [f64; 2],
    /// Start time (s).
    pub start_s: f64,
    /// End time (s); absent: until the end of the run.
    #[serde(default)]
    pub end_s: Option<f64>,
}

impl Disturbance {
    /// Whether the step acts at time `t`.
    pub fn active(&self, t: f64) -> bool {
        t >= self.start_s && self.end_s.is_none_or(|e| t < e)
    }

    pub(super) fn validate(&self, v: &mut Validator, i: usize, timing: &Timing) {
        let k = |f: &str| format!("disturbance[{i}].{f}");
        v.finite_all(&k("value"), &self.value);
        for (j, x) in self.value.iter().enumerate() {
            v.check(x.abs() <= 1e4, &format!("{}[{j}]", k("value")), x, "must be within ±1e4 N or N·m");
        }
        if v.non_negative(&k("start_s"), self.start_s, "s") {
            v.check(
                self.start_s <= timing.duration_s || !timing.duration_s.is_finite(),
                &k("start_s"),
                self.start_s,
                "must be <= timing.duration_s",
            );
        }
        if let Some(e) = self.end_s {
            if v.finite(&k("end_s"), e) {
                v.check(e > self.start_s, &k("end_s"), e, "must be > start_s");
            }
        }
    }
}

/// Control period, integration substeps and run length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// Control period T (s); the plant integrates one period per command.
    pub period_s: f64,
    /// RK4 substeps per control period (>= 1).
    #[serde(default = "default_substeps")]
    pub substeps: u32,
    /// Run length (s).
    pub duration_s: f64,
}

/// Default RK4 substeps per control period; see docs/MODEL.md for why.
pub const DEFAULT_SUBSTEPS: u32 = 10;

fn default_substeps() -> u32 {
    DEFAULT_SUBSTEPS
}

impl Timing {
    pub(super) fn validate(&self, v: &mut Validator) {
        v.in_range("timing.period_s", self.period_s, 1e-6, 1.0, "s");
        v.check(
            (1..=10_000).contains(&self.substeps),
            "timing.substeps",
            self.substeps,
            "must be between 1 and 10000",
        );
        if v.positive("timing.duration_s", self.duration_s, "s") && self.period_s > 0.0 {
            let ticks = self.duration_s / self.period_s;
            v.check(
                (1.0..=1e10).contains(&ticks),
                "timing.duration_s",
                self.duration_s,
                "must hold between 1 and 1e10 control periods",
            );
        }
    }

    /// Integration step (s).
    pub fn dt(&self) -> f64 {
        self.period_s / f64::from(self.substeps)
    }
}
