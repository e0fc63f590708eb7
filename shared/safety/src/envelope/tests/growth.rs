//! The force error RMS's growth: a growing oscillation stops, a decaying
//! disturbance and a steady swing do not; and the RMS sustained beyond its
//! own limit for its hold: a steady swing stops, an impact does not.

use super::*;

/// Only the growth limit on, at the defaults (1.25 per quarter of the 1 s
/// window, three quarters in a row, judged from 1 N).
fn growth_only() -> SafetySpec {
    Limit::only(&[Limit::ForceErrorGrowth], &SafetySpec::default())
}

/// The force swings about its set-point with amplitude `amp(k)` (N) at
/// 20 Hz: a loop oscillating at 1 kHz.
fn swing(amp: impl Fn(u64) -> f64) -> impl Fn(u64) -> Reading {
    move |k| Reading {
        f_n: 10.0 + amp(k) * (k as f64 * 2e-2 * std::f64::consts::TAU).sin(),
        ..calm(k)
    }
}

#[test]
fn a_growing_oscillation_stops_before_its_rms_reaches_the_rms_limit() {
    let spec = growth_only();
    // 1.5 N tripling every second (1.32 per quarter): a delay beyond the
    // law's envelope (the fuzzy PID at 10 periods of delay grows 4-fold).
    let amp = |k: u64| 1.5 * 3f64.powf(k as f64 / 1000.0);
    let mut e = Envelope::new(&spec, 1e-3);
    let v = feed(&mut e, 0, 10_000, swing(amp)).expect("stops");
    assert_eq!(v.limit, Limit::ForceErrorGrowth);
    assert_eq!(v.key, "safety.force_error_growth_max");
    assert!(v.value > 1.25 && v.threshold == 1.25, "{v}");
    assert_eq!(v.ticks, 750, "named over three quarters of the RMS window");
    // Three quarters after the RMS (filling its window, and growing) has
    // passed 1 N at a checkpoint.
    assert!(v.tick > 750 && v.tick <= 2500, "{v}");
    let rms_then = amp(v.tick) / 2f64.sqrt();
    assert!(
        rms_then < SafetySpec::default().force_error_rms_max_n,
        "the RMS limit ({} N) would not have stopped it yet: {rms_then} N",
        SafetySpec::default().force_error_rms_max_n
    );
    assert!(v
        .to_string()
        .starts_with("safety envelope: force error RMS growth "));
}

#[test]
fn a_disturbance_that_decays_is_no_growth_even_when_it_recurs() {
    let spec = growth_only();
    // A stall every 1.5 s: the force 8 N off for 100 ticks, then back.
    let stalls = |k: u64| Reading {
        f_n: if k > 500 && k % 1500 < 100 { 2.0 } else { 10.0 },
        ..calm(k)
    };
    let mut e = Envelope::new(&spec, 1e-3);
    assert_eq!(feed(&mut e, 0, 20_000, stalls), None);
    let p = e.peaks();
    assert!(p.force_error_rms_n > 1.0, "the floor was reached: {p:?}");
    assert!(p.force_error_growth < 1.25, "{p:?}");
}

#[test]
fn a_steady_swing_is_no_growth_and_below_the_floor_nothing_is_judged() {
    let spec = growth_only();
    let mut e = Envelope::new(&spec, 1e-3);
    assert_eq!(feed(&mut e, 0, 20_000, swing(|_| 5.0)), None);
    let g = e.peaks().force_error_growth;
    assert!(g > 0.9 && g < 1.2, "judged, and about 1: {g}");
    // Tenfold growth, but from 0.01 N to 0.1 N: under the floor.
    let mut e = Envelope::new(&spec, 1e-3);
    let small = |k: u64| 0.01 * 10f64.powf(k as f64 / 10_000.0);
    assert_eq!(feed(&mut e, 0, 10_000, swing(small)), None);
    assert_eq!(e.peaks().force_error_growth, 0.0);
}

#[test]
fn a_steady_swing_beyond_the_sustained_rms_for_its_hold_stops_an_impact_does_not() {
    let spec = Limit::only(&[Limit::ForceErrorRmsSustained], &SafetySpec::default());
    assert_eq!(
        (
            spec.force_error_rms_sustained_n,
            spec.force_error_rms_hold_s
        ),
        (5.5, 2.0)
    );
    // A bounce: ±10 N about the set-point (RMS 7.1 N), for ever.
    let mut e = Envelope::new(&spec, 1e-3);
    let v = feed(&mut e, 0, 20_000, swing(|_| 10.0)).expect("stops");
    assert_eq!(v.limit, Limit::ForceErrorRmsSustained);
    assert_eq!(v.ticks, 2000);
    // The RMS passes 5.5 N within about a second of filling its window.
    assert!(v.tick > 2000 && v.tick < 4000, "{v}");
    assert!(v
        .to_string()
        .starts_with("safety envelope: force error RMS "));
    assert!(v
        .to_string()
        .contains("beyond safety.force_error_rms_sustained_n = 5.5 N for 2000 ticks"));
    // An impact: 20 N off for 150 ms, then calm (an RMS peak of 7.5 N, as
    // the worst run `fnnpid results` passes, 7.91 N): its RMS passes 5.5 N
    // and falls back within the hold.
    let mut e = Envelope::new(&spec, 1e-3);
    let impact = |k: u64| Reading {
        f_n: if (1000..1150).contains(&k) {
            30.0
        } else {
            10.0
        },
        ..calm(k)
    };
    assert_eq!(feed(&mut e, 0, 10_000, impact), None);
    assert!(e.peaks().force_error_rms_n > 5.0);
}
