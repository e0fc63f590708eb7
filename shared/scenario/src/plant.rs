//! Scenario sections of the plant's state and surroundings: the initial
//! state, the force sensor and the disturbances. The arm, the surface and the
//! timing have their own modules ([`super::arm`], [`super::surface`],
//! [`super::timing`]).

use serde::{Deserialize, Serialize};

use super::{Timing, Validator};

/// Joint state at t = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialState {
    /// Joint angles (rad): θ1 from the +x axis, θ2 relative to link 1.
    #[serde(deserialize_with = "super::fixed::exact")]
    pub q: [f64; 2],
    /// Joint velocities (rad/s).
    #[serde(default, deserialize_with = "super::fixed::exact")]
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
    #[serde(deserialize_with = "super::fixed::exact")]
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
