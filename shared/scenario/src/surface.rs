//! The `[surface]` table: the straight contact surface, its materials along
//! the path (`[[surface.segment]]`), and its checks against the arm and the
//! initial state.

use serde::{Deserialize, Serialize};

use super::{ArmParams, InitialState, Validator};

/// A straight surface in the arm's plane: the points `p` with `normal·p = offset`.
/// `normal` points out of the material, towards the free side; the surface pushes
/// back only when penetrated (`offset − normal·p > 0`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceParams {
    /// false: no surface at all (free motion).
    #[serde(default = "super::yes")]
    pub enabled: bool,
    /// Outward normal (normalised on load; must not be zero).
    #[serde(deserialize_with = "super::fixed::exact")]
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
