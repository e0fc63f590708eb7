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

use std::fmt;

use serde::Serialize;

use crate::scenario::{ControllerKind, SafetySpec};
use crate::Scenario;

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
}

impl Limit {
    /// Every limit, in the order [`Envelope::check`] reports them when
    /// several are broken on one tick.
    pub const ALL: [Limit; 5] = [
        Limit::ForceError,
        Limit::Force,
        Limit::TrackingError,
        Limit::JointSpeed,
        Limit::Saturation,
    ];

    /// Its scenario key.
    pub fn key(self) -> &'static str {
        match self {
            Limit::ForceError => "safety.force_error_max_n",
            Limit::Force => "safety.force_max_n",
            Limit::TrackingError => "safety.tracking_error_max_m",
            Limit::JointSpeed => "safety.joint_speed_max_rad_s",
            Limit::Saturation => "safety.saturation_max_s",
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
        }
    }

    /// The unit of its value and threshold.
    pub fn unit(self) -> &'static str {
        match self {
            Limit::ForceError | Limit::Force => "N",
            Limit::TrackingError => "m",
            Limit::JointSpeed => "rad/s",
            Limit::Saturation => "s",
        }
    }

    fn index(self) -> usize {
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
        }
    }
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
    /// saturated run, s).
    pub value: f64,
    /// The limit's threshold.
    pub threshold: f64,
    /// For how many ticks it had been broken, that tick included.
    pub ticks: u64,
}

/// A number with three significant digits and no exponent (41.3, 188,
/// 0.0731).
fn sig3(v: f64) -> String {
    if !v.is_finite() || v == 0.0 {
        return format!("{v}");
    }
    let magnitude = v.abs().log10().floor() as i32;
    let decimals = (2 - magnitude).clamp(0, 12) as usize;
    format!("{v:.decimals$}")
}

impl fmt::Display for Violation {
    /// `safety envelope: force error 41.3 N beyond safety.force_error_max_n
    /// = 30 N for 10 ticks (tick 2210)`: the run's outcome.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let unit = self.limit.unit();
        write!(
            f,
            "{OUTCOME_PREFIX}{} {} {unit} beyond {} = {} {unit} for {} tick{} (tick {})",
            self.limit.what(),
            sig3(self.value),
            self.key,
            self.threshold,
            self.ticks,
            if self.ticks == 1 { "" } else { "s" },
            self.tick
        )
    }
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
    /// Ticks checked.
    pub ticks: u64,
}

/// The checker; see the module documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    enabled: bool,
    period_s: f64,
    /// Thresholds in [`Limit::ALL`] order (0: off).
    threshold: [f64; 5],
    hold_ticks: u64,
    saturation_ticks: u64,
    /// First tick of the current run of broken ticks, per limit.
    since: [Option<u64>; 5],
    armed: bool,
    peaks: Peaks,
}

impl Envelope {
    /// The envelope of `spec` for a loop of period `period_s` (s).
    pub fn new(spec: &SafetySpec, period_s: f64) -> Self {
        let ticks_of = |s: f64| ((s / period_s).round() as u64).max(1);
        let mut threshold = [0.0; 5];
        for l in Limit::ALL {
            threshold[l.index()] = l.threshold(spec);
        }
        Self {
            enabled: spec.enabled,
            period_s,
            threshold,
            hold_ticks: ticks_of(spec.hold_s),
            saturation_ticks: ticks_of(spec.saturation_max_s),
            since: [None; 5],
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
        let p = &mut self.peaks;
        p.ticks += 1;
        if self.armed {
            p.force_error_n = p.force_error_n.max(force_error);
        }
        p.force_n = p.force_n.max(r.f_n);
        p.tracking_error_m = p.tracking_error_m.max(r.tracking_error_m);
        p.joint_speed_rad_s = p.joint_speed_rad_s.max(speed);
        let values = [force_error, r.f_n, r.tracking_error_m, speed];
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
                    ticks: run,
                });
            }
        }
        found
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1 kHz, every limit on, hold 10 ticks, saturation 20 ticks.
    fn spec() -> SafetySpec {
        SafetySpec {
            enabled: true,
            force_error_max_n: 30.0,
            force_max_n: 100.0,
            tracking_error_max_m: 0.05,
            joint_speed_max_rad_s: 10.0,
            saturation_max_s: 0.02,
            hold_s: 0.01,
            ..SafetySpec::default()
        }
    }

    fn calm(tick: u64) -> Reading {
        Reading {
            tick,
            f_n: 10.0,
            f_ref: 10.0,
            tracking_error_m: 0.001,
            saturated: false,
            dq: [0.1, -0.2],
        }
    }

    /// Feeds `n` ticks from `first` made by `f`; the first violation.
    fn feed(e: &mut Envelope, first: u64, n: u64, f: impl Fn(u64) -> Reading) -> Option<Violation> {
        (first..first + n).find_map(|k| e.check(&f(k)))
    }

    #[test]
    fn a_calm_run_passes_and_its_peaks_are_kept() {
        let mut e = Envelope::new(&spec(), 1e-3);
        assert_eq!(feed(&mut e, 0, 5000, calm), None);
        let p = e.peaks();
        assert_eq!(p.ticks, 5000);
        assert_eq!(p.force_error_n, 0.0);
        assert_eq!(p.force_n, 10.0);
        assert_eq!(p.tracking_error_m, 0.001);
        assert_eq!(p.joint_speed_rad_s, 0.2);
        assert_eq!(p.saturation_s, 0.0);
    }

    /// A limit, how a reading breaks it, and the value it then has.
    type Breach = (Limit, fn(&mut Reading), f64);

    #[test]
    fn each_limit_stops_exactly_at_its_hold_naming_key_tick_value_and_threshold() {
        let cases: [Breach; 4] = [
            (Limit::ForceError, |r| r.f_n = 41.5, 31.5),
            (Limit::Force, |r| (r.f_n, r.f_ref) = (120.0, 120.0), 120.0),
            (
                Limit::TrackingError,
                |r| r.tracking_error_m = 0.0731,
                0.0731,
            ),
            (Limit::JointSpeed, |r| r.dq = [1.0, -12.5], 12.5),
        ];
        for (limit, breaks, value) in cases {
            let mut e = Envelope::new(&spec(), 1e-3);
            assert_eq!(feed(&mut e, 0, 100, calm), None);
            let bad = |k| {
                let mut r = calm(k);
                breaks(&mut r);
                r
            };
            // Broken from tick 100: ticks 100..=108 are within the hold.
            assert_eq!(feed(&mut e, 100, 9, bad), None, "{limit:?}");
            let v = e.check(&bad(109)).expect("the 10th broken tick stops");
            assert_eq!(v.limit, limit);
            assert_eq!(v.key, limit.key());
            assert_eq!(v.tick, 109);
            assert_eq!(v.ticks, 10);
            assert_eq!(v.value, value);
            assert_eq!(v.threshold, limit.threshold(&spec()));
        }
    }

    #[test]
    fn the_outcome_names_the_limit_its_key_the_value_the_threshold_and_the_tick() {
        let v = Violation {
            limit: Limit::ForceError,
            key: Limit::ForceError.key(),
            tick: 2210,
            value: 41.3,
            threshold: 30.0,
            ticks: 10,
        };
        let text = v.to_string();
        assert_eq!(
            text,
            "safety envelope: force error 41.3 N beyond safety.force_error_max_n = 30 N for 10 ticks (tick 2210)"
        );
        assert!(is_envelope_outcome(&text));
        assert!(!is_envelope_outcome("completed"));
        let v = Violation {
            limit: Limit::TrackingError,
            key: Limit::TrackingError.key(),
            value: 0.67321,
            threshold: 0.05,
            ticks: 1,
            ..v
        };
        assert_eq!(
            v.to_string(),
            "safety envelope: tracking error 0.673 m beyond safety.tracking_error_max_m = 0.05 m for 1 tick (tick 2210)"
        );
        assert_eq!(sig3(188.4), "188");
        assert_eq!(sig3(0.0731), "0.0731");
        assert_eq!(sig3(12.345), "12.3");
    }

    #[test]
    fn a_tick_within_the_limit_starts_the_hold_over() {
        let mut e = Envelope::new(&spec(), 1e-3);
        let bad = |k| Reading {
            f_n: 50.0,
            ..calm(k)
        };
        for round in 0..5 {
            let first = round * 10;
            assert_eq!(feed(&mut e, first, 9, bad), None);
            assert_eq!(e.check(&calm(first + 9)), None);
        }
        assert!(feed(&mut e, 50, 10, bad).is_some());
    }

    #[test]
    fn ticks_that_did_not_step_the_law_count_as_time_within_a_hold() {
        // Broken at ticks 100 and 109, nothing checked between (stale
        // states): the hold of 10 ticks is reached at 109.
        let mut e = Envelope::new(&spec(), 1e-3);
        let bad = |k| Reading {
            tracking_error_m: 1.0,
            ..calm(k)
        };
        assert_eq!(e.check(&bad(100)), None);
        let v = e.check(&bad(109)).expect("stops");
        assert_eq!((v.tick, v.ticks), (109, 10));
    }

    #[test]
    fn saturation_stops_on_the_first_tick_beyond_its_run_and_resets_when_it_ends() {
        let mut e = Envelope::new(&spec(), 1e-3);
        assert_eq!(e.saturation_ticks(), 20);
        let sat = |k| Reading {
            saturated: true,
            ..calm(k)
        };
        assert_eq!(feed(&mut e, 0, 20, sat), None);
        assert_eq!(e.check(&calm(20)), None);
        assert_eq!(feed(&mut e, 21, 20, sat), None);
        let v = e.check(&sat(41)).expect("the 21st saturated tick stops");
        assert_eq!(v.limit, Limit::Saturation);
        assert_eq!((v.tick, v.ticks), (41, 21));
        assert!((v.value - 0.021).abs() < 1e-12, "{}", v.value);
        assert!((e.peaks().saturation_s - 0.021).abs() < 1e-12);
    }

    #[test]
    fn the_force_error_limit_arms_once_the_error_is_first_within_it() {
        // A 50 N set-point above the 30 N limit: the build-up (error 50 → 20)
        // is no violation, a fall back to 0 N once the force was there is.
        let mut e = Envelope::new(&spec(), 1e-3);
        let at = |k: u64, f: f64| Reading {
            f_n: f,
            f_ref: 50.0,
            ..calm(k)
        };
        for k in 0..500 {
            let f = k as f64 * 0.05; // 0 → 25 N: the error stays above 25 N
            assert_eq!(e.check(&at(k, f)), None, "tick {k}");
            assert_eq!(e.armed(), f >= 20.0, "tick {k}");
        }
        assert_eq!(e.peaks().force_error_n, 30.0);
        assert_eq!(feed(&mut e, 500, 100, |k| at(k, 50.0)), None);
        let v = feed(&mut e, 600, 100, |k| at(k, 0.0)).expect("stops");
        assert_eq!((v.limit, v.tick, v.value), (Limit::ForceError, 609, 50.0));
        // A set-point within the limit arms on the first tick.
        let mut e = Envelope::new(&spec(), 1e-3);
        assert_eq!(
            e.check(&Reading {
                f_n: 0.0,
                ..calm(0)
            }),
            None
        );
        assert!(e.armed());
    }

    #[test]
    fn nan_breaks_its_limit() {
        let mut e = Envelope::new(&spec(), 1e-3);
        let v = feed(&mut e, 0, 10, |k| Reading {
            tracking_error_m: f64::NAN,
            ..calm(k)
        })
        .expect("stops");
        assert_eq!((v.limit, v.tick), (Limit::TrackingError, 9));
        let v = feed(&mut e, 10, 10, |k| Reading {
            dq: [f64::NAN, 0.0],
            ..calm(k)
        })
        .expect("stops");
        assert_eq!(v.limit, Limit::JointSpeed);
    }

    #[test]
    fn a_limit_of_zero_or_a_disabled_envelope_stops_nothing_and_still_keeps_peaks() {
        let wild = |k| Reading {
            tick: k,
            f_n: 500.0,
            f_ref: 10.0,
            tracking_error_m: 2.0,
            saturated: true,
            dq: [50.0, 0.0],
        };
        let off = SafetySpec {
            enabled: false,
            ..spec()
        };
        let mut e = Envelope::new(&off, 1e-3);
        assert_eq!(feed(&mut e, 0, 1000, wild), None);
        assert_eq!(e.peaks().force_n, 500.0);
        assert_eq!(e.peaks().saturation_s, 1.0);
        let zeros = SafetySpec {
            force_error_max_n: 0.0,
            force_max_n: 0.0,
            tracking_error_max_m: 0.0,
            joint_speed_max_rad_s: 0.0,
            saturation_max_s: 0.0,
            ..spec()
        };
        let mut e = Envelope::new(&zeros, 1e-3);
        assert_eq!(feed(&mut e, 0, 1000, wild), None);
        // One limit on: only it stops.
        let mut e = Envelope::new(
            &SafetySpec {
                joint_speed_max_rad_s: 10.0,
                ..zeros
            },
            1e-3,
        );
        let v = feed(&mut e, 0, 1000, wild).expect("stops");
        assert_eq!((v.limit, v.tick), (Limit::JointSpeed, 9));
    }

    #[test]
    fn several_limits_broken_together_report_in_key_order() {
        let mut e = Envelope::new(&spec(), 1e-3);
        assert_eq!(e.check(&calm(0)), None);
        let v = feed(&mut e, 1, 10, |k| Reading {
            f_n: 150.0,
            tracking_error_m: 1.0,
            ..calm(k)
        })
        .expect("stops");
        assert_eq!((v.limit, v.tick), (Limit::ForceError, 10));
        // Not armed (broken from the first tick): the force limit reports.
        let mut e = Envelope::new(&spec(), 1e-3);
        let v = feed(&mut e, 0, 10, |k| Reading {
            f_n: 150.0,
            tracking_error_m: 1.0,
            ..calm(k)
        })
        .expect("stops");
        assert_eq!((v.limit, v.tick), (Limit::Force, 9));
    }

    #[test]
    fn a_scenarios_envelope_is_its_safety_table_at_its_period_and_off_for_no_law() {
        let text = format!(
            "{}\n[safety]\nhold_s = 0.004\nsaturation_max_s = 0.05\n",
            test_support::scenario::AT_REST_ON_SURFACE
        );
        let s = Scenario::parse(&text, "<fixture>").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.controller.kind, ControllerKind::None);
        let ticks = |e: &Envelope| (e.hold_ticks(), e.saturation_ticks());
        let want = (
            (0.004 / s.timing.period_s).round() as u64,
            (0.05 / s.timing.period_s).round() as u64,
        );
        let wild = Reading {
            tick: 0,
            f_n: 1e3,
            f_ref: 0.0,
            tracking_error_m: 1.0,
            saturated: true,
            dq: [100.0, 0.0],
        };
        for kind in [ControllerKind::None, ControllerKind::Pid] {
            let mut e = Envelope::for_law(&s, kind);
            assert_eq!(ticks(&e), want);
            let stop = (0..1000).find_map(|k| e.check(&Reading { tick: k, ..wild }));
            assert_eq!(stop.is_some(), kind != ControllerKind::None, "{kind:?}");
        }
        assert_eq!(
            Envelope::for_scenario(&s),
            Envelope::for_law(&s, ControllerKind::None)
        );
    }

    #[test]
    fn holds_are_whole_ticks_of_the_period_and_at_least_one() {
        let e = Envelope::new(&spec(), 1e-4);
        assert_eq!((e.hold_ticks(), e.saturation_ticks()), (100, 200));
        let zero = SafetySpec {
            hold_s: 0.0,
            ..spec()
        };
        let mut e = Envelope::new(&zero, 1e-3);
        assert_eq!(e.hold_ticks(), 1);
        let v = e
            .check(&Reading {
                f_n: 101.0,
                f_ref: 101.0,
                ..calm(7)
            })
            .expect("the first broken tick stops");
        assert_eq!((v.limit, v.tick, v.ticks), (Limit::Force, 7, 1));
    }
}
