//! The derived envelope: what the linearised normal-axis model (docs/MODEL.md
//! §23) predicts for one law on one cell, and why a cell lies outside it.

use shared::scenario::ControllerKind;
use shared::Scenario;

use report::table::fmt_num;
use runfolder::metrics::SETTLING_BAND;

/// What the linearised normal-axis model predicts for one law on one cell
/// (docs/MODEL.md §23).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// Spectral radius of the sampled closed loop (< 1: stable).
    pub radius: f64,
    /// Predicted standard deviation of the true contact force due to sensor
    /// noise (N), 0 without noise.
    pub force_noise_n: f64,
    /// Normal shift the set-point needs on the softest material (m).
    pub travel_m: f64,
    /// The force loop's bound on it (m).
    pub bound_m: f64,
}

/// Largest predicted peak of the measured force error allowed in the band:
/// this many σ (4.5 σ: the largest of some 10⁴-10⁵ samples) of measured plus
/// true noise must stay inside the settling band ([`SETTLING_BAND`]) of the
/// set-point.
pub const NOISE_PEAK_SIGMAS: f64 = 4.5;

impl Prediction {
    /// Why the cell lies outside the derived envelope, if it does.
    pub fn outside(&self, noise: f64, f_ref: f64) -> Option<String> {
        if self.travel_m > self.bound_m {
            return Some(format!(
                "travel ({} mm > force_bound {} mm)",
                fmt_num(1e3 * self.travel_m),
                fmt_num(1e3 * self.bound_m)
            ));
        }
        if self.radius >= 1.0 || self.radius.is_nan() {
            return Some(format!("unstable (ρ = {:.3})", self.radius));
        }
        let peak = NOISE_PEAK_SIGMAS * (noise * noise + self.force_noise_n.powi(2)).sqrt();
        if peak > SETTLING_BAND * f_ref {
            return Some(format!(
                "noise ({NOISE_PEAK_SIGMAS}σ = {} N)",
                fmt_num(peak)
            ));
        }
        None
    }
}

/// The warning `fnnpid sim` and `fnnpid run` print before they start when the
/// linearised normal-axis model puts `kind` on `scenario` outside its
/// envelope (unstable, out of travel, or too noisy to settle); `None` inside
/// it, and for the `none` law (no force loop). A warning, not an error: the
/// model is an approximation, and an unstable run is a valid experiment.
pub fn envelope_warning(scenario: &Scenario, kind: ControllerKind) -> Option<String> {
    if kind == ControllerKind::None {
        return None;
    }
    let why = predict(scenario, kind).outside(
        scenario.sensor.noise_std,
        scenario.controller.force_setpoint,
    )?;
    Some(format!(
        "warning: the linearised force loop (docs/MODEL.md §23) puts {kind} outside its \
         envelope on this scenario: {why}; expect the force not to settle"
    ))
}

/// The effective mass (kg) of the arm along unit direction `n` at joint
/// angles `q`: 1 / (nᵀ J M⁻¹ Jᵀ n).
pub fn effective_mass(arm: &shared::scenario::ArmParams, q: [f64; 2], n: [f64; 2]) -> f64 {
    let a = plant_sim::model::Arm::new(arm);
    let q = nalgebra::Vector2::new(q[0], q[1]);
    let j = a.jacobian(&q);
    let minv = a
        .mass(&q)
        .try_inverse()
        .unwrap_or_else(nalgebra::Matrix2::zeros);
    let n = nalgebra::Vector2::new(n[0], n[1]);
    let lambda = n.dot(&(j * minv * j.transpose() * n));
    if lambda > 0.0 {
        1.0 / lambda
    } else {
        f64::INFINITY
    }
}

/// The factor the law's delay schedule puts on the trajectory channel's
/// gains in `scenario` ([`controller::law::delay::delay_scale`]): at the loop
/// delay of `plant_sim`, 1 + `[device] command_delay_periods` (the state
/// reports the command it applied, so the controller measures that), on the
/// base Kd and the smallest tip mass of the controller's arm model at the
/// initial pose; 1 with `controller.delay.schedule = false`.
pub fn trajectory_delay_scale(scenario: &Scenario) -> f64 {
    use controller::law::delay::{delay_scale, smallest_tip_mass};
    let c = &scenario.controller;
    if !c.delay.schedule {
        return 1.0;
    }
    let arm = plant_sim::model::Arm::new(c.model.arm.as_ref().unwrap_or(&scenario.arm));
    let q = nalgebra::Vector2::new(scenario.initial.q[0], scenario.initial.q[1]);
    let mass = smallest_tip_mass(&arm, &q, &arm.jacobian(&q));
    let loop_delay = 1.0 + f64::from(scenario.device.command_delay_periods);
    delay_scale(loop_delay, scenario.timing.period_s, c.position.kd, mass)
}

/// The sampled closed loop of the normal axis, linearised about the set-point
/// on a surface of stiffness `k` (the stiffest material of the cell), with
/// the force gains the law uses there (the fixed PID: the file's; the
/// adaptive laws: scaled by [`controller::law::stiffness::gain_scale`] at a
/// converged estimate, per gain by `gain_factors`; fuzzy and network
/// corrections left out) and the trajectory channel's gains under the delay
/// schedule ([`controller::law::delay::delay_gains`] at
/// [`trajectory_delay_scale`], every law). State per
/// tick: penetration x and its rate v (mass m_n on the surface's spring and
/// damper, integrated exactly over the period with the command held), the
/// previous force error and the filtered error rate, the force and position
/// integrals, and the `delay` commands in flight. The measured force is
/// k·x + noise; the noise enters the force error and the contact
/// feed-forward.
pub fn predict(scenario: &Scenario, kind: ControllerKind) -> Prediction {
    use nalgebra::{DMatrix, DVector};
    let c = &scenario.controller;
    let sf = &scenario.surface;
    let k = sf
        .segments
        .iter()
        .map(|s| s.stiffness)
        .fold(sf.stiffness, f64::max);
    let d = sf.damping;
    let t = scenario.timing.period_s;
    let m = effective_mass(&scenario.arm, scenario.initial.q, sf.unit_normal());
    let delay = scenario.device.command_delay_periods as usize;
    let scale = if c.stiffness.enabled
        && matches!(kind, ControllerKind::FuzzyPid | ControllerKind::FnnPid)
    {
        controller::law::stiffness::gain_scale(&c.stiffness, t, k)
    } else {
        1.0
    };
    let f = controller::law::stiffness::gain_factors(scale);
    let gf = [c.force.kp * f[0], c.force.ki * f[1], c.force.kd * f[2]];
    let gp =
        controller::law::delay::delay_gains(c.position.base(), trajectory_delay_scale(scenario));
    let tau_f = c.force.derivative_filter_s;
    let a_f = if tau_f > 0.0 { t / (tau_f + t) } else { 1.0 };
    let ff = if c.contact_feedforward { 1.0 } else { 0.0 };
    // Exact one-period response of m ẍ = −k x − d ẋ + u (u held).
    let sub = 200;
    let h = t / f64::from(sub);
    let flow = |x: f64, v: f64, u: f64| (v, (-k * x - d * v + u) / m);
    let period = |x0: f64, v0: f64, u: f64| {
        let (mut x, mut v) = (x0, v0);
        for _ in 0..sub {
            let k1 = flow(x, v, u);
            let k2 = flow(x + 0.5 * h * k1.0, v + 0.5 * h * k1.1, u);
            let k3 = flow(x + 0.5 * h * k2.0, v + 0.5 * h * k2.1, u);
            let k4 = flow(x + h * k3.0, v + h * k3.1, u);
            x += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            v += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        }
        (x, v)
    };
    // State: [x, v, e_prev, D, I_f, I_p, u_1 … u_delay].
    let dim = 6 + delay;
    let step = |s: &DVector<f64>, noise: f64| -> DVector<f64> {
        let (x, v, e_prev, dd, i_f, i_p) = (s[0], s[1], s[2], s[3], s[4], s[5]);
        let f_meas = k * x + noise;
        let e = -f_meas;
        let dn = dd + a_f * ((e - e_prev) / t - dd);
        let i_f1 = i_f + gf[1] * e * t;
        let delta = gf[0] * e + i_f1 + gf[2] * dn;
        let e_p = delta - x;
        let de_p = gf[1] * e - v;
        let i_p1 = i_p + gp[1] * e_p * t;
        let u_new = gp[0] * e_p + i_p1 + gp[2] * de_p + ff * f_meas;
        let mut out = DVector::zeros(dim);
        let u_applied = if delay == 0 { u_new } else { s[6 + delay - 1] };
        let (x1, v1) = period(x, v, u_applied);
        out[0] = x1;
        out[1] = v1;
        out[2] = e;
        out[3] = dn;
        out[4] = i_f1;
        out[5] = i_p1;
        if delay > 0 {
            out[6] = u_new;
            for j in 1..delay {
                out[6 + j] = s[6 + j - 1];
            }
        }
        out
    };
    let mut a = DMatrix::zeros(dim, dim);
    for j in 0..dim {
        let mut e = DVector::zeros(dim);
        e[j] = 1.0;
        a.set_column(j, &step(&e, 0.0));
    }
    let b = step(&DVector::zeros(dim), 1.0);
    let radius = a
        .clone()
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    let noise = scenario.sensor.noise_std;
    let force_noise_n = if radius < 1.0 && noise > 0.0 {
        // Stationary covariance Σ = A Σ Aᵀ + B Bᵀ by doubling.
        let mut sigma = &b * b.transpose();
        let mut an = a.clone();
        for _ in 0..40 {
            sigma = &sigma + &an * &sigma * an.transpose();
            an = &an * &an;
        }
        k * sigma[(0, 0)].max(0.0).sqrt() * noise
    } else {
        0.0
    };
    let k_soft = sf
        .segments
        .iter()
        .map(|s| s.stiffness)
        .fold(sf.stiffness, f64::min);
    Prediction {
        radius,
        force_noise_n,
        travel_m: c.force_setpoint / k_soft,
        bound_m: c.force_bound,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(name: &str) -> Scenario {
        let path = format!("{}/../../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        Scenario::load(&path).expect("a shipped scenario")
    }

    #[test]
    fn warns_where_the_model_is_outside_and_only_there() {
        let paper = scenario("paper");
        for kind in ControllerKind::ALL {
            assert_eq!(envelope_warning(&paper, kind), None, "{kind}");
        }
        let w = envelope_warning(&scenario("stiff-noisy"), ControllerKind::Pid)
            .expect("the PID is unstable on the stiff surface");
        assert!(
            w.starts_with("warning: ") && w.contains("pid") && w.contains("unstable"),
            "{w}"
        );
        let mut spec = paper.spec().clone();
        spec.sensor.noise_std = 1.0;
        let noisy = Scenario::from_spec(spec, "noisy paper").expect("valid");
        let w = envelope_warning(&noisy, ControllerKind::FnnPid).expect("too noisy to settle");
        assert!(w.contains("noise"), "{w}");
        assert_eq!(envelope_warning(&noisy, ControllerKind::None), None);
    }

    /// The paper scenario with `d` periods of command delay, 1 s.
    fn delayed(d: u32) -> Scenario {
        let mut spec = scenario("paper").spec().clone();
        spec.device.command_delay_periods = d;
        spec.timing.duration_s = 1.0;
        Scenario::from_spec(spec, "delayed paper").expect("valid")
    }

    #[test]
    fn the_delay_factor_is_the_one_the_law_runs_with() {
        assert_eq!(trajectory_delay_scale(&delayed(0)), 1.0);
        // 8: beyond the knee of the schedule (its shape changes).
        for d in [1, 2, 3, 8] {
            let s = delayed(d);
            let want = trajectory_delay_scale(&s);
            assert!(want < 1.0, "delay {d}: {want}");
            // The fixed PID's trajectory gains are the file's under the
            // schedule: once the delay is measured, at the start pose, they
            // are the model's.
            let recs = sim::run_collect(&s, ControllerKind::Pid).expect("runs");
            let model = controller::law::delay::delay_gains(s.controller.position.base(), want);
            let r = &recs[200];
            for (g, m) in r.gains_position.iter().zip(model) {
                assert!((g / m - 1.0).abs() < 0.01, "delay {d}: {g} vs {m}");
            }
        }
        let mut spec = delayed(2).spec().clone();
        spec.controller.delay.schedule = false;
        let off = Scenario::from_spec(spec, "unscheduled").expect("valid");
        assert_eq!(trajectory_delay_scale(&off), 1.0);
    }
}
