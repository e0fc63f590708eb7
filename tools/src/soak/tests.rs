use super::*;

#[test]
fn durations_parse() {
    assert_eq!(parse_duration("90").unwrap(), Duration::from_secs(90));
    assert_eq!(parse_duration("90s").unwrap(), Duration::from_secs(90));
    assert_eq!(parse_duration("10m").unwrap(), Duration::from_secs(600));
    assert_eq!(parse_duration("1h").unwrap(), Duration::from_secs(3600));
    assert_eq!(parse_duration("500ms").unwrap(), Duration::from_millis(500));
    assert!(parse_duration("-1s").is_err());
    assert!(parse_duration("soon").is_err());
    assert!(parse_duration("30d").is_err());
}

#[test]
fn restarts_are_planned_up_to_the_runs_last_margin() {
    let s = Duration::from_secs;
    for (run, every, n) in [
        (60, 10, 5),
        (20, 10, 1),
        (12, 10, 0),
        (5, 10, 0),
        (60, 0, 0),
        (7, 1, 4),
    ] {
        assert_eq!(
            planned_restarts(s(run), s(every)),
            n,
            "{run} s run, every {every} s"
        );
    }
}

#[test]
fn growth_is_reported_per_resource() {
    let a = Resources {
        rss_kb: 10_000,
        rss_shmem_kb: 0,
        open_files: 10,
        shm_mappings: 5,
        shm_mapped_kb: 100,
    };
    assert!(a.growth(&a, "x").is_empty());
    let b = Resources {
        rss_kb: 10_000 + RSS_SLACK_KB + 1,
        open_files: 11,
        shm_mappings: 6,
        ..a
    };
    assert_eq!(a.growth(&b, "x").len(), 3);
}
