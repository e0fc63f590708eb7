//! How the law handles a state that follows missed ones (`obs.tick` jumps):
//! the force-error rate is taken over the elapsed time, everything else counts
//! one period per state, and the gap is capped.

use controller::{Controller, Observation, MAX_GAP_TICKS};
use nalgebra::Vector2;
use shared::scenario::ControllerKind;
use shared::Scenario;

fn paper() -> Scenario {
    let path = format!("{}/../scenarios/paper.toml", env!("CARGO_MANIFEST_DIR"));
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// The arm at rest in its initial pose, measuring `f_n`.
fn at(s: &Scenario, tick: u64, f_n: f64) -> Observation {
    Observation {
        tick,
        t: 0.0,
        q: Vector2::from(s.initial.q),
        dq: Vector2::zeros(),
        f_n,
        applied_age: None,
    }
}

#[test]
fn force_rate_after_a_gap_is_taken_over_the_elapsed_time() {
    let s = paper();
    let (dt, tau_f, kd) = (
        s.timing.period_s,
        s.controller.force.derivative_filter_s,
        s.controller.force.kd,
    );
    let shift_after = |next_tick: u64| {
        let mut c = Controller::new(&s, ControllerKind::Pid).unwrap_or_else(|e| panic!("{e}"));
        c.step(&at(&s, 0, 0.0));
        c.step(&at(&s, next_tick, 1.0));
        (c.force_shift(), c.last_gap())
    };
    let (d1, g1) = shift_after(1);
    let (d3, g3) = shift_after(3);
    assert_eq!((g1, g3), (1, 3));
    // Same proportional and integral parts (one period of integration each);
    // the filtered rate of a 1 N drop is −1/(τ + elapsed).
    let want = kd * (-1.0 / (tau_f + dt) + 1.0 / (tau_f + 3.0 * dt));
    assert!(
        ((d1 - d3) - want).abs() < 1e-15,
        "δ1 − δ3 = {} vs {want}",
        d1 - d3
    );
}

#[test]
fn gap_is_capped_and_a_repeated_or_older_tick_counts_one_period() {
    let s = paper();
    let mut c = Controller::new(&s, ControllerKind::FnnPid).unwrap_or_else(|e| panic!("{e}"));
    c.step(&at(&s, 5, 0.0));
    assert_eq!(c.last_gap(), 1, "first state");
    c.step(&at(&s, 5 + 1000, 0.0));
    assert_eq!(c.last_gap(), MAX_GAP_TICKS);
    c.step(&at(&s, 5 + 1000, 0.0));
    assert_eq!(c.last_gap(), 1, "repeated tick");
    c.step(&at(&s, 2, 0.0));
    assert_eq!(c.last_gap(), 1, "older tick (restarted source)");
    c.step(&at(&s, 4, 0.0));
    assert_eq!(c.last_gap(), 2);
}

#[test]
fn a_non_finite_state_does_not_count_as_stepped() {
    let s = paper();
    let mut c = Controller::new(&s, ControllerKind::Pid).unwrap_or_else(|e| panic!("{e}"));
    c.step(&at(&s, 0, 0.0));
    c.step(&at(&s, 1, f64::NAN));
    c.step(&at(&s, 2, 0.0));
    assert_eq!(c.last_gap(), 2);
}
