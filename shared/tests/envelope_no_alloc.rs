//! `Envelope::check` allocates nothing (it runs in the control tick): a
//! counting global allocator counts this thread's allocations around checks
//! that take every branch, the violation included.

use shared::safety::{Envelope, Reading};
use shared::scenario::SafetySpec;

use test_support::allocations;

#[global_allocator]
static GLOBAL: test_support::CountingAlloc = test_support::CountingAlloc;

#[test]
fn check_allocates_nothing_on_any_branch() {
    let mut e = Envelope::new(&SafetySpec::default(), 1e-3);
    let readings: Vec<Reading> = (0..20_000u64)
        .map(|k| {
            let x = k as f64;
            Reading {
                tick: k,
                f_n: 10.0 + 60.0 * (x * 0.01).sin(),
                f_ref: 10.0,
                tracking_error_m: 0.06 * (x * 0.003).sin().abs(),
                saturated: k % 100 < 40,
                dq: [6.0 * (x * 0.002).cos(), if k == 7 { f64::NAN } else { 0.0 }],
            }
        })
        .collect();
    let before = allocations();
    let mut stops = 0u32;
    for r in &readings {
        stops += u32::from(e.check(r).is_some());
    }
    let peaks = e.peaks();
    let after = allocations();
    assert_eq!(after - before, 0, "Envelope::check allocated");
    assert!(
        stops > 0 && peaks.ticks == 20_000,
        "{stops} stops, {peaks:?}"
    );
    // The counter works: a Vec allocates.
    let before = allocations();
    let v: Vec<u8> = Vec::with_capacity(16);
    assert!(allocations() > before, "counting allocator is not active");
    drop(v);
}
