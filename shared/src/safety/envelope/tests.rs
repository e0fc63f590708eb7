//! The envelope's unit tests: each limit, its hold, its arming, NaN, off.

use super::*;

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
    let zeros = SafetySpec {
        force_error_max_n: 0.0,
        force_max_n: 0.0,
        tracking_error_max_m: 0.0,
        joint_speed_max_rad_s: 0.0,
        saturation_max_s: 0.0,
        force_error_rms_max_n: 0.0,
        saturation_duty_max: 0.0,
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

/// A chatter: the force swings between 0 and 3 × its 10 N set-point and the
/// torque saturates in bursts of `burst` ticks out of every `every`: shorter
/// than every hold.
fn chatter(burst: u64, every: u64) -> impl Fn(u64) -> Reading {
    move |k| {
        let on = k % every < burst;
        Reading {
            f_n: if on { 30.0 } else { 0.0 },
            saturated: on,
            ..calm(k)
        }
    }
}

#[test]
fn a_chatter_inside_every_hold_is_stopped_by_the_force_error_rms() {
    // With the holds alone it runs on for ever: 9 ms bursts against holds
    // of 10 ticks (force) and 20 ticks (saturation)...
    let mut e = Envelope::new(&spec(), 1e-3);
    assert_eq!(feed(&mut e, 0, 100, calm), None);
    assert_eq!(feed(&mut e, 100, 5000, chatter(9, 20)), None);
    // ...the averages stop it within the window's time constant or so.
    let mut e = Envelope::new(&windowed(), 1e-3);
    assert_eq!(e.window_ticks(), (100, 100));
    assert_eq!(feed(&mut e, 0, 100, calm), None);
    let v = feed(&mut e, 100, 5000, chatter(9, 20)).expect("stops");
    assert_eq!(v.limit, Limit::ForceErrorRms);
    assert!(v.tick > 100 && v.tick < 250, "{v}");
    assert!(v.value > 5.0 && v.threshold == 5.0, "{v}");
    assert_eq!(v.ticks, 100);
    assert_eq!(
        v.to_string(),
        format!(
            "safety envelope: force error RMS {} N beyond safety.force_error_rms_max_n = 5 N over the last 100 ticks (tick {})",
            sig3(v.value),
            v.tick
        )
    );
}

#[test]
fn a_saturation_duty_beyond_its_limit_stops_and_names_a_share() {
    // The torque saturated 14 ticks in 20 (a duty of 0.7) while the force
    // stays on its set-point.
    let spec = SafetySpec {
        force_error_rms_max_n: 0.0,
        ..windowed()
    };
    let mut e = Envelope::new(&spec, 1e-3);
    let sat = |k: u64| Reading {
        saturated: k % 20 < 14,
        ..calm(k)
    };
    let v = feed(&mut e, 0, 5000, sat).expect("stops");
    assert_eq!(v.limit, Limit::SaturationDuty);
    // e^(−t/0.1 s) = 1 − 0.5/0.7: about 125 ms.
    assert!(v.tick > 90 && v.tick < 200, "{v}");
    assert!(v.value > 0.5 && v.value < 0.75, "{v}");
    let text = v.to_string();
    assert!(
        text.starts_with("safety envelope: torque saturation duty 0.")
            && text.contains(" beyond safety.saturation_duty_max = 0.5 over the last 100 ticks"),
        "{text}"
    );
    // A duty of 0.45 (9 ticks in 20) never reaches 0.5.
    let mut e = Envelope::new(&spec, 1e-3);
    let under = |k: u64| Reading {
        saturated: k % 20 < 9,
        ..calm(k)
    };
    assert_eq!(feed(&mut e, 0, 20_000, under), None);
    assert!(e.peaks().saturation_duty < 0.5 && e.peaks().saturation_duty > 0.45);
}

#[test]
fn the_rms_arms_once_the_force_is_within_5_percent_and_an_approach_is_no_violation() {
    // Two seconds of approach (0 N against 10 N: an error of 10 N), then
    // the force builds up to 9.7 N from below (never reaching 10 N) and
    // holds: no stop; the RMS armed at 9.5 N (tick 2019).
    let mut e = Envelope::new(&windowed(), 1e-3);
    let approach = |k: u64| Reading {
        f_n: if k < 2000 {
            0.0
        } else {
            ((k - 2000) as f64 * 0.5).min(9.7)
        },
        ..calm(k)
    };
    assert_eq!(feed(&mut e, 0, 2019, approach), None);
    assert_eq!(e.peaks().force_error_rms_n, 0.0);
    assert_eq!(feed(&mut e, 2019, 3000, approach), None);
    let rms = e.peaks().force_error_rms_n;
    assert!(rms > 0.29 && rms < 0.31, "{rms}: 0.3 N held");
    // A force that falls off the surface for good afterwards is stopped.
    let lost = |k: u64| Reading {
        f_n: 0.0,
        ..calm(k)
    };
    let v = feed(&mut e, 5019, 1000, lost).expect("stops");
    assert_eq!(v.limit, Limit::ForceErrorRms);
    // From 0.3 N: 100 − 99.91·e^(−t/0.1) = 25: t ≈ 29 ms.
    assert!((v.tick - 5019).abs_diff(29) <= 1, "{v}");
}

#[test]
fn ticks_that_did_not_step_the_law_count_as_time_in_the_averages() {
    // One tick checked every 10 once the force is lost (stale states
    // between, which count with the value of the tick that ends them): the
    // same stop, to within a checked tick, as every tick checked.
    let lost = |k: u64| Reading {
        f_n: 0.0,
        ..calm(k)
    };
    let mut every = Envelope::new(&windowed(), 1e-3);
    assert_eq!(feed(&mut every, 0, 10, calm), None);
    let a = feed(&mut every, 10, 1000, lost).expect("stops").tick;
    let mut sparse = Envelope::new(&windowed(), 1e-3);
    assert_eq!(feed(&mut sparse, 0, 10, calm), None);
    let b = (1..100)
        .find_map(|i| sparse.check(&lost(10 * i)))
        .expect("stops")
        .tick;
    assert!(b >= a && b < a + 10, "every tick: {a}, every 10th: {b}");
}

#[test]
fn a_window_is_checked_with_the_scenario() {
    for (key, toml) in [
        (
            "safety.force_error_rms_window_s",
            "force_error_rms_window_s = 0.0",
        ),
        (
            "safety.saturation_duty_window_s",
            "saturation_duty_window_s = -1.0",
        ),
        ("safety.saturation_duty_max", "saturation_duty_max = 1.5"),
        (
            "safety.force_error_rms_max_n",
            "force_error_rms_max_n = -2.0",
        ),
    ] {
        let text = format!(
            "{}\n[safety]\n{toml}\n",
            test_support::scenario::AT_REST_ON_SURFACE
        );
        let err = Scenario::parse(&text, "<fixture>").expect_err(toml);
        assert!(err.to_string().contains(key), "{toml}: {err}");
    }
}
