//! The envelope's unit tests: each limit, its hold, its arming, NaN, off.

use super::*;

mod growth;
mod windowed;

/// The scenario of the tests' fixtures (`tests/support`, read here as a
/// file: `test_support` would bring iceoryx2 into this pure crate's tests).
const AT_REST_ON_SURFACE: &str =
    include_str!("../../../../../tests/support/fixtures/at-rest-on-surface.toml");

/// 1 kHz, every limit with a hold on (hold 10 ticks, saturation 20 ticks),
/// the averaged ones off ([`windowed`] turns them on).
fn spec() -> SafetySpec {
    SafetySpec {
        enabled: true,
        force_error_max_n: 30.0,
        force_max_n: 100.0,
        tracking_error_max_m: 0.05,
        joint_speed_max_rad_s: 10.0,
        saturation_max_s: 0.02,
        hold_s: 0.01,
        force_error_rms_max_n: 0.0,
        saturation_duty_max: 0.0,
        force_error_rms_sustained_n: 0.0,
        ..SafetySpec::default()
    }
}

/// Only the averaged limits on: RMS 5 N, duty 0.5, both over 0.1 s.
fn windowed() -> SafetySpec {
    SafetySpec {
        force_error_max_n: 0.0,
        force_max_n: 0.0,
        tracking_error_max_m: 0.0,
        joint_speed_max_rad_s: 0.0,
        saturation_max_s: 0.0,
        force_error_rms_max_n: 5.0,
        force_error_rms_window_s: 0.1,
        saturation_duty_max: 0.5,
        saturation_duty_window_s: 0.1,
        ..spec()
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
    let mut e = Envelope::new(&Limit::only(&[], &spec()), 1e-3);
    assert_eq!(feed(&mut e, 0, 1000, wild), None);
    // One limit on (10 rad/s): only it stops.
    let mut e = Envelope::new(&Limit::only(&[Limit::JointSpeed], &spec()), 1e-3);
    let v = feed(&mut e, 0, 1000, wild).expect("stops");
    assert_eq!((v.limit, v.tick), (Limit::JointSpeed, 9));
}

#[test]
fn only_keeps_the_limits_named_and_turns_every_other_one_off() {
    let all = SafetySpec::default();
    for l in Limit::ALL {
        let one = Limit::only(&[l], &all);
        for m in Limit::ALL {
            let want = if m == l { m.threshold(&all) } else { 0.0 };
            assert_eq!(m.threshold(&one), want, "only {l:?}: {m:?}");
        }
        assert_eq!(Limit::only(&Limit::ALL, &one), one, "all of them: as it is");
    }
    let none = Limit::only(&[], &all);
    assert!(Limit::ALL.iter().all(|l| l.threshold(&none) == 0.0));
    assert_eq!(
        (none.enabled, none.hold_s, none.device_force_limit_n),
        (all.enabled, all.hold_s, all.device_force_limit_n)
    );
}

#[test]
fn several_limits_broken_together_report_in_key_order() {
    let broken = |k| Reading {
        f_n: 150.0,
        tracking_error_m: 1.0,
        ..calm(k)
    };
    let mut e = Envelope::new(&spec(), 1e-3);
    assert_eq!(e.check(&calm(0)), None);
    let v = feed(&mut e, 1, 10, broken).expect("stops");
    assert_eq!((v.limit, v.tick), (Limit::ForceError, 10));
    // Not armed (broken from the first tick): the force limit reports.
    let mut e = Envelope::new(&spec(), 1e-3);
    let v = feed(&mut e, 0, 10, broken).expect("stops");
    assert_eq!((v.limit, v.tick), (Limit::Force, 9));
}

#[test]
fn a_scenarios_envelope_is_its_safety_table_at_its_period_and_off_for_no_law() {
    let text = format!(
        "{}\n[safety]\nhold_s = 0.004\nsaturation_max_s = 0.05\n",
        AT_REST_ON_SURFACE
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
