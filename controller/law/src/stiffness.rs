//! Online estimate of the surface stiffness seen by the force loop, and the
//! gain scale the adaptive laws derive from it.
//!
//! The force channel's plant is, to first order, `f_n = k·(penetration)`: its
//! sensitivity ∂f_n/∂δ is the surface stiffness k, which the paper's RBF
//! identifier estimates only within its normalisation (capped at
//! `rbf.max_jacobian`, about 1e5 N/m with the paper file). This estimator
//! measures it directly from what the controller sees: per tick, the change of
//! the measured normal force against the tip's displacement along the normal
//! and the tangent the controller believes,
//!
//! `Δf_n(k) = k_n·(−n·Δp(k)) + k_t·(t·Δp(k)) + noise`,
//!
//! fitted by recursive least squares with exponential forgetting (time
//! constant `time_constant_s`) and a bounded covariance (no wind-up while the
//! tip is at rest). `k_n` is the stiffness; `k_t` absorbs a surface that is
//! tilted against the believed one (sliding along a tilted surface changes
//! the penetration without any normal motion, which would otherwise read as
//! a soft surface). Only ticks where both forces are above `contact_fraction`
//! of the set-point count (no contact, no information), and only while the
//! force error is outside the dead zone `dead_zone`·f_ref: at rest on the
//! set-point the only motion left is the one the sensor noise causes through
//! the contact feed-forward, which is correlated with the noise in Δf_n and
//! drags a least-squares fit towards zero (measured: 2e5 N/m read as 1.5e4
//! N/m after 1.2 s with 0.05 N noise). A dead zone is the classic
//! robustness modification of an adaptive law.
//!
//! The adaptive laws scale the force-channel gains (base + fuzzy + network,
//! after the clamp to the bounds) by the scale [`gain_scale`] gives at k̂,
//! in three bands (docs/MODEL.md §21): below the reference stiffness r the
//! scale rises as `r/k̂` (at most `max_scale`), on the plateau up to r_h it
//! is 1, above it it falls as `r_h/k̂`. [`gain_factors`] splits it per gain:
//! the proportional and derivative gains only ever fall with it (on stiff
//! surfaces their loop gain per sample `k·Kp` is what limits stability), the
//! integral gain only ever rises with it (on soft surfaces `k·Ki` sets the
//! speed; on stiff ones the integral's loop gain has margin left, and
//! lowering it only made the loop slower than the fixed PID's).
//! Allocation-free, deterministic.

use scenario::StiffnessSpec;

/// Prior standard deviation of the tangential coefficient, relative to the
/// stiffness's: k_t = k·tan(tilt), and 0.1 covers tilts up to 6°.
const TILT_PRIOR: f64 = 0.1;

/// The gain scale the adaptive laws use at control period `dt` on a surface
/// of stiffness `k` (the estimate k̂ once it has converged): with
/// `r = reference·reference_period_s/dt` and `r_h` likewise,
/// `min(r/k, max_scale)` below r, 1 up to r_h, `r_h/k` above.
pub fn gain_scale(spec: &StiffnessSpec, dt: f64, k: f64) -> f64 {
    let (r, rh) = per_period(spec, dt);
    banded(k, r, rh, spec.max_scale)
}

/// The factors `[Kp, Ki, Kd]` of the force gains at gain scale `scale`
/// ([`gain_scale`]): `[min(s, 1), max(s, 1), min(s, 1)]`, so the schedule
/// lowers Kp and Kd on stiff surfaces and raises Ki on soft ones, and never
/// the other way round. Not finite or not positive counts as 1.
pub fn gain_factors(scale: f64) -> [f64; 3] {
    let s = if scale.is_finite() && scale > 0.0 {
        scale
    } else {
        1.0
    };
    [s.min(1.0), s.max(1.0), s.min(1.0)]
}

/// The reference and the upper reference stiffness at period `dt`
/// (`reference·reference_period_s/dt`, likewise `reference_high`), N/m.
fn per_period(spec: &StiffnessSpec, dt: f64) -> (f64, f64) {
    (
        spec.reference * spec.reference_period_s / dt,
        spec.reference_high * spec.reference_period_s / dt,
    )
}

/// The three bands of [`gain_scale`], with the references already at the
/// control period.
fn banded(k: f64, r: f64, rh: f64, max_scale: f64) -> f64 {
    if k < r {
        (r / k).min(max_scale)
    } else if k <= rh {
        1.0
    } else {
        rh / k
    }
}

/// The recursive least-squares stiffness estimator of one force channel.
#[derive(Debug, Clone, PartialEq)]
pub struct StiffnessEstimator {
    reference: f64,
    reference_high: f64,
    max_scale: f64,
    lambda: f64,
    p_max: f64,
    k_min: f64,
    k_max: f64,
    f_min: f64,
    f_ref: f64,
    dead_zone: f64,
    theta: [f64; 2],
    p: [[f64; 2]; 2],
    prev: Option<[f64; 3]>,
    /// Ticks that updated the fit (tests).
    #[cfg(test)]
    updates: u64,
}

impl StiffnessEstimator {
    /// An estimator for period `dt` and force set-point `f_ref`, starting at
    /// the reference stiffness.
    pub fn new(spec: &StiffnessSpec, dt: f64, f_ref: f64) -> Self {
        let tau = spec.time_constant_s.max(dt);
        let p_max = spec.prior_std * spec.prior_std;
        let (reference, reference_high) = per_period(spec, dt);
        Self {
            reference,
            reference_high,
            max_scale: spec.max_scale,
            lambda: (-dt / tau).exp(),
            p_max,
            k_min: spec.min,
            k_max: spec.max,
            f_min: spec.contact_fraction * f_ref.abs(),
            f_ref,
            dead_zone: spec.dead_zone * f_ref.abs(),
            theta: [reference, 0.0],
            p: [[p_max, 0.0], [0.0, TILT_PRIOR * TILT_PRIOR * p_max]],
            prev: None,
            #[cfg(test)]
            updates: 0,
        }
    }

    /// Feeds one tick of consecutive states (tests).
    #[cfg(test)]
    fn update(&mut self, f_n: f64, pn: f64, pt: f64) {
        self.observe(f_n, pn, pt, true);
    }

    /// Feeds one tick: measured normal force `f_n` (N) and the tip position
    /// along the believed normal `pn` and tangent `pt` (m). Fits only when
    /// `consecutive` (this state follows the previous one by exactly one
    /// period); otherwise the state only becomes the start of the next
    /// increment. Increments over a gap, a repeated or an older state mix
    /// periods and were measured to raise the force error under injected
    /// transport faults.
    pub fn observe(&mut self, f_n: f64, pn: f64, pt: f64, consecutive: bool) {
        if !(f_n.is_finite() && pn.is_finite() && pt.is_finite()) {
            return;
        }
        if let (true, Some([f0, n0, t0])) = (consecutive, self.prev) {
            let excited = (self.f_ref - f_n).abs() > self.dead_zone;
            if f_n > self.f_min && f0 > self.f_min && excited {
                self.fit([-(pn - n0), pt - t0], f_n - f0);
            }
        }
        self.prev = Some([f_n, pn, pt]);
    }

    fn fit(&mut self, phi: [f64; 2], y: f64) {
        let p = &self.p;
        let pphi = [
            p[0][0] * phi[0] + p[0][1] * phi[1],
            p[1][0] * phi[0] + p[1][1] * phi[1],
        ];
        let denom = self.lambda + phi[0] * pphi[0] + phi[1] * pphi[1];
        if !(denom.is_finite() && denom > 0.0) {
            return;
        }
        let gain = [pphi[0] / denom, pphi[1] / denom];
        let err = y - (self.theta[0] * phi[0] + self.theta[1] * phi[1]);
        let theta = [self.theta[0] + gain[0] * err, self.theta[1] + gain[1] * err];
        let mut np = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                np[i][j] = (p[i][j] - gain[i] * pphi[j]) / self.lambda;
            }
        }
        // Bounded covariance: without excitation P would grow as λ^−n and one
        // noisy sample would then move the estimate arbitrarily far.
        let cap = [self.p_max, TILT_PRIOR * TILT_PRIOR * self.p_max];
        for i in 0..2 {
            if np[i][i] > cap[i] {
                let s = (cap[i] / np[i][i]).sqrt();
                for j in 0..2 {
                    np[i][j] *= s;
                    np[j][i] *= s;
                }
            }
        }
        if theta
            .iter()
            .chain(np.iter().flatten())
            .all(|v| v.is_finite())
        {
            self.theta = theta;
            self.p = np;
            #[cfg(test)]
            {
                self.updates += 1;
            }
        }
    }

    /// The stiffness estimate k̂ (N/m), within [min, max].
    pub fn stiffness(&self) -> f64 {
        self.theta[0].clamp(self.k_min, self.k_max)
    }

    /// The tangential coefficient k_t (N/m per m of tangential travel).
    #[cfg(test)]
    fn tangential(&self) -> f64 {
        self.theta[1]
    }

    /// The scale of the force gains at the current estimate:
    /// [`gain_scale`] at k̂.
    pub fn gain_scale(&self) -> f64 {
        banded(
            self.stiffness(),
            self.reference,
            self.reference_high,
            self.max_scale,
        )
    }

    /// Ticks that updated the fit.
    #[cfg(test)]
    fn updates(&self) -> u64 {
        self.updates
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> StiffnessSpec {
        StiffnessSpec::default()
    }

    #[test]
    fn recovers_the_stiffness_of_a_pressed_spring() {
        for k in [2e3, 1e4, 3e5, 1e6] {
            let mut e = StiffnessEstimator::new(&spec(), 1e-3, 10.0);
            for i in 0..3000 {
                // Penetration rising and oscillating; force k·δ.
                let d = 10.0 / k * (1.0 + 0.3 * (f64::from(i) * 0.1).sin());
                e.update(k * d, 0.4 - d, 0.7);
            }
            let kh = e.stiffness();
            assert!((kh / k - 1.0).abs() < 2e-2, "{k}: {kh}");
            let want = gain_scale(&spec(), 1e-3, kh);
            assert_eq!(e.gain_scale(), want);
        }
    }

    #[test]
    fn stiff_surfaces_lower_kp_and_kd_soft_ones_raise_ki() {
        assert_eq!(gain_factors(0.25), [0.25, 1.0, 0.25]);
        assert_eq!(gain_factors(2.0), [1.0, 2.0, 1.0]);
        assert_eq!(gain_factors(1.0), [1.0; 3]);
        assert_eq!(gain_factors(f64::NAN), [1.0; 3]);
        assert_eq!(gain_factors(-1.0), [1.0; 3]);
    }

    #[test]
    fn a_tilted_surface_is_not_read_as_a_soft_one() {
        // Sliding along a surface tilted by 2° against the believed normal:
        // the penetration changes with the tangential position.
        let (k, slope) = (1e5, 2f64.to_radians().tan());
        let mut e = StiffnessEstimator::new(&spec(), 1e-3, 10.0);
        for i in 0..2000 {
            let x = 0.7 + 1e-4 * f64::from(i);
            let d = 1e-4 * (1.0 + 0.2 * (f64::from(i) * 0.05).sin());
            let pn = 0.4 - d + slope * (x - 0.7);
            e.update(k * (0.4 - pn + slope * (x - 0.7)), pn, x);
        }
        assert!((e.stiffness() / k - 1.0).abs() < 1e-3, "{}", e.stiffness());
        assert!((e.tangential() / (k * slope) - 1.0).abs() < 1e-3);
    }

    #[test]
    fn no_contact_no_update_and_non_finite_is_ignored() {
        let mut e = StiffnessEstimator::new(&spec(), 1e-3, 10.0);
        for i in 0..100 {
            e.update(0.0, 0.4 - 1e-6 * f64::from(i), 0.7);
        }
        e.update(f64::NAN, 0.3, 0.7);
        assert_eq!(e.updates(), 0);
        assert_eq!(e.stiffness(), spec().reference);
        // At a ten times faster rate the reference is ten times stiffer.
        let fast = StiffnessEstimator::new(&spec(), 1e-4, 10.0);
        assert!((fast.stiffness() / (10.0 * spec().reference) - 1.0).abs() < 1e-12);
    }
}
