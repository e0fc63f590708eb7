//! `timing.duration_s` must be a whole number of `timing.period_s`: a
//! fraction of a period used to be rounded away silently (10.0005 s at 1 ms
//! ran 10001 ticks, 0.1 s at 0.3 ms ran 333). Floating-point noise is not a
//! fraction: `k as f64 * period` and the usual decimal durations load, and
//! `ticks()` is then exactly k.

use std::path::Path;

use shared::scenario::WHOLE_PERIODS_TOLERANCE;
use shared::{Scenario, ScenarioError};

fn paper_with(period_s: f64, duration_s: f64) -> Result<Scenario, ScenarioError> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
    let mut spec = Scenario::load(path).expect("paper.toml").spec().clone();
    spec.timing.period_s = period_s;
    spec.timing.duration_s = duration_s;
    // Keep the trajectory, the disturbances and the RK4 step inside short runs.
    spec.trajectory.t_start_s = 0.0;
    spec.trajectory.t_end_s = duration_s.max(period_s);
    spec.timing.substeps = 1.max((period_s / 1e-4).ceil() as u32);
    spec.disturbances.clear();
    Scenario::from_spec(spec, "test")
}

fn duration_error(period_s: f64, duration_s: f64) -> String {
    match paper_with(period_s, duration_s) {
        Ok(s) => panic!(
            "{duration_s} s at {period_s} s accepted ({} ticks)",
            s.ticks()
        ),
        Err(e) => {
            let text = e.to_string();
            let line = text
                .lines()
                .find(|l| l.contains("`timing.duration_s`"))
                .unwrap_or_else(|| panic!("no timing.duration_s error:\n{text}"));
            line.to_string()
        }
    }
}

#[test]
fn a_fraction_of_a_period_is_refused_with_the_nearest_valid_durations() {
    for (period, duration, lo, hi) in [
        (
            1e-3,
            10.0005,
            "10 s (10000 ticks)",
            "10.001 s (10001 ticks)",
        ),
        (3e-4, 0.1, "0.0999 s (333 ticks)", "0.1002 s (334 ticks)"),
        (1e-3, 1.0004, "1 s (1000 ticks)", "1.001 s (1001 ticks)"),
        (1e-3, 0.0015, "0.001 s (1 ticks)", "0.002 s (2 ticks)"),
        (
            1e-3,
            20.0 / 3.0,
            "6.666 s (6666 ticks)",
            "6.667 s (6667 ticks)",
        ),
    ] {
        let e = duration_error(period, duration);
        assert!(
            e.contains("timing.period_s")
                && e.contains("whole number of control periods")
                && e.contains(lo)
                && e.contains(hi),
            "{duration} s at {period} s: {e}"
        );
    }
}

#[test]
fn whole_numbers_of_periods_load_up_to_floating_point_noise() {
    for (period, duration, ticks) in [
        (1e-3, 10.0, 10_000),
        (1e-4, 10.0, 100_000),
        (1e-4, 5.0, 50_000),
        (0.1, 0.3, 3),
        (0.2, 40.0, 200),
        (1.0 / 3000.0, 1.0, 3000),
        (1.0 / 7000.0, 0.5, 3500),
        (3e-4, 0.0999, 333),
        (1e-3, 10.0 * (1.0 + WHOLE_PERIODS_TOLERANCE / 10.0), 10_000),
    ] {
        let s = paper_with(period, duration)
            .unwrap_or_else(|e| panic!("{duration} s at {period} s: {e}"));
        assert_eq!(s.ticks(), ticks, "{duration} s at {period} s");
    }
    // A duration computed as k periods, as the benches and tests do.
    for period in [1e-3, 1e-4, 5e-4, 2e-4, 1.0 / 3000.0, 0.2, 1e-6] {
        for k in [1u64, 2, 3, 7, 333, 1000, 1001, 12_345, 99_999, 1_000_000] {
            let d = k as f64 * period;
            let s = paper_with(period, d).unwrap_or_else(|e| panic!("{k} × {period} s: {e}"));
            assert_eq!(s.ticks(), k, "{k} × {period} s");
        }
    }
}
