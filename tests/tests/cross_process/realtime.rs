//! A realtime run of a few seconds completes with telemetry for every tick.

use test_support::{assert_nothing_left, completed_run, json, TestEnv};

use crate::check_accounting;

#[test]
fn realtime_run_completes_with_telemetry_for_every_tick() {
    let (env, scenario, ticks) = TestEnv::with_short_scenario("realtime", 2.0);

    let dir = env.path("run");
    completed_run("realtime", &scenario, &dir, &env.prefix);

    let (logged, lost) = check_accounting(&dir, ticks);
    // An overrun makes the controller skip releases forward (counted, never a
    // burst of catch-up ticks); a skipped release still publishes its telemetry
    // (flag SKIPPED), so every tick reaches the logger.
    assert_eq!(
        (logged, lost),
        (ticks, 0),
        "the telemetry of every tick reached the logger"
    );
    let summary = json(&dir.join("summary.json"));
    assert_eq!(summary["mode"], "realtime");
    let timing = &summary["timing"];
    assert_eq!(timing["ticks"].as_u64(), Some(ticks), "timing: {timing}");
    for key in ["lateness_ns", "compute_ns", "cycle_ns", "state_age_ns"] {
        for p in ["p50", "p90", "p99", "p999", "p9999", "max"] {
            assert!(
                timing[key][p].is_number(),
                "timing.{key}.{p} missing: {timing}"
            );
        }
    }
    assert!(summary["rt"].is_object(), "rt: {summary}");
    assert_nothing_left(&env.prefix);
}
