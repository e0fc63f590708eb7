use super::*;
use crate::output::{target, Rule};

#[test]
fn the_range_needs_two_finite_values() {
    assert!(range([]).is_nan());
    assert!(range([1.0]).is_nan());
    assert!(range([1.0, f64::NAN]).is_nan());
    assert_eq!(range([1.0, 3.0, 2.0]), 2.0);
}

#[test]
fn a_move_is_judged_against_the_spread_in_the_targets_direction() {
    let le = |v| target("lateness", "k", v, Rule::Le(1.2));
    let ge = |v| target("rate", "k", v, Rule::Ge(0.5));
    // Lower is better: up by more than the spread is worse.
    assert_eq!(judge(&le(1.5), Some(&le(1.0)), 0.2), Verdict::Worse);
    assert_eq!(judge(&le(1.1), Some(&le(1.0)), 0.2), Verdict::Same);
    assert_eq!(judge(&le(0.5), Some(&le(1.0)), 0.2), Verdict::Better);
    // Higher is better: down by more than the spread is worse.
    assert_eq!(judge(&ge(0.3), Some(&ge(0.8)), 0.1), Verdict::Worse);
    assert_eq!(judge(&ge(0.9), Some(&ge(0.8)), 0.2), Verdict::Same);
    // No spread in a run: shown, never failing; a new figure likewise.
    assert_eq!(judge(&le(9.0), Some(&le(1.0)), f64::NAN), Verdict::NoSpread);
    assert_eq!(judge(&le(9.0), None, 0.1), Verdict::New);
    // Measured before, missing now: worse whatever the spread.
    assert_eq!(
        judge(&le(f64::NAN), Some(&le(1.0)), f64::NAN),
        Verdict::Worse
    );
    // `=` targets: worse when no longer met.
    let eq = |v| target("latency", "k", v, Rule::Eq(0.0));
    assert_eq!(judge(&eq(10.0), Some(&eq(0.0)), f64::NAN), Verdict::Worse);
    assert_eq!(judge(&eq(0.0), Some(&eq(0.0)), f64::NAN), Verdict::Same);
}
