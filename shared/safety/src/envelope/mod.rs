//! The safety envelope: the limits a rig owner sets in `[safety]`
//! ([`SafetySpec`]), checked on every tick that steps the law.
//!
//! Per stepped tick the caller passes what the controller knows
//! ([`Reading`]: the tick, the measured normal force and its set-point, the
//! tip's distance from the reference it tracks, whether the torque was
//! saturated, the joint speeds); [`Envelope::check`] returns a [`Violation`]
//! once a limit has been broken for its hold:
//!
//! * `force_error_max_n`, `force_max_n`, `tracking_error_max_m`,
//!   `joint_speed_max_rad_s`: broken on every checked tick from the first one
//!   beyond the limit (tick `t0`) to tick `k`, with `k − t0 + 1 ≥
//!   hold_ticks`, `hold_ticks = round(hold_s / period)`, at least 1. A
//!   checked tick within the limit ends the run of broken ticks. The ticks
//!   between are counted by number, so a tick that did not step the law (a
//!   stale or rejected state) neither ends nor hides a run: the hold is time.
//! * `saturation_max_s`: more than `round(saturation_max_s / period)` (at
//!   least 1) consecutive ticks with the torque saturated, counted the same
//!   way.
//! * `force_error_rms_max_n`, `saturation_duty_max`: the force error's RMS
//!   and the share of saturated ticks, averaged over
//!   `force_error_rms_window_s` and `saturation_duty_window_s`
//!   (exponentially weighted; the RMS armed once the force has come within
//!   5 % of its set-point): beyond the limit on a checked tick stops it, no hold (the
//!   window is the hold). They catch a loop that chatters, which keeps every
//!   value within its limit for less than its hold (`window`).
//! * `force_error_growth_max`: that RMS over the RMS one to two windows
//!   before, judged once the earlier one was at least
//!   `force_error_growth_floor_n`; beyond the limit stops it, no hold. It
//!   catches an oscillation that grows (a delay beyond the law's stable
//!   envelope) before it is large enough for the RMS limit, so a run that
//!   diverges does not end "completed" for being short (`window`).
//! * `force_error_rms_sustained_n`: that RMS beyond it on every checked
//!   tick for `force_error_rms_hold_s` (its own hold, counted as the
//!   others'). It stops a loop that swings steadily (the tip bouncing) with
//!   an RMS below `force_error_rms_max_n`; an impact that decays passes.
//! * **The force-error limit arms** on the first checked tick whose force
//!   error is within it, and stays armed: a force error beyond the limit
//!   before then (the approach to the surface with a set-point above the
//!   limit, a run that starts pressing harder than asked) is not a
//!   violation. Once the force has come within the limit of its set-point,
//!   it stops the run when it goes beyond again. For a set-point at or below
//!   the limit that is the first tick (a force error of at most the set-point
//!   while the force builds up).
//!
//! A limit of 0 is off; `enabled = false` turns every limit off, and so
//! does the law `none` ([`Envelope::for_law`]). A value
//! that is not a number (NaN) breaks its limit. The checker is pure and
//! allocation-free; the controller's loop, the in-process simulation (and
//! its fault simulation) and the logger (which replays it over the rows it
//! joins, to name the limit in `log.json`) all run this one. It also keeps
//! the worst value of each quantity it saw ([`Envelope::peaks`]), which is
//! how the defaults were chosen (docs/SAFETY.md, "The safety envelope").

use scenario::{ControllerKind, SafetySpec, Scenario};
use serde::Serialize;

mod limit;
mod window;

#[cfg(test)]
use limit::sig3;
pub use limit::{Limit, Violation};
use window::Window;

/// The exit code of a process (`controller`, `fnnpid run`, `fnnpid sim`)
/// whose run the safety envelope stopped.
pub const ENVELOPE_EXIT_CODE: u8 = 3;

/// How every envelope outcome starts (`timing.json` and `summary.json`
/// `outcome`, `log.json` `envelope`): see [`Violation`]'s `Display`.
pub const OUTCOME_PREFIX: &str = "safety envelope: ";

/// True when `outcome` (a `summary.json` / `timing.json` `outcome`) is a stop
/// by the safety envelope.
pub fn is_envelope_outcome(outcome: &str) -> bool {
    outcome.starts_with(OUTCOME_PREFIX)
}

/// What the controller knows at one tick that stepped the law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// The tick (the controller's release; in lockstep and in the
    /// simulation the state's tick).
    pub tick: u64,
    /// Measured normal force (N), of the state the law stepped on.
    pub f_n: f64,
    /// Its set-point this tick (N; the law's output).
    pub f_ref: f64,
    /// The tip's distance from the reference it tracks (m):
    /// [`tracking_error`] of the state's end-effector and the law's `x_cmd`.
    pub tracking_error_m: f64,
    /// The law's torque was saturated this tick.
    pub saturated: bool,
    /// Joint speeds (rad/s) of the state.
    pub dq: [f64; 2],
}

/// The tip's distance (m) from the reference it tracks: |x_cmd − x|, the
/// one formula of the controller, the simulation and the logger.
pub fn tracking_error(tip: [f64; 2], reference: [f64; 2]) -> f64 {
    (reference[0] - tip[0]).hypot(reference[1] - tip[1])
}

/// The larger of the two joint speeds (rad/s); NaN if either is NaN.
fn joint_speed(dq: [f64; 2]) -> f64 {
    let (a, b) = (dq[0].abs(), dq[1].abs());
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// `value` is beyond `limit`: above it, or not a number.
fn beyond(value: f64, limit: f64) -> bool {
    !matches!(
        value.partial_cmp(&limit),
        Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
    )
}

/// The worst value of each quantity the envelope saw, whether or not its
/// limit is on (the force error only once armed).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Peaks {
    /// Largest |f_ref − f_n| once the force-error limit was armed (N).
    pub force_error_n: f64,
    /// Largest f_n (N).
    pub force_n: f64,
    /// Largest tracking error (m).
    pub tracking_error_m: f64,
    /// Largest joint speed (rad/s).
    pub joint_speed_rad_s: f64,
    /// Longest run of saturated ticks (s).
    pub saturation_s: f64,
    /// Largest RMS of the force error over the window, once armed (N).
    pub force_error_rms_n: f64,
    /// Largest share of saturated ticks over the window.
    pub saturation_duty: f64,
    /// Largest growth of the force error's RMS judged (its floor reached).
    pub force_error_growth: f64,
    /// Ticks checked.
    pub ticks: u64,
}

/// The checker; see the module documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    enabled: bool,
    period_s: f64,
    /// Thresholds in [`Limit::ALL`] order (0: off).
    threshold: [f64; 9],
    hold_ticks: u64,
    saturation_ticks: u64,
    /// Ticks the RMS may stay beyond `force_error_rms_sustained_n`.
    rms_hold_ticks: u64,
    /// First tick of the current run of broken ticks, per limit.
    since: [Option<u64>; 9],
    /// The windowed averages.
    window: Window,
    armed: bool,
    peaks: Peaks,
}

impl Envelope {
    /// The envelope of `spec` for a loop of period `period_s` (s).
    pub fn new(spec: &SafetySpec, period_s: f64) -> Self {
        let ticks_of = |s: f64| ((s / period_s).round() as u64).max(1);
        let mut threshold = [0.0; 9];
        for l in Limit::ALL {
            threshold[l.index()] = l.threshold(spec);
        }
        Self {
            enabled: spec.enabled,
            period_s,
            threshold,
            hold_ticks: ticks_of(spec.hold_s),
            saturation_ticks: ticks_of(spec.saturation_max_s),
            rms_hold_ticks: ticks_of(spec.force_error_rms_hold_s),
            since: [None; 9],
            window: Window::new(
                spec.force_error_rms_window_s,
                spec.saturation_duty_window_s,
                spec.force_error_growth_floor_n,
                period_s,
            ),
            armed: false,
            peaks: Peaks::default(),
        }
    }

    /// The envelope of a scenario run with its own law (`controller.kind`):
    /// [`Envelope::for_law`].
    pub fn for_scenario(scenario: &Scenario) -> Self {
        Self::for_law(scenario, scenario.controller.kind)
    }

    /// The envelope of `scenario` run with the law `kind`: its `[safety]` at
    /// its control period; off for `none`, which commands no torque and
    /// tracks no reference (a passive swing is no control lost).
    pub fn for_law(scenario: &Scenario, kind: ControllerKind) -> Self {
        let mut e = Self::new(&scenario.safety, scenario.timing.period_s);
        e.enabled &= kind != ControllerKind::None;
        e
    }

    /// Ticks a force, tracking or speed limit may be broken before the stop
    /// (`hold_s`, at least 1).
    pub fn hold_ticks(&self) -> u64 {
        self.hold_ticks
    }

    /// Longest run of saturated ticks allowed (`saturation_max_s`, at least 1).
    pub fn saturation_ticks(&self) -> u64 {
        self.saturation_ticks
    }

    /// The windows of the averaged limits, in ticks (at least 1): the
    /// force error's RMS, the saturation duty.
    pub fn window_ticks(&self) -> (u64, u64) {
        (self.window.rms_ticks(), self.window.duty_ticks())
    }

    /// True once the force-error limit is armed (module documentation).
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// The worst values seen so far.
    pub fn peaks(&self) -> Peaks {
        self.peaks
    }

    /// Checks one tick that stepped the law; `Some` when a limit has now
    /// been broken for its hold (the first in [`Limit::ALL`] order when
    /// several are). Allocation-free.
    pub fn check(&mut self, r: &Reading) -> Option<Violation> {
        let k = r.tick;
        let force_error = (r.f_ref - r.f_n).abs();
        let limit = self.threshold[Limit::ForceError.index()];
        if !self.armed && force_error <= limit {
            self.armed = true;
        }
        let speed = joint_speed(r.dq);
        let avg = self.window.take(k, r.f_n, r.f_ref, r.saturated);
        let p = &mut self.peaks;
        p.ticks += 1;
        if self.armed {
            p.force_error_n = p.force_error_n.max(force_error);
        }
        p.force_n = p.force_n.max(r.f_n);
        p.tracking_error_m = p.tracking_error_m.max(r.tracking_error_m);
        p.joint_speed_rad_s = p.joint_speed_rad_s.max(speed);
        p.force_error_rms_n = p.force_error_rms_n.max(avg.rms);
        p.saturation_duty = p.saturation_duty.max(avg.duty);
        p.force_error_growth = p.force_error_growth.max(avg.growth);
        let values = [
            force_error,
            r.f_n,
            r.tracking_error_m,
            speed,
            f64::NAN,
            avg.rms,
            avg.duty,
            avg.growth,
            avg.rms,
        ];
        let mut found = None;
        for (i, l) in Limit::ALL.into_iter().enumerate() {
            let threshold = self.threshold[i];
            // NaN breaks its limit; the force error only once armed.
            let broken = match l {
                Limit::Saturation => r.saturated,
                Limit::ForceError => self.armed && beyond(values[i], threshold),
                _ => beyond(values[i], threshold),
            };
            if !broken {
                self.since[i] = None;
                continue;
            }
            let since = *self.since[i].get_or_insert(k);
            let run = k.saturating_sub(since) + 1;
            if l == Limit::Saturation {
                let s = run as f64 * self.period_s;
                p.saturation_s = p.saturation_s.max(s);
            }
            let on = self.enabled && threshold > 0.0;
            let held = match l {
                Limit::Saturation => run > self.saturation_ticks,
                Limit::ForceErrorRmsSustained => run >= self.rms_hold_ticks,
                l if l.windowed() => true,
                _ => run >= self.hold_ticks,
            };
            if on && held && found.is_none() {
                found = Some(Violation {
                    limit: l,
                    key: l.key(),
                    tick: k,
                    value: match l {
                        Limit::Saturation => run as f64 * self.period_s,
                        _ => values[i],
                    },
                    threshold,
                    ticks: match l {
                        Limit::ForceErrorRms => self.window.rms_ticks(),
                        Limit::ForceErrorGrowth => self.window.growth_ticks(),
                        Limit::SaturationDuty => self.window.duty_ticks(),
                        _ => run,
                    },
                });
            }
        }
        found
    }
}

#[cfg(test)]
mod tests;
