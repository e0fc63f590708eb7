//! How a channel's gains are set: the one place where the three controllers
//! differ. With base gains K0, output scaling s and bounds [Kmin, Kmax]:
//!
//! * PID:       `K = K0`;
//! * fuzzy PID: `K = clamp(K0 + s ⊙ ΔK_fuzzy(ē, ēc), Kmin, Kmax)`;
//! * FNN-PID:   `K = clamp(K0 + s ⊙ ΔK_fuzzy(ē, ēc) + ΔK_nn, Kmin, Kmax)`,
//!
//! where ē = clamp(e_scale·e, ±3), ēc = clamp(ec_scale·de/dt, ±3), and ΔK_nn is
//! the network's online correction, integrated every tick:
//!
//! `ΔK_nn += T · r ⊙ (Kmax − Kmin) · ē · |∂y/∂u| · [ē, ēi, ēc]`,
//! clamped to ±(Kmax − Kmin),
//!
//! i.e. gradient descent on ½e² through the positional PID's sensitivities
//! ∂u/∂(Kp, Ki, Kd) = (e, ∫e, de/dt) (normalised: ēi = clamp(e_scale·∫e dt / 1 s, ±3)),
//! with the plant sensitivity ∂y/∂u taken from the RBF identifier (eq. (21)).
//! The identifier is trained each tick on x = [u(k−1), y(k−1), y(k−2)] →
//! y(k) (normalised by `nn_scale`), and its Jacobian is taken at
//! [u(k−1), y(k), y(k−1)]. Only its magnitude is used, capped at
//! `rbf.max_jacobian`: the sign of each channel's plant is known by
//! construction (a deeper reference raises the force; a tangential force moves
//! the tip along the tangent), the identifier supplies how strongly.

use scenario::{ChannelSpec, ControllerKind, RbfSpec};

use super::fuzzy::FuzzyTuner;
use super::rbf::Rbf;
use super::stiffness::gain_factors;

/// What one channel sees at one tick, in its own physical units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChannelSignals {
    /// Error e = reference − measured.
    pub e: f64,
    /// Its rate de/dt.
    pub ec: f64,
    /// Its integral ∫e dt.
    pub integral: f64,
    /// The channel's previous output u(k−1).
    pub u_prev: f64,
    /// The channel's measured output y(k).
    pub y: f64,
}

/// How far the adaptive parts take part this tick (recovery,
/// [`super::recovery`]): the weight of the fuzzy correction (0 … 1) and
/// whether the network learns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tuning {
    /// Weight of the fuzzy correction.
    pub fuzzy_weight: f64,
    /// Whether the network (identifier and correction) learns.
    pub learn: bool,
}

impl Tuning {
    /// Every part at full weight: the law as the paper has it.
    pub const FULL: Tuning = Tuning {
        fuzzy_weight: 1.0,
        learn: true,
    };
}

/// Gain setting of one channel.
#[derive(Debug, Clone)]
pub struct GainTuner {
    kind: ControllerKind,
    base: [f64; 3],
    gmin: [f64; 3],
    gmax: [f64; 3],
    e_scale: f64,
    ec_scale: f64,
    fuzzy_scale: [f64; 3],
    nn_rate: [f64; 3],
    nn_scale: [f64; 2],
    max_jacobian: f64,
    fuzzy: FuzzyTuner,
    rbf: Rbf,
    nn: [f64; 3],
    y_hist: [f64; 2],
    ticks: u64,
    last_jacobian: f64,
}

impl GainTuner {
    /// The tuner of one channel for law `kind`.
    pub fn new(kind: ControllerKind, ch: &ChannelSpec, rbf: &RbfSpec) -> Self {
        Self {
            kind,
            base: ch.base(),
            gmin: ch.gain_min,
            gmax: ch.gain_max,
            e_scale: ch.e_scale,
            ec_scale: ch.ec_scale,
            fuzzy_scale: ch.fuzzy_scale,
            nn_rate: ch.nn_rate,
            nn_scale: ch.nn_scale,
            max_jacobian: rbf.max_jacobian,
            fuzzy: FuzzyTuner::paper(),
            rbf: Rbf::new(rbf),
            nn: [0.0; 3],
            y_hist: [0.0; 2],
            ticks: 0,
            last_jacobian: 0.0,
        }
    }

    /// The base gains K0.
    pub fn base(&self) -> [f64; 3] {
        self.base
    }

    /// The network's accumulated correction ΔK_nn.
    pub fn nn_correction(&self) -> [f64; 3] {
        self.nn
    }

    /// The fuzzy inputs on the universe.
    pub fn universe_inputs(&self, s: &ChannelSignals) -> (f64, f64) {
        (clamp3(self.e_scale * s.e), clamp3(self.ec_scale * s.ec))
    }

    /// The gains to use this tick. Advances the network when the law is FNN-PID.
    pub fn gains(&mut self, s: &ChannelSignals, dt: f64) -> [f64; 3] {
        self.scaled_gains(s, dt, 1.0)
    }

    /// [`Self::gains`] scaled by the force channel's stiffness scale `scale`
    /// ([`super::stiffness::gain_scale`]; 1 for the other channels; not
    /// finite or not positive counts as 1), per gain by
    /// [`super::stiffness::gain_factors`]: Kp and Kd only lowered, Ki only
    /// raised. The network's |∂y/∂u| is multiplied by `scale` itself before
    /// the cap, one factor for the three corrections (which live in the
    /// unscaled gain units), not by the per-gain factors: a correction whose
    /// gain has the factor `scale` (Ki on soft surfaces, Kp and Kd on stiff
    /// ones) learns at the rate it has at the reference stiffness, the
    /// others (factor 1) `scale` times faster or slower. The envelope sweep
    /// of docs/RESULTS.md was run this way.
    pub fn scaled_gains(&mut self, s: &ChannelSignals, dt: f64, scale: f64) -> [f64; 3] {
        self.tuned_gains(s, dt, scale, Tuning::FULL)
    }

    /// [`Self::scaled_gains`] with the adaptive parts weighted by `tuning`.
    /// With [`Tuning::FULL`] the arithmetic is exactly `scaled_gains`'.
    pub fn tuned_gains(
        &mut self,
        s: &ChannelSignals,
        dt: f64,
        scale: f64,
        tuning: Tuning,
    ) -> [f64; 3] {
        let scale = if scale.is_finite() && scale > 0.0 {
            scale
        } else {
            1.0
        };
        let g = self.unscaled_gains(s, dt, scale, tuning);
        if scale == 1.0 {
            g
        } else {
            let f = gain_factors(scale);
            [g[0] * f[0], g[1] * f[1], g[2] * f[2]]
        }
    }

    /// The law's gains before the stiffness scale; `scale` only enters the
    /// network's plant sensitivity.
    fn unscaled_gains(
        &mut self,
        s: &ChannelSignals,
        dt: f64,
        scale: f64,
        tuning: Tuning,
    ) -> [f64; 3] {
        match self.kind {
            ControllerKind::None | ControllerKind::Pid => self.base,
            ControllerKind::FuzzyPid => {
                let f = self.fuzzy_part(s, tuning.fuzzy_weight);
                self.clamp([
                    self.base[0] + f[0],
                    self.base[1] + f[1],
                    self.base[2] + f[2],
                ])
            }
            ControllerKind::FnnPid => {
                let f = self.fuzzy_part(s, tuning.fuzzy_weight);
                self.learn(s, dt, scale, tuning.learn);
                self.clamp([
                    self.base[0] + f[0] + self.nn[0],
                    self.base[1] + f[1] + self.nn[1],
                    self.base[2] + f[2] + self.nn[2],
                ])
            }
        }
    }

    fn fuzzy_part(&self, s: &ChannelSignals, weight: f64) -> [f64; 3] {
        if weight <= 0.0 {
            return [0.0; 3];
        }
        let (e, ec) = self.universe_inputs(s);
        let d = self.fuzzy.infer(e, ec);
        let f = [
            self.fuzzy_scale[0] * d[0],
            self.fuzzy_scale[1] * d[1],
            self.fuzzy_scale[2] * d[2],
        ];
        if weight >= 1.0 {
            f
        } else {
            [weight * f[0], weight * f[1], weight * f[2]]
        }
    }

    /// After a disruption: the identifier's input history restarts (its
    /// next two states only fill it), so it never trains on a pair of
    /// samples across the gap. Its weights and the correction are kept.
    pub fn restart(&mut self) {
        self.ticks = 0;
    }

    /// One tick of the network: the identifier's history always moves on;
    /// with `enabled` the identifier trains and the correction integrates.
    fn learn(&mut self, s: &ChannelSignals, dt: f64, plant_scale: f64, enabled: bool) {
        let u = s.u_prev / self.nn_scale[0];
        let y = s.y / self.nn_scale[1];
        if !(u.is_finite() && y.is_finite()) {
            return;
        }
        if !enabled {
            self.ticks = self.ticks.saturating_add(1);
            self.y_hist = [y, self.y_hist[0]];
            return;
        }
        if self.ticks >= 2 {
            self.rbf.train(&[u, self.y_hist[0], self.y_hist[1]], y);
        }
        self.ticks = self.ticks.saturating_add(1);
        let j =
            (self.rbf.jacobian(&[u, y, self.y_hist[0]]).abs() * plant_scale).min(self.max_jacobian);
        self.last_jacobian = if j.is_finite() { j } else { 0.0 };
        self.y_hist = [y, self.y_hist[0]];
        let (e, ec) = self.universe_inputs(s);
        let ei = clamp3(self.e_scale * s.integral);
        let xc = [e, ei, ec];
        for i in 0..3 {
            let span = self.gmax[i] - self.gmin[i];
            let step = dt * self.nn_rate[i] * span * e * self.last_jacobian * xc[i];
            self.nn[i] = (self.nn[i] + step).clamp(-span, span);
        }
    }

    fn clamp(&self, k: [f64; 3]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for i in 0..3 {
            out[i] = if k[i].is_finite() {
                k[i].clamp(self.gmin[i], self.gmax[i])
            } else {
                self.base[i]
            };
        }
        out
    }
}

fn clamp3(x: f64) -> f64 {
    if x.is_finite() {
        x.clamp(-3.0, 3.0)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel() -> ChannelSpec {
        ChannelSpec {
            kp: 1.0,
            ki: 0.5,
            kd: 0.1,
            e_scale: 1.0,
            ec_scale: 1.0,
            fuzzy_scale: [1.0, 1.0, 0.01],
            nn_rate: [1.0, 1.0, 1.0],
            nn_scale: [1.0, 1.0],
            gain_min: [0.5, 0.25, 0.0],
            gain_max: [2.0, 1.0, 0.2],
            derivative_filter_s: 0.0,
        }
    }

    fn sig(e: f64, ec: f64) -> ChannelSignals {
        ChannelSignals {
            e,
            ec,
            integral: 0.0,
            u_prev: 0.1,
            y: 0.2,
        }
    }

    #[test]
    fn pid_gains_are_the_base_gains() {
        let mut t = GainTuner::new(ControllerKind::Pid, &channel(), &RbfSpec::default());
        assert_eq!(t.gains(&sig(2.0, -1.0), 0.001), [1.0, 0.5, 0.1]);
    }

    #[test]
    fn fuzzy_gains_are_base_plus_scaled_table_output() {
        let mut t = GainTuner::new(ControllerKind::FuzzyPid, &channel(), &RbfSpec::default());
        let d = FuzzyTuner::paper().infer(-1.5, 0.5);
        let k = t.gains(&sig(-1.5, 0.5), 0.001);
        assert_eq!(k, [1.0 + d[0], 0.5 + d[1], 0.1 + 0.01 * d[2]]);
    }

    #[test]
    fn fnn_gains_stay_within_bounds_and_learn() {
        let mut t = GainTuner::new(ControllerKind::FnnPid, &channel(), &RbfSpec::default());
        let mut k = [0.0; 3];
        for i in 0..20_000 {
            let s = ChannelSignals {
                e: 3.0,
                ec: 0.0,
                integral: f64::from(i) * 0.001,
                u_prev: 0.5,
                y: 0.2,
            };
            k = t.gains(&s, 0.001);
            for g in 0..3 {
                assert!(k[g] >= channel().gain_min[g] && k[g] <= channel().gain_max[g]);
            }
        }
        // A persistent positive error drives Kp and Ki up (ē·ē > 0, ē·ēi > 0).
        assert!(
            t.nn_correction()[0] > 0.0 && t.nn_correction()[1] > 0.0,
            "{:?}",
            t.nn_correction()
        );
        assert!(k[0] > 1.0);
    }
}
