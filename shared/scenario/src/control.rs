//! The `[controller]` table: which law runs and its parameters, the
//! stiffness schedule of the adaptive laws and the controller's own model.
//! The channels' gains and the RBF network are [`super::channel`]'s, the
//! reference [`super::trajectory`]'s.
//!
//! The three laws (PID, fuzzy PID, FNN-PID) share one [`ControllerSpec`]: the
//! same base gains, feed-forward and force-loop bound; they differ only in how
//! the gains in use are set (see `docs/MODEL.md (Part II)`). Every number is checked by
//! [`ControllerSpec::validate`], and unknown keys are refused.

use serde::{Deserialize, Serialize};

use super::{ArmParams, ChannelSpec, RbfSpec, Validator};

/// Which control law runs: the one type every command line parses
/// (`--controller`, with the `clap` feature) and the scenario file names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Zero torque.
    None,
    /// Fixed-gain PID on both channels.
    Pid,
    /// PID with gains corrected by the fuzzy rules of Table 2.
    FuzzyPid,
    /// Fuzzy PID refined online by the RBF network (the paper's controller).
    FnnPid,
}

impl ControllerKind {
    /// Every kind, in the order reports list them.
    pub const ALL: [ControllerKind; 4] = [Self::None, Self::Pid, Self::FuzzyPid, Self::FnnPid];

    /// The name used on the command line and in the scenario file.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Pid => "pid",
            Self::FuzzyPid => "fuzzy-pid",
            Self::FnnPid => "fnn-pid",
        }
    }
}

contract::by_name!(ControllerKind, "controller", name);

/// The control law and its parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Which law runs (the command line can override it).
    pub kind: ControllerKind,
    /// Torque saturation per joint (N·m): |τ_i| <= torque_limit.
    pub torque_limit: f64,
    /// Contact force set-point (N).
    #[serde(default)]
    pub force_setpoint: f64,
    /// Largest shift (m) the force loop may give the position reference along
    /// the surface normal: |δ| <= force_bound.
    #[serde(default = "default_force_bound")]
    pub force_bound: f64,
    /// Stop integrating while the torque (or δ) is saturated.
    #[serde(default = "super::yes")]
    pub anti_windup: bool,
    /// Feed-forward of the measured contact force, τ += Jᵀ·(−f_n·n): cancels
    /// the contact term of eq. (14) so the position loop sees the free arm.
    #[serde(default = "super::yes")]
    pub contact_feedforward: bool,
    /// Trajectory (position) channel, applied to the tangential and normal axes.
    #[serde(default = "ChannelSpec::default_position")]
    pub position: ChannelSpec,
    /// Constant-force channel.
    #[serde(default = "ChannelSpec::default_force")]
    pub force: ChannelSpec,
    /// The RBF network (FNN-PID only).
    #[serde(default)]
    pub rbf: RbfSpec,
    /// Online stiffness estimate on which the force gains are scheduled
    /// (fuzzy PID and FNN-PID only; the fixed PID ignores it).
    #[serde(default)]
    pub stiffness: StiffnessSpec,
    /// What the controller believes about the arm and the surface when it
    /// differs from the plant (default: the plant's own parameters).
    #[serde(default)]
    pub model: ModelSpec,
    /// The loop delay the laws schedule their gains on (docs/MODEL.md,
    /// "Delay").
    #[serde(default)]
    pub delay: DelaySpec,
}

/// The loop delay: periods from the state a command answers to the first
/// state produced with that command applied (1 for a device that applies
/// each command over the period after the state it answers). A device that
/// reports the command it applied (`PlantState::applied_age`, flag
/// `APPLIED_REPORTED`) is measured online; for one that does not, the laws
/// use `declared_periods`, and the controller warns once.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DelaySpec {
    /// The loop delay (periods, >= 1) assumed when the device does not
    /// report which command it applied.
    pub declared_periods: u32,
    /// Whether the laws schedule their gains on the delay (off: the gains
    /// are the tuned ones whatever the delay).
    pub schedule: bool,
}

/// Largest loop delay the laws schedule for (periods): a longer measured
/// delay counts as this many.
pub const MAX_LOOP_DELAY: u32 = 64;

impl Default for DelaySpec {
    fn default() -> Self {
        Self {
            declared_periods: 1,
            schedule: true,
        }
    }
}

impl DelaySpec {
    fn validate(&self, v: &mut Validator) {
        v.check(
            (1..=MAX_LOOP_DELAY).contains(&self.declared_periods),
            "controller.delay.declared_periods",
            self.declared_periods,
            &format!("must be between 1 and {MAX_LOOP_DELAY} periods"),
        );
    }
}

/// The stiffness estimator of the adaptive laws and the schedule of their
/// force gains on its estimate k̂ (docs/MODEL.md §21). With r and r_h the
/// references at the control period T (`reference · reference_period_s / T`,
/// likewise `reference_high`), the scale is `min(r/k̂, max_scale)` below r, 1
/// from r to r_h, `r_h/k̂` above r_h (`controller::law::stiffness::gain_scale`);
/// Kp and Kd take it only where it is below 1, Ki only where it is above
/// (`controller::law::stiffness::gain_factors`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StiffnessSpec {
    /// Whether the fuzzy PID and the FNN-PID scale their force gains on the
    /// estimate (the estimator runs only then).
    pub enabled: bool,
    /// The stiffness (N/m) the force channel's gains are tuned for (the lower
    /// end of the plateau where the scale is 1); also the estimate before
    /// the first contact.
    pub reference: f64,
    /// Up to this stiffness (N/m, >= reference) the tuned gains are kept
    /// (scale 1); above it Kp and Kd fall as `reference_high / k̂`. Default:
    /// `reference` (no plateau).
    pub reference_high: f64,
    /// The control period (s) at which `reference` and `reference_high`
    /// hold: at period T both are multiplied by `reference_period_s / T`, so
    /// the loop gain per sample is kept.
    pub reference_period_s: f64,
    /// Largest gain scale, below `reference`: on soft surfaces Ki rises as
    /// `reference / k̂` up to this factor (Kp and Kd keep the tuned values).
    pub max_scale: f64,
    /// Forgetting time constant of the least-squares fit (s); shorter than a
    /// period acts as one period.
    pub time_constant_s: f64,
    /// Prior standard deviation of the estimate (N/m per N of force noise):
    /// bounds the fit's covariance, so a tick without motion moves it little.
    pub prior_std: f64,
    /// Smallest estimate used (N/m).
    pub min: f64,
    /// Largest estimate used (N/m).
    pub max: f64,
    /// Ticks count only while both forces exceed this fraction of the set-point.
    pub contact_fraction: f64,
    /// Ticks count only while |f_ref − f_n| exceeds this fraction of the
    /// set-point (dead zone: no learning from noise at rest).
    pub dead_zone: f64,
}

impl Default for StiffnessSpec {
    fn default() -> Self {
        Self {
            enabled: true,
            reference: 1e4,
            reference_high: 1e4,
            reference_period_s: 1e-3,
            max_scale: 1.25,
            time_constant_s: 0.1,
            prior_std: 1e6,
            min: 1e2,
            max: 1e7,
            contact_fraction: 0.1,
            dead_zone: 0.05,
        }
    }
}

impl StiffnessSpec {
    fn validate(&self, v: &mut Validator) {
        let k = |f: &str| format!("controller.stiffness.{f}");
        let lo = v.in_range(&k("min"), self.min, 1.0, 1e9, "N/m");
        let hi = v.in_range(&k("max"), self.max, 1.0, 1e9, "N/m");
        if lo && hi {
            v.check(
                self.min <= self.max,
                &k("max"),
                self.max,
                &format!("must be >= controller.stiffness.min = {}", self.min),
            );
        }
        if v.in_range(&k("reference"), self.reference, 1.0, 1e9, "N/m") && lo && hi {
            v.check(
                self.min <= self.reference && self.reference <= self.max,
                &k("reference"),
                self.reference,
                &format!(
                    "must lie within controller.stiffness.min = {} … max = {}",
                    self.min, self.max
                ),
            );
        }
        // Shorter than a period acts as one period (the estimator clamps it),
        // so a scenario with a long period stays valid with the default.
        v.in_range(&k("time_constant_s"), self.time_constant_s, 0.0, 1e3, "s");
        if v.in_range(&k("reference_high"), self.reference_high, 1.0, 1e9, "N/m") {
            v.check(
                self.reference_high >= self.reference,
                &k("reference_high"),
                self.reference_high,
                &format!(
                    "must be >= controller.stiffness.reference = {}",
                    self.reference
                ),
            );
        }
        v.in_range(
            &k("reference_period_s"),
            self.reference_period_s,
            1e-6,
            1.0,
            "s",
        );
        v.in_range(&k("max_scale"), self.max_scale, 1.0, 1e3, "");
        v.in_range(&k("prior_std"), self.prior_std, 1.0, 1e12, "N/m");
        v.in_range(&k("contact_fraction"), self.contact_fraction, 0.0, 1.0, "");
        v.in_range(&k("dead_zone"), self.dead_zone, 0.0, 1.0, "");
    }
}

/// The controller's own model of the arm and the surface (docs/MODEL.md §22).
/// Absent keys mean "the plant's value": a scenario without this table gives
/// the controller the exact model, as before.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelSpec {
    /// Arm parameters the controller uses for gravity and kinematics.
    pub arm: Option<ArmParams>,
    /// Surface normal the controller believes (normalised on use). No
    /// offset: nothing the controller computes depends on where the surface
    /// lies (docs/MODEL.md §22).
    #[serde(deserialize_with = "super::fixed::exact")]
    pub surface_normal: Option<[f64; 2]>,
}

impl ModelSpec {
    fn validate(&self, v: &mut Validator) {
        if let Some(arm) = &self.arm {
            let mut inner = Validator::default();
            arm.validate(&mut inner);
            if let Err(errs) = inner.finish() {
                for e in errs {
                    v.fail(&format!("controller.model.{}", e.key), &e.value, &e.rule);
                }
            }
        }
        if let Some(n) = self.surface_normal {
            let key = "controller.model.surface_normal";
            if v.finite_all(key, &n) {
                v.check(
                    n[0].hypot(n[1]) > 1e-12,
                    key,
                    format!("{n:?}"),
                    "must be non-zero (it is normalised)",
                );
            }
        }
    }

    /// The believed unit normal, or `plant` when none is given.
    pub fn unit_normal(&self, plant: [f64; 2]) -> [f64; 2] {
        self.surface_normal
            .map_or(plant, super::surface::normalised)
    }
}

/// Default force-loop bound (m): room for 20 N on a 2e3 N/m surface (10 mm).
pub const DEFAULT_FORCE_BOUND: f64 = 0.015;

fn default_force_bound() -> f64 {
    DEFAULT_FORCE_BOUND
}

impl ControllerSpec {
    pub(super) fn validate(&self, v: &mut Validator) {
        v.in_range(
            "controller.torque_limit",
            self.torque_limit,
            1e-9,
            1e6,
            "N·m",
        );
        v.in_range(
            "controller.force_setpoint",
            self.force_setpoint,
            0.0,
            1e4,
            "N",
        );
        v.in_range("controller.force_bound", self.force_bound, 0.0, 1.0, "m");
        self.position.validate(v, "position");
        self.force.validate(v, "force");
        self.rbf.validate(v);
        self.stiffness.validate(v);
        self.model.validate(v);
        self.delay.validate(v);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> ControllerSpec {
        ControllerSpec {
            kind: ControllerKind::FnnPid,
            torque_limit: 20.0,
            force_setpoint: 10.0,
            force_bound: DEFAULT_FORCE_BOUND,
            anti_windup: true,
            contact_feedforward: true,
            position: ChannelSpec::default_position(),
            force: ChannelSpec::default_force(),
            rbf: RbfSpec::default(),
            stiffness: StiffnessSpec::default(),
            model: ModelSpec::default(),
            delay: DelaySpec::default(),
        }
    }

    fn errors(s: &ControllerSpec) -> Vec<String> {
        let mut v = Validator::default();
        s.validate(&mut v);
        match v.finish() {
            Ok(()) => Vec::new(),
            Err(e) => e.iter().map(ToString::to_string).collect(),
        }
    }

    #[test]
    fn defaults_are_valid_and_rbf_defaults_are_eq_22() {
        assert!(errors(&spec()).is_empty(), "{:?}", errors(&spec()));
        let r = RbfSpec::default();
        assert_eq!((r.eta, r.alpha), (0.25, 0.04));
        assert_eq!(r.weights[0], -0.6132);
        assert_eq!(r.widths[5], 1.5362);
        // Column 4 of the printed 3×6 matrix is node 4's centre.
        assert_eq!(r.centres[3], [-2.0464, 0.5626, 2.6869]);
    }

    #[test]
    fn errors_name_key_value_and_rule() {
        let mut s = spec();
        s.torque_limit = -1.0;
        s.force.gain_max[1] = 1e-4; // below ki
        s.rbf.widths[2] = 0.01; // below min_width
        s.position.e_scale = f64::NAN;
        let e = errors(&s);
        assert_eq!(e.len(), 4, "{e:#?}");
        assert!(
            e[0].contains("`controller.torque_limit`") && e[0].contains("-1"),
            "{}",
            e[0]
        );
        assert!(e
            .iter()
            .any(|x| x.contains("`controller.position.e_scale`") && x.contains("finite")));
        assert!(e
            .iter()
            .any(|x| x.contains("`controller.force.gain_max[1]`") && x.contains("<= gain_max[1]")));
        assert!(e
            .iter()
            .any(|x| x.contains("`controller.rbf.widths[2]`") && x.contains("min_width")));
    }

    #[test]
    fn unknown_keys_are_refused() {
        let text = "kind = \"pid\"\ntorque_limit = 1.0\nforce_bound = 0.01\nforce_setpont = 3.0\n";
        let err = toml::from_str::<ControllerSpec>(text).expect_err("typo must fail");
        assert!(err.to_string().contains("force_setpont"), "{err}");
        let text = "kind = \"pid\"\ntorque_limit = 1.0\n[position]\nkp = 1.0\n";
        assert!(toml::from_str::<ControllerSpec>(text).is_err());
    }

    #[test]
    fn kind_names_round_trip() {
        for k in ControllerKind::ALL {
            assert_eq!(k.name().parse::<ControllerKind>(), Ok(k));
        }
        assert!("fnn".parse::<ControllerKind>().is_err());
    }
}
