//! The `[timing]` and `[device]` tables: control period, integration
//! substeps and run length, the simulated device's command delay, and the
//! rule that the RK4 step resolves the stiffest mode of arm and surface.

use serde::{Deserialize, Serialize};

use super::{ArmParams, SurfaceParams, Validator};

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

/// How far (relative) `timing.duration_s / timing.period_s` may lie from a
/// whole number of periods: floating-point noise, not a fraction of a period.
pub const WHOLE_PERIODS_TOLERANCE: f64 = 1e-9;

/// `x` to 12 significant digits, shortest form (`10.001`, not
/// `10.001000000000001`).
fn shown(x: f64) -> String {
    let rounded: f64 = format!("{x:.11e}").parse().unwrap_or(x);
    format!("{rounded}")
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
            if v.check(
                (1.0..=1e10).contains(&ticks),
                "timing.duration_s",
                self.duration_s,
                "must hold between 1 and 1e10 control periods",
            ) {
                self.validate_whole_periods(v, ticks);
            }
        }
    }

    /// The run is a whole number of periods: `duration_s / period_s` within
    /// [`WHOLE_PERIODS_TOLERANCE`] (relative) of an integer, so that
    /// [`ScenarioSpec::ticks`](super::ScenarioSpec::ticks) only removes
    /// floating-point noise (`10.0 / 0.001` is 10000.000000000002) and never
    /// lengthens or shortens the run the file asks for.
    fn validate_whole_periods(&self, v: &mut Validator, ticks: f64) {
        let whole = ticks.round();
        if (ticks - whole).abs() <= WHOLE_PERIODS_TOLERANCE * whole {
            return;
        }
        let (lo, hi) = (ticks.floor().max(1.0), ticks.ceil());
        v.fail(
            "timing.duration_s",
            self.duration_s,
            &format!(
                "must be a whole number of control periods: timing.duration_s / timing.period_s = {} / {} = {} periods; \
                 the nearest valid durations are {} s ({lo} ticks) and {} s ({hi} ticks)",
                self.duration_s,
                self.period_s,
                shown(ticks),
                shown(lo * self.period_s),
                shown(hi * self.period_s),
            ),
        );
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
