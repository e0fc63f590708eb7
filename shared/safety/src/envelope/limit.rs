//! The envelope's limits ([`Limit`]: key, unit, threshold of each) and a
//! limit broken for its hold ([`Violation`], whose `Display` is the run's
//! outcome).

use std::fmt;

use scenario::SafetySpec;
use serde::Serialize;

use super::OUTCOME_PREFIX;

/// One limit of the envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Limit {
    /// |f_ref − f_n| (`safety.force_error_max_n`), once armed.
    ForceError,
    /// f_n (`safety.force_max_n`).
    Force,
    /// The tip's distance from the reference it tracks
    /// (`safety.tracking_error_max_m`).
    TrackingError,
    /// The larger |q̇| of the two joints (`safety.joint_speed_max_rad_s`).
    JointSpeed,
    /// Consecutive torque-saturated ticks (`safety.saturation_max_s`).
    Saturation,
    /// The force error's RMS over the window
    /// (`safety.force_error_rms_max_n`), once the force has reached its
    /// set-point.
    ForceErrorRms,
    /// The share of torque-saturated ticks over the window
    /// (`safety.saturation_duty_max`).
    SaturationDuty,
    /// The force error's RMS over its value one to two windows before
    /// (`safety.force_error_growth_max`), once that one was at least
    /// `safety.force_error_growth_floor_n`.
    ForceErrorGrowth,
    /// The force error's RMS over the window, for
    /// `safety.force_error_rms_hold_s` (`safety.force_error_rms_sustained_n`).
    ForceErrorRmsSustained,
}

impl Limit {
    /// Every limit, in the order [`Envelope::check`] reports them when
    /// several are broken on one tick.
    pub const ALL: [Limit; 9] = [
        Limit::ForceError,
        Limit::Force,
        Limit::TrackingError,
        Limit::JointSpeed,
        Limit::Saturation,
        Limit::ForceErrorRms,
        Limit::SaturationDuty,
        Limit::ForceErrorGrowth,
        Limit::ForceErrorRmsSustained,
    ];

    /// Its scenario key.
    pub fn key(self) -> &'static str {
        match self {
            Limit::ForceError => "safety.force_error_max_n",
            Limit::Force => "safety.force_max_n",
            Limit::TrackingError => "safety.tracking_error_max_m",
            Limit::JointSpeed => "safety.joint_speed_max_rad_s",
            Limit::Saturation => "safety.saturation_max_s",
            Limit::ForceErrorRms => "safety.force_error_rms_max_n",
            Limit::SaturationDuty => "safety.saturation_duty_max",
            Limit::ForceErrorGrowth => "safety.force_error_growth_max",
            Limit::ForceErrorRmsSustained => "safety.force_error_rms_sustained_n",
        }
    }

    /// What it limits, in words.
    pub fn what(self) -> &'static str {
        match self {
            Limit::ForceError => "force error",
            Limit::Force => "normal force",
            Limit::TrackingError => "tracking error",
            Limit::JointSpeed => "joint speed",
            Limit::Saturation => "torque saturation",
            Limit::ForceErrorRms => "force error RMS",
            Limit::SaturationDuty => "torque saturation duty",
            Limit::ForceErrorGrowth => "force error RMS growth",
            Limit::ForceErrorRmsSustained => "force error RMS",
        }
    }

    /// The unit of its value and threshold ("" for a share).
    pub fn unit(self) -> &'static str {
        match self {
            Limit::ForceError
            | Limit::Force
            | Limit::ForceErrorRms
            | Limit::ForceErrorRmsSustained => "N",
            Limit::TrackingError => "m",
            Limit::JointSpeed => "rad/s",
            Limit::Saturation => "s",
            Limit::SaturationDuty | Limit::ForceErrorGrowth => "",
        }
    }

    /// True for the limits averaged over a window (no hold).
    pub fn windowed(self) -> bool {
        matches!(
            self,
            Limit::ForceErrorRms | Limit::SaturationDuty | Limit::ForceErrorGrowth
        )
    }

    pub(super) fn index(self) -> usize {
        self as usize
    }

    /// The threshold `spec` sets for it (0: off).
    pub fn threshold(self, spec: &SafetySpec) -> f64 {
        match self {
            Limit::ForceError => spec.force_error_max_n,
            Limit::Force => spec.force_max_n,
            Limit::TrackingError => spec.tracking_error_max_m,
            Limit::JointSpeed => spec.joint_speed_max_rad_s,
            Limit::Saturation => spec.saturation_max_s,
            Limit::ForceErrorRms => spec.force_error_rms_max_n,
            Limit::SaturationDuty => spec.saturation_duty_max,
            Limit::ForceErrorGrowth => spec.force_error_growth_max,
            Limit::ForceErrorRmsSustained => spec.force_error_rms_sustained_n,
        }
    }

    /// `spec` with the limits in `on` as it sets them and every other one
    /// off (threshold 0); the rest of `spec` as it is.
    pub fn only(on: &[Limit], spec: &SafetySpec) -> SafetySpec {
        let t = |l: Limit| {
            if on.contains(&l) {
                l.threshold(spec)
            } else {
                0.0
            }
        };
        SafetySpec {
            force_error_max_n: t(Limit::ForceError),
            force_max_n: t(Limit::Force),
            tracking_error_max_m: t(Limit::TrackingError),
            joint_speed_max_rad_s: t(Limit::JointSpeed),
            saturation_max_s: t(Limit::Saturation),
            force_error_rms_max_n: t(Limit::ForceErrorRms),
            saturation_duty_max: t(Limit::SaturationDuty),
            force_error_growth_max: t(Limit::ForceErrorGrowth),
            force_error_rms_sustained_n: t(Limit::ForceErrorRmsSustained),
            ..spec.clone()
        }
    }
}

/// A limit broken for its hold: which, where, how much.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Violation {
    /// The limit.
    pub limit: Limit,
    /// Its scenario key (`safety.force_error_max_n`, …).
    pub key: &'static str,
    /// The tick at which the hold was reached (the run stops there).
    pub tick: u64,
    /// The value at that tick (for [`Limit::Saturation`] the length of the
    /// saturated run, s; for a windowed limit its average).
    pub value: f64,
    /// The limit's threshold.
    pub threshold: f64,
    /// For how many ticks it had been broken, that tick included (for a
    /// windowed limit: the window, in ticks).
    pub ticks: u64,
}

/// A number with three significant digits and no exponent (41.3, 188,
/// 0.0731).
pub(super) fn sig3(v: f64) -> String {
    if !v.is_finite() || v == 0.0 {
        return format!("{v}");
    }
    let magnitude = v.abs().log10().floor() as i32;
    let decimals = (2 - magnitude).clamp(0, 12) as usize;
    format!("{v:.decimals$}")
}

impl fmt::Display for Violation {
    /// `safety envelope: force error 41.3 N beyond safety.force_error_max_n
    /// = 30 N for 10 ticks (tick 2210)`, or for a windowed limit `… over the
    /// last 100 ticks (tick 2210)`: the run's outcome.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let unit = match self.limit.unit() {
            "" => String::new(),
            u => format!(" {u}"),
        };
        write!(
            f,
            "{OUTCOME_PREFIX}{} {}{unit} beyond {} = {}{unit} {} {} tick{} (tick {})",
            self.limit.what(),
            sig3(self.value),
            self.key,
            self.threshold,
            if self.limit.windowed() {
                "over the last"
            } else {
                "for"
            },
            self.ticks,
            if self.ticks == 1 { "" } else { "s" },
            self.tick
        )
    }
}
