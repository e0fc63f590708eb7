use std::path::Path;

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

/// A `sh -c SCRIPT` child under `name`, run to its end with its stderr read.
fn ended(name: &'static str, script: &str) -> ChildProc {
    let (tx, _rx) = mpsc::channel();
    let args = ["-c".to_string(), script.to_string()];
    let mut c = ChildProc::spawn_on(name, Path::new("/bin/sh"), &args, 0, tx, None)
        .expect("/bin/sh starts");
    c.wait_or_kill(Duration::from_secs(60));
    c.join_readers();
    c
}

/// The soak words a failed child as `fnnpid run` does (one rule,
/// `launch::child::failure_line`): the error line when there is one, and a
/// killed child's last line is never quoted as if it were the reason.
#[test]
fn a_failed_child_is_reported_as_the_launcher_reports_it() {
    let mut ok = ended("controller", "exit 0");
    let mut killed = ended(
        "plant_sim",
        "echo 'plant: waiting for a controller' >&2; kill -9 $$",
    );
    assert_eq!(
        first_failure([("controller", &mut ok), ("plant", &mut killed)]).as_deref(),
        Some(
            "plant failed (killed by signal 9)\n--- last lines of its stderr ---\n\
             plant: waiting for a controller"
        )
    );
    let mut erred = ended(
        "controller",
        "echo 'controller: starting' >&2; echo 'controller: error: no plant' >&2; exit 1",
    );
    let line = first_failure([("controller", &mut erred), ("plant", &mut killed)]);
    assert!(
        line.as_deref().is_some_and(|l| l.starts_with(
            "controller failed (exit code 1): controller: error: no plant\n\
             --- last lines of its stderr ---\ncontroller: starting\n"
        )),
        "{line:?}"
    );
    assert_eq!(first_failure([("controller", &mut ok)]), None);
}
