//! The gains of one control channel (`[controller.position]`,
//! `[controller.force]`: base gains, fuzzy scaling, the network's rates and
//! the gain bounds, with the tuned defaults of `scenarios/paper.toml`) and the
//! FNN-PID's RBF network (`[controller.rbf]`, eq. (22) by default).

use serde::{Deserialize, Serialize};

use super::Validator;

/// Gains and tuning of one channel (trajectory or force). The same table
/// serves both; units differ per channel (see `docs/MODEL.md (Part II)`):
/// position: error in m, output a Cartesian force in N;
/// force: error in N, output a normal shift of the position reference in m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSpec {
    /// Base proportional gain K0p (position: N/m; force: m/N).
    pub kp: f64,
    /// Base integral gain K0i (position: N/(m·s); force: m/(N·s)).
    pub ki: f64,
    /// Base derivative gain K0d (position: N·s/m; force: m·s/N).
    pub kd: f64,
    /// Fuzzy input scaling: e on the universe = clamp(e_scale · e, −3, 3).
    pub e_scale: f64,
    /// Fuzzy input scaling: ec on the universe = clamp(ec_scale · de/dt, −3, 3).
    pub ec_scale: f64,
    /// Fuzzy output scaling: K = K0 + fuzzy_scale ⊙ (ΔKp, ΔKi, ΔKd), with ΔK on
    /// the paper's output universes ([−0.3, 0.3], [−0.06, 0.06], [−3, 3]).
    #[serde(deserialize_with = "super::fixed::exact")]
    pub fuzzy_scale: [f64; 3],
    /// Online (RBF-gradient) correction rates of (Kp, Ki, Kd), per second, in
    /// units of the base gain (FNN-PID only).
    #[serde(default, deserialize_with = "super::fixed::exact")]
    pub nn_rate: [f64; 3],
    /// Network input normalisation: u / nn_u_scale and y / nn_y_scale.
    #[serde(default = "one_pair", deserialize_with = "super::fixed::exact")]
    pub nn_scale: [f64; 2],
    /// Lowest gains ever used (Kp, Ki, Kd), >= 0.
    #[serde(deserialize_with = "super::fixed::exact")]
    pub gain_min: [f64; 3],
    /// Highest gains ever used (Kp, Ki, Kd).
    #[serde(deserialize_with = "super::fixed::exact")]
    pub gain_max: [f64; 3],
    /// Time constant (s) of the first-order filter on de/dt (0: no filter).
    #[serde(default)]
    pub derivative_filter_s: f64,
}

fn one_pair() -> [f64; 2] {
    [1.0, 1.0]
}

impl ChannelSpec {
    /// Base gains (Kp, Ki, Kd).
    pub fn base(&self) -> [f64; 3] {
        [self.kp, self.ki, self.kd]
    }

    pub(super) fn validate(&self, v: &mut Validator, ch: &str) {
        let k = |f: &str| format!("controller.{ch}.{f}");
        for (name, x) in [("kp", self.kp), ("ki", self.ki), ("kd", self.kd)] {
            v.in_range(&k(name), x, 0.0, 1e9, "");
        }
        v.in_range(
            &k("e_scale"),
            self.e_scale,
            1e-12,
            1e12,
            "universe units per error unit",
        );
        v.in_range(
            &k("ec_scale"),
            self.ec_scale,
            1e-12,
            1e12,
            "universe units per error unit per s",
        );
        v.in_range(
            &k("derivative_filter_s"),
            self.derivative_filter_s,
            0.0,
            10.0,
            "s",
        );
        let names = ["kp", "ki", "kd"];
        let base = self.base();
        let at = |f: &str, i: usize| format!("{}[{i}]", k(f));
        for i in 0..3 {
            v.in_range(&at("fuzzy_scale", i), self.fuzzy_scale[i], 0.0, 1e9, "");
            v.in_range(&at("nn_rate", i), self.nn_rate[i], 0.0, 1e6, "1/s");
            let lo_ok = v.in_range(&at("gain_min", i), self.gain_min[i], 0.0, 1e9, "");
            let hi_ok = v.in_range(&at("gain_max", i), self.gain_max[i], 0.0, 1e9, "");
            if lo_ok && hi_ok && base[i].is_finite() {
                v.check(
                    self.gain_min[i] <= base[i] && base[i] <= self.gain_max[i],
                    &at("gain_max", i),
                    self.gain_max[i],
                    &format!(
                        "must satisfy gain_min[{i}] = {} <= {} = {} <= gain_max[{i}]",
                        self.gain_min[i],
                        k(names[i]),
                        base[i]
                    ),
                );
            }
        }
        for i in 0..2 {
            v.in_range(&at("nn_scale", i), self.nn_scale[i], 1e-12, 1e12, "");
        }
    }
}

/// The RBF network of the FNN-PID (paper eqs. (17)-(22)). Defaults are eq. (22).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RbfSpec {
    /// Learning rate η.
    pub eta: f64,
    /// Momentum factor α.
    pub alpha: f64,
    /// Initial output weights W (6 nodes).
    #[serde(deserialize_with = "super::fixed::exact")]
    pub weights: [f64; 6],
    /// Initial widths B (6 nodes), > 0.
    #[serde(deserialize_with = "super::fixed::exact")]
    pub widths: [f64; 6],
    /// Initial centres C: one row per node, 3 inputs.
    #[serde(deserialize_with = "super::fixed::exact")]
    pub centres: [[f64; 3]; 6],
    /// Smallest width a node may shrink to (keeps 1/b² finite).
    pub min_width: f64,
    /// Largest |∂y/∂u| used by the gain correction (normalised units).
    pub max_jacobian: f64,
}

/// Eq. (22): initial weights.
pub const PAPER_W: [f64; 6] = [-0.6132, -0.9216, 0.1835, 0.6783, -0.2210, -0.3275];
/// Eq. (22): initial widths.
pub const PAPER_B: [f64; 6] = [1.5039, 0.3736, 2.6521, 2.4361, 0.2505, 1.5362];
/// Eq. (22): initial centres, node by node (the transpose of the printed 3×6 matrix).
pub const PAPER_C: [[f64; 3]; 6] = [
    [0.5862, -1.0356, -2.1452],
    [0.6302, -0.2987, -0.2098],
    [-0.8965, 1.0536, 1.8364],
    [-2.0464, 0.5626, 2.6869],
    [-1.8435, 2.3748, 1.0592],
    [1.6532, 0.5032, 2.1782],
];

impl Default for RbfSpec {
    fn default() -> Self {
        Self {
            eta: 0.25,
            alpha: 0.04,
            weights: PAPER_W,
            widths: PAPER_B,
            centres: PAPER_C,
            min_width: 0.05,
            max_jacobian: 10.0,
        }
    }
}

impl RbfSpec {
    pub(super) fn validate(&self, v: &mut Validator) {
        v.in_range("controller.rbf.eta", self.eta, 0.0, 10.0, "");
        v.in_range("controller.rbf.alpha", self.alpha, 0.0, 0.99, "");
        v.finite_all("controller.rbf.weights", &self.weights);
        let min_ok = v.in_range("controller.rbf.min_width", self.min_width, 1e-6, 1e3, "");
        for (j, b) in self.widths.iter().enumerate() {
            let key = format!("controller.rbf.widths[{j}]");
            if v.finite(&key, *b) && min_ok {
                v.check(
                    *b >= self.min_width,
                    &key,
                    b,
                    "must be >= controller.rbf.min_width",
                );
            }
        }
        for (j, c) in self.centres.iter().enumerate() {
            v.finite_all(&format!("controller.rbf.centres[{j}]"), c);
        }
        v.in_range(
            "controller.rbf.max_jacobian",
            self.max_jacobian,
            0.0,
            1e6,
            "",
        );
    }
}

impl ChannelSpec {
    /// The tuned trajectory channel of `scenarios/paper.toml` (docs/MODEL.md (Part II)).
    pub fn default_position() -> Self {
        Self {
            kp: 1.0e4,
            ki: 4.0e5,
            kd: 80.0,
            e_scale: 3.0e4,
            ec_scale: 1.5e3,
            fuzzy_scale: [1.0e4, 2.0e6, 20.0],
            nn_rate: [20.0, 20.0, 0.0],
            nn_scale: [1.0, 0.05],
            gain_min: [5.0e3, 2.0e5, 40.0],
            gain_max: [2.0e4, 8.0e5, 120.0],
            derivative_filter_s: 0.0,
        }
    }

    /// The tuned force channel of `scenarios/paper.toml` (docs/MODEL.md (Part II)).
    pub fn default_force() -> Self {
        Self {
            kp: 1.0e-4,
            ki: 1.5e-3,
            kd: 2.0e-6,
            e_scale: 0.3,
            ec_scale: 0.03,
            fuzzy_scale: [2.0e-4, 1.0e-2, 1.0e-6],
            nn_rate: [0.0, 30.0, 0.0],
            nn_scale: [1.0e-3, 10.0],
            gain_min: [0.0, 5.0e-4, 0.0],
            gain_max: [3.0e-4, 4.5e-3, 1.0e-5],
            derivative_filter_s: 0.01,
        }
    }
}
