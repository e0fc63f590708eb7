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
        if v.non_negative("arm.p1", self.p1, "m") {
            v.check(
                self.p1 <= self.l1,
                "arm.p1",
                self.p1,
                "must be <= arm.l1 (the centre of mass lies on the link)",
            );
        }
        if v.non_negative("arm.p2", self.p2, "m") {
            v.check(
                self.p2 <= self.l2,
                "arm.p2",
                self.p2,
                "must be <= arm.l2 (the centre of mass lies on the link)",
            );
        }
        v.in_range("arm.i1", self.i1, 0.0, 1e6, "kg·m²");
        v.in_range("arm.i2", self.i2, 0.0, 1e6, "kg·m²");
        v.in_range("arm.g", self.g, 0.0, 100.0, "m/s²");
        v.in_range(
            "arm.joint_damping[0]",
            self.joint_damping[0],
            0.0,
            1e6,
            "N·m·s/rad",
        );
        v.in_range(
            "arm.joint_damping[1]",
            self.joint_damping[1],
            0.0,
            1e6,
            "N·m·s/rad",
        );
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
        for (i, q) in self.q.iter().enumerate() {
            let key = format!("initial.q[{i}]");
            if v.finite(&key, *q) {
                v.check(q.abs() <= 100.0, &key, q, "must be within ±100 rad");
            }
        }
        for (i, w) in self.dq.iter().enumerate() {
            let key = format!("initial.dq[{i}]");
            if v.finite(&key, *w) {
                v.check(w.abs() <= 1000.0, &key, w, "must be within ±1000 rad/s");
            }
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
    /// Sliding speed v_s (m/s) over which Coulomb friction is smoothed, tanh(v/v_s);
    /// must be positive. Default 0.01 m/s: a smaller v_s makes the friction law
    /// stiffer (slope μ·f_n/v_s), which RK4 resolves only with more substeps.
    #[serde(default = "default_friction_smoothing")]
    pub friction_smoothing: f64,
    /// Deepest penetration (m) the initial state may have.
    #[serde(default = "default_max_initial_penetration")]
    pub max_initial_penetration: f64,
    /// Stretches of different material along the surface: from its `from`
    /// on (tangential position t·p, t = (−n_y, n_x)), up to the next one, a
    /// segment replaces `stiffness` and `damping`. Empty: one material.
    #[serde(default, rename = "segment", skip_serializing_if = "Vec::is_empty")]
    pub segments: Vec<SurfaceSegment>,
}

/// Most `[[surface.segment]]` entries a surface may have.
pub const MAX_SURFACE_SEGMENTS: usize = 8;

/// One stretch of material along the surface (`[[surface.segment]]`): from
/// tangential position `from` on, `stiffness` and `damping` replace the
/// surface's own.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceSegment {
    /// Tangential position (m, t·p) from which this material applies.
    pub from: f64,
    /// Its stiffness (N/m).
    pub stiffness: f64,
    /// Its damping (N·s/m).
    #[serde(default)]
    pub damping: f64,
}

fn yes() -> bool {
    true
}
fn default_friction_smoothing() -> f64 {
    1e-2
}
fn default_max_initial_penetration() -> f64 {
    0.005
}

/// `v / |v|`: the one normalisation of a surface normal, the plant's
/// ([`SurfaceParams::unit_normal`]) and the controller's belief
/// (`ModelSpec::unit_normal`).
pub(super) fn normalised(v: [f64; 2]) -> [f64; 2] {
    let n = v[0].hypot(v[1]);
    [v[0] / n, v[1] / n]
}

impl SurfaceParams {
    /// The unit outward normal.
    pub fn unit_normal(&self) -> [f64; 2] {
        normalised(self.normal)
    }

    /// Penetration depth of point `p` (m, > 0 inside the material).
    pub fn penetration(&self, p: [f64; 2]) -> f64 {
        let n = self.unit_normal();
        self.offset - (n[0] * p[0] + n[1] * p[1])
    }

    pub(super) fn validate(&self, v: &mut Validator, arm: &ArmParams, init: &InitialState) {
        let nn = self.normal[0].hypot(self.normal[1]);
        let normal_ok = v.finite_all("surface.normal", &self.normal)
            && v.check(
                nn > 1e-9,
                "surface.normal",
                format!("{:?}", self.normal),
                "must be a non-zero vector",
            );
        let offset_ok = v.finite("surface.offset", self.offset);
        v.in_range("surface.stiffness", self.stiffness, 1.0, 1e6, "N/m");
        v.in_range("surface.damping", self.damping, 0.0, 1e4, "N·s/m");
        v.check(
            self.segments.len() <= MAX_SURFACE_SEGMENTS,
            "surface.segment",
            format!("{} entries", self.segments.len()),
            &format!("at most {MAX_SURFACE_SEGMENTS} segments"),
        );
        let mut last: Option<f64> = None;
        for (i, seg) in self.segments.iter().enumerate() {
            let k = |f: &str| format!("surface.segment[{i}].{f}");
            v.in_range(&k("stiffness"), seg.stiffness, 1.0, 1e6, "N/m");
            v.in_range(&k("damping"), seg.damping, 0.0, 1e4, "N·s/m");
            if v.finite(&k("from"), seg.from) {
                if let Some(prev) = last {
                    v.check(
                        seg.from > prev,
                        &k("from"),
                        seg.from,
                        &format!(
                            "must be > surface.segment[{}].from = {prev} (segments in increasing order)",
                            i - 1
                        ),
                    );
                }
                last = Some(seg.from);
            }
        }
        v.in_range(
            "surface.friction_coulomb",
            self.friction_coulomb,
            0.0,
            2.0,
            "",
        );
        v.in_range(
            "surface.friction_viscous",
            self.friction_viscous,
            0.0,
            1e4,
            "N·s/m",
        );
        v.in_range(
            "surface.friction_smoothing",
            self.friction_smoothing,
            1e-9,
            1.0,
            "m/s",
        );
        v.in_range(
            "surface.max_initial_penetration",
            self.max_initial_penetration,
            0.0,
            0.1,
            "m",
        );
        if !(self.enabled && normal_ok && offset_ok) {
            return;
        }
        // Distance from the base (joint 1, at the origin) to the line. Any line
        // closer than the outer radius crosses the reachable annulus; one at or
        // beyond it is out of reach (offset > 0: the whole workspace would lie
        // inside the material, offset < 0: the arm could never touch it).
        let (_, r_out) = arm.reach();
        // Shown rounded (0.8 + 0.4 prints as 1.2000000000000002 otherwise).
        let shown = (r_out * 1e9).round() / 1e9;
        v.check(
            self.offset.abs() < r_out,
            "surface.offset",
            self.offset,
            &format!(
                "the arm cannot reach this surface: its distance from joint 1, |offset|, must be < arm.l1 + arm.l2 = {shown} m"
            ),
        );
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
            v.check(
                x.abs() <= 1e4,
                &format!("{}[{j}]", k("value")),
                x,
                "must be within ±1e4 N or N·m",
            );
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

/// Longest command delay a scenario may ask for (periods).
pub const MAX_COMMAND_DELAY: u32 = 16;

/// How the simulated device applies commands (`[device]`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeviceSpec {
    /// Periods by which the plant applies a command late: with 1, the device
    /// applies over period k the command it read at tick k − 1 (zero torque
    /// before the first), as a device that applies at its next sample what it
    /// read at this one. 0: applied over the period it was computed for.
    pub command_delay_periods: u32,
}

impl DeviceSpec {
    pub(super) fn validate(&self, v: &mut Validator) {
        v.check(
            self.command_delay_periods <= MAX_COMMAND_DELAY,
            "device.command_delay_periods",
            self.command_delay_periods,
            &format!("must be between 0 and {MAX_COMMAND_DELAY} periods"),
        );
    }
}

/// Default RK4 substeps per control period. At 1 kHz this is a 0.1 ms step:
/// ω·dt ≈ 0.1 for the stiffest contact mode at 1e5 N/m with the Table 1 arm
/// (smallest tip mass 0.1025 kg), 28× inside RK4's stability limit; see
/// docs/MODEL.md §7.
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

/// Largest |λ|·dt accepted for the stiffest mode of the model. Classical RK4
/// is stable on the imaginary axis up to 2√2 ≈ 2.83 and on the negative real
/// axis up to ≈ 2.79; the left half-disc of radius 2.6 lies inside its
/// stability region, so 2.5 leaves a margin (docs/MODEL.md §6).
pub const RK4_STABILITY_LIMIT: f64 = 2.5;

/// The stiffest rate (1/s) of the linearised model: the contact's normal mode
/// (mass m on spring k with damper d), viscous tangential friction, and joint
/// damping, with m the arm's smallest end-effector mass. Coulomb friction is
/// left out: bounded by μ·f_n, it can chatter but not diverge.
pub fn stiffest_rate(arm: &ArmParams, surface: &SurfaceParams) -> f64 {
    let (joint, tip) = arm.extreme_inertias();
    let joint_rate = arm.joint_damping[0].max(arm.joint_damping[1]) / joint;
    if !surface.enabled {
        return joint_rate;
    }
    let m = tip;
    let mode = |k: f64, d: f64| {
        let disc = d * d - 4.0 * m * k;
        if disc < 0.0 {
            (k / m).sqrt()
        } else {
            (d + disc.sqrt()) / (2.0 * m)
        }
    };
    let normal = surface
        .segments
        .iter()
        .map(|s| mode(s.stiffness, s.damping))
        .fold(mode(surface.stiffness, surface.damping), f64::max);
    let tangential = surface.friction_viscous / m;
    normal.max(tangential) + joint_rate
}

/// Checks that the RK4 step `timing.period_s / timing.substeps` resolves the
/// stiffest mode of the arm in contact. Runs only when the values it reads
/// passed their own checks.
pub(super) fn validate_step_size(
    v: &mut Validator,
    arm: &ArmParams,
    surface: &SurfaceParams,
    timing: &Timing,
) {
    let arm_ok = [
        arm.m1, arm.m2, arm.l1, arm.l2, arm.p1, arm.p2, arm.i1, arm.i2,
    ]
    .iter()
    .chain(arm.joint_damping.iter())
    .all(|x| x.is_finite() && *x >= 0.0)
        && arm.m1 > 0.0
        && arm.m2 > 0.0
        && arm.l1 > 0.0
        && arm.l2 > 0.0
        && arm.inertia_positive_definite();
    let ok = |x: f64| x.is_finite() && x >= 0.0;
    let surface_ok = [surface.stiffness, surface.damping, surface.friction_viscous]
        .into_iter()
        .all(ok)
        && surface
            .segments
            .iter()
            .all(|s| ok(s.stiffness) && ok(s.damping));
    let timing_ok = timing.period_s.is_finite() && timing.period_s > 0.0 && timing.substeps >= 1;
    if !(arm_ok && surface_ok && timing_ok) {
        return;
    }
    let rate = stiffest_rate(arm, surface);
    let dt = timing.dt();
    if rate * dt > RK4_STABILITY_LIMIT {
        let needed = (timing.period_s * rate / RK4_STABILITY_LIMIT).ceil();
        v.fail(
            "timing.substeps",
            timing.substeps,
            &format!(
                "the RK4 step timing.period_s / timing.substeps = {dt:.3e} s is too long for the stiffest mode \
                 of this arm and surface (rate {rate:.4e} 1/s from surface.stiffness, surface.damping, \
                 surface.friction_viscous and arm.joint_damping); stability needs rate·step <= {RK4_STABILITY_LIMIT}: \
                 use timing.substeps >= {needed}"
            ),
        );
    }
}
