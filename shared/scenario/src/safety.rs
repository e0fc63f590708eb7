//! The `[safety]` table: the envelope a rig owner sets around a run. The
//! controller checks it every tick (`shared::safety::envelope`); a limit
//! broken for longer than its hold time sends `SAFE_STOP` and ends the run
//! with an outcome that names the limit, the tick and the value. The device
//! side keeps one limit of its own, `device_force_limit_n`, which it checks
//! itself (`shared::safety::CommandGuard`): beyond it the device applies its
//! safe torque whatever the controller commands.
//!
//! Every limit is on by default, generous enough that every shipped
//! scenario passes with every law and strict enough to stop a run that lost
//! control within 50 ms; the defaults and the measurements they were chosen
//! from: docs/SAFETY.md, "The safety envelope".

use serde::{Deserialize, Serialize};

use super::Validator;

/// The safety envelope (`[safety]`). A limit of 0 is off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetySpec {
    /// Whether the controller checks the envelope at all.
    pub enabled: bool,
    /// Largest |f_ref − f_n| (N), armed on the first tick whose error is
    /// within it: the build-up to a set-point above it is no violation
    /// (0: off).
    pub force_error_max_n: f64,
    /// Largest measured normal force (N) (0: off).
    pub force_max_n: f64,
    /// Largest distance (m) of the tip from the reference it tracks (0: off).
    pub tracking_error_max_m: f64,
    /// Largest joint speed (rad/s), either joint (0: off).
    pub joint_speed_max_rad_s: f64,
    /// Longest run of torque-saturated ticks allowed (s; 0: off).
    pub saturation_max_s: f64,
    /// How long (s) a force, force-error, tracking or speed limit may be
    /// broken before the stop (whole ticks, at least one).
    pub hold_s: f64,
    /// Largest RMS (N) of f_ref − f_n over `force_error_rms_window_s`,
    /// armed once the force has come within 5 % of its set-point (0: off).
    pub force_error_rms_max_n: f64,
    /// The RMS's window (s): the time constant of its exponentially
    /// weighted average.
    pub force_error_rms_window_s: f64,
    /// Largest factor by which that RMS may grow over each of three
    /// quarters of its window in a row (the RMS at the end of a quarter
    /// over the RMS at its start, judged when that start was at least
    /// `force_error_growth_floor_n`; 0: off). It stops a loop whose
    /// oscillation keeps growing before it grows past the RMS limit (a
    /// delay beyond the law's envelope); at 1.25 the RMS has about doubled.
    pub force_error_growth_max: f64,
    /// The RMS (N) from which its growth is judged: below it, a disturbance
    /// that decays (a stall, a step of the surface) is no growth.
    pub force_error_growth_floor_n: f64,
    /// Largest RMS (N) of the force error that may last
    /// `force_error_rms_hold_s` (0: off): a loop swinging steadily (the tip
    /// bouncing on the surface) whose RMS stays below
    /// `force_error_rms_max_n`, where an impact that decays does not stay.
    pub force_error_rms_sustained_n: f64,
    /// How long (s) the RMS may stay beyond `force_error_rms_sustained_n`.
    pub force_error_rms_hold_s: f64,
    /// Largest share (0–1) of torque-saturated ticks over
    /// `saturation_duty_window_s` (0: off).
    pub saturation_duty_max: f64,
    /// The duty's window (s), as the RMS's.
    pub saturation_duty_window_s: f64,
    /// Normal force (N) beyond which the device itself applies its safe
    /// torque, whatever it is commanded (0: off).
    pub device_force_limit_n: f64,
}

impl Default for SafetySpec {
    fn default() -> Self {
        Self {
            enabled: true,
            force_error_max_n: 40.0,
            force_max_n: 100.0,
            tracking_error_max_m: 0.05,
            joint_speed_max_rad_s: 5.0,
            saturation_max_s: 0.03,
            hold_s: 0.005,
            force_error_rms_max_n: 11.0,
            force_error_rms_window_s: 1.0,
            force_error_growth_max: 1.25,
            force_error_growth_floor_n: 1.0,
            force_error_rms_sustained_n: 5.5,
            force_error_rms_hold_s: 2.0,
            saturation_duty_max: 0.5,
            saturation_duty_window_s: 0.2,
            device_force_limit_n: 150.0,
        }
    }
}

impl SafetySpec {
    /// Each limit within its range (0 turns it off); `force_max_n`, when on,
    /// must lie above the force set-point `force_setpoint` (N), or every run
    /// would stop as soon as it presses as asked.
    pub(super) fn validate(&self, v: &mut Validator, force_setpoint: f64) {
        for (key, x, hi, unit) in [
            ("safety.force_error_max_n", self.force_error_max_n, 1e5, "N"),
            ("safety.force_max_n", self.force_max_n, 1e5, "N"),
            (
                "safety.tracking_error_max_m",
                self.tracking_error_max_m,
                10.0,
                "m",
            ),
            (
                "safety.joint_speed_max_rad_s",
                self.joint_speed_max_rad_s,
                1e3,
                "rad/s",
            ),
            (
                "safety.saturation_max_s",
                self.saturation_max_s,
                3600.0,
                "s",
            ),
            (
                "safety.force_error_rms_max_n",
                self.force_error_rms_max_n,
                1e5,
                "N",
            ),
            (
                "safety.saturation_duty_max",
                self.saturation_duty_max,
                1.0,
                "",
            ),
            (
                "safety.force_error_rms_sustained_n",
                self.force_error_rms_sustained_n,
                1e5,
                "N",
            ),
            (
                "safety.force_error_growth_max",
                self.force_error_growth_max,
                1e3,
                "",
            ),
            (
                "safety.device_force_limit_n",
                self.device_force_limit_n,
                1e5,
                "N",
            ),
        ] {
            if v.finite(key, x) {
                v.check(
                    (0.0..=hi).contains(&x),
                    key,
                    x,
                    &format!(
                        "must be between 0 and {hi}{} (0 turns the limit off)",
                        if unit.is_empty() {
                            String::new()
                        } else {
                            format!(" {unit}")
                        }
                    ),
                );
            }
        }
        v.in_range("safety.hold_s", self.hold_s, 0.0, 10.0, "s");
        v.in_range(
            "safety.force_error_rms_hold_s",
            self.force_error_rms_hold_s,
            0.0,
            3600.0,
            "s",
        );
        for (key, w) in [
            (
                "safety.force_error_rms_window_s",
                self.force_error_rms_window_s,
            ),
            (
                "safety.saturation_duty_window_s",
                self.saturation_duty_window_s,
            ),
        ] {
            if v.finite(key, w) {
                v.check(
                    w > 0.0 && w <= 60.0,
                    key,
                    w,
                    "must be above 0 and at most 60 s",
                );
            }
        }
        let g = self.force_error_growth_max;
        v.check(
            !(g > 0.0 && g <= 1.0),
            "safety.force_error_growth_max",
            g,
            "must be 0 (off) or above 1 (a factor of at most 1 stops every RMS that does not shrink)",
        );
        let floor = self.force_error_growth_floor_n;
        if v.finite("safety.force_error_growth_floor_n", floor) {
            v.check(
                floor > 0.0 && floor <= 1e5,
                "safety.force_error_growth_floor_n",
                floor,
                "must be above 0 and at most 100000 N",
            );
        }
        let f = self.force_max_n;
        if f > 0.0 && f.is_finite() && force_setpoint.is_finite() {
            v.check(
                f > force_setpoint,
                "safety.force_max_n",
                f,
                &format!(
                    "must be above controller.force_setpoint = {force_setpoint} N, or 0 (off)"
                ),
            );
        }
    }
}
