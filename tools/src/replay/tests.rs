//! Unit tests of the replay's comparison and row checks.
use super::*;

fn row(tick: u64, tau: [f64; 2]) -> TickRecord {
    TickRecord {
        tick,
        t: tick as f64 * 0.001,
        tau,
        ..TickRecord::default()
    }
}

#[test]
fn identical_torques_give_no_difference() {
    let mut d = Vec::new();
    compare(&row(3, [1.5, -2.0]), [1.5, -2.0], 0.0, &mut d);
    assert!(d.is_empty());
}

#[test]
fn one_ulp_is_a_difference_bit_for_bit_but_not_with_a_tolerance() {
    let a = 1.5f64;
    let b = f64::from_bits(a.to_bits() + 1);
    let mut d = Vec::new();
    compare(&row(7, [a, 0.0]), [b, 0.0], 0.0, &mut d);
    assert_eq!(
        d,
        vec![Difference {
            tick: 7,
            joint: 1,
            recorded: a,
            replayed: b
        }]
    );
    d.clear();
    compare(&row(7, [a, 0.0]), [b, 0.0], 1e-12, &mut d);
    assert!(d.is_empty());
}

#[test]
fn rows_must_be_every_tick_with_a_state() {
    let rows = vec![row(0, [0.0; 2]), row(2, [0.0; 2])];
    assert!(check_rows(&rows, 0.001).is_err());
    let mut r = row(1, [0.0; 2]);
    r.q[0] = f64::NAN;
    assert!(check_rows(&[row(0, [0.0; 2]), r], 0.001).is_err());
    let mut stale = row(1, [0.0; 2]);
    stale.t = 0.0;
    assert_eq!(check_rows(&[row(0, [0.0; 2]), stale], 0.001).ok(), Some(1));
}
