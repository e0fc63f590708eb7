//! Every miss explained: a realtime run whose deadline no tick can meet
//! (1 µs) writes one `misses.csv` row per miss, each with its cause, and
//! `summary.json`'s `misses` counts the same rows.

use test_support::{assert_nothing_left, completed_run, json, scenario_with, TestEnv};

#[test]
fn a_run_with_injected_misses_explains_each_of_them() {
    let env = TestEnv::new("misses");
    let scenario = env.path("scenario.toml");
    let ticks = scenario_with(&scenario, |spec| {
        spec.runtime.max_consecutive_misses = Some(0);
        spec.runtime.deadline_ns = Some(1_000);
        spec.timing.duration_s = 1.0;
    });
    let dir = env.path("run");
    completed_run("realtime", &scenario, &dir, &env.prefix);

    let summary = json(&dir.join("summary.json"));
    let misses = summary["timing"]["misses"].as_u64().expect("timing.misses");
    assert!(misses > ticks / 2, "{misses} misses in {ticks} ticks");
    let text = std::fs::read_to_string(dir.join("misses.csv")).expect("misses.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    assert_eq!(header.first(), Some(&"tick"));
    assert_eq!(header.last(), Some(&"cause"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len() as u64, misses, "one row per miss");
    assert!(rows.iter().all(|r| r.len() == header.len()));
    let m = &summary["misses"];
    assert_eq!(m["rows"].as_u64(), Some(misses), "summary: {m}");
    let by_cause = m["by_cause"].as_object().expect("by_cause");
    let counted: u64 = by_cause.values().filter_map(|v| v.as_u64()).sum();
    assert_eq!(counted, misses, "by_cause: {m}");
    for (cause, n) in by_cause {
        let in_file = rows
            .iter()
            .filter(|r| r.last() == Some(&cause.as_str()))
            .count();
        assert_eq!(Some(in_file as u64), n.as_u64(), "cause {cause}");
    }
    assert_nothing_left(&env.prefix);
}
