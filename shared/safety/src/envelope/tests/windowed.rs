//! The averaged limits: the force error's RMS and the saturation duty.

use super::*;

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
        let text = format!("{}\n[safety]\n{toml}\n", AT_REST_ON_SURFACE);
        let err = Scenario::parse(&text, "<fixture>").expect_err(toml);
        assert!(err.to_string().contains(key), "{toml}: {err}");
    }
}
