//! The launcher is interrupted or killed, or its output goes away: every
//! child stops and is reaped, writes what it writes at a stop, and the next
//! run needs no clean-up.

use std::time::Duration;

use test_support::{
    assert_nothing_left, fnnpid_run, json, kill_launcher, launched_children, nodes_of_pid,
    pid_alive, run, short_scenario, succeeded, wait_until,
};

use crate::{case, launcher};

/// A minute's realtime run (misses counted, never a stop on them) started
/// by `fnnpid run` into `run/` of its case and given a second to get going:
/// what these tests stop or kill midway. Returns the case, the run folder,
/// the launcher and its children.
fn clocked_run(
    name: &str,
) -> (
    crate::Case,
    std::path::PathBuf,
    test_support::ChildGuard,
    Vec<u32>,
) {
    let c = case(name, |s| {
        s.timing.duration_s = 60.0;
        s.runtime.max_consecutive_misses = Some(0);
    });
    let dir = c.env.path("run");
    let l = launcher(&c.env, &c.scenario, "realtime", &dir);
    let kids = launched_children(&c.env.prefix, l.pid());
    std::thread::sleep(Duration::from_millis(1000));
    (c, dir, l, kids)
}

#[test]
fn interrupted_launcher_stops_reaps_and_flushes_every_child() {
    let (c, dir, mut l, kids) = clocked_run("sigint");
    l.signal(libc::SIGINT);
    assert!(wait_until(Duration::from_secs(30), || l
        .try_wait()
        .is_some()));
    let (status, err) = l.wait_status(Duration::from_secs(1));
    assert_eq!(status.code(), Some(130), "interrupted exit:\n{err}");
    assert!(err.contains("interrupted"), "{err}");
    for k in &kids {
        assert!(!pid_alive(*k), "child {k} survived");
        assert_eq!(nodes_of_pid(*k), 0, "child {k} left its node");
    }
    let log = json(&dir.join("log.json"));
    assert_eq!(log["end"], "signal", "the logger drained and wrote: {log}");
    assert_eq!(
        log["ticks_logged"].as_u64().unwrap() + log["ticks_lost"].as_u64().unwrap(),
        c.ticks
    );
    assert!(dir.join("summary.json").is_file());
    assert_nothing_left(&c.env.prefix);
}

#[test]
fn killed_launcher_in_lockstep_leaves_no_child_and_the_next_run_needs_no_cleanup() {
    let c = case("sigkillls", |s| s.timing.duration_s = 3600.0);
    let dir = c.env.path("run");
    let mut l = launcher(&c.env, &c.scenario, "lockstep", &dir);
    let lpid = l.pid();
    let kids = launched_children(&c.env.prefix, lpid);
    std::thread::sleep(Duration::from_millis(500));
    kill_launcher(&mut l, &kids);
    let next = c.env.path("next.toml");
    short_scenario(&next, 1.5, None);
    let out = run(
        "next run",
        &mut fnnpid_run("lockstep", &next, &dir, &c.env.prefix),
        Duration::from_secs(120),
    );
    succeeded("the next run", &out);
    for k in kids.iter().chain([&lpid]) {
        assert_eq!(nodes_of_pid(*k), 0, "node of dead process {k} not cleaned");
    }
    assert_nothing_left(&c.env.prefix);
}

#[test]
fn killed_launcher_on_a_clock_leaves_every_child_writing_its_files() {
    // The children's stderr is a pipe to the launcher: once it is dead a
    // write fails (EPIPE), which must not turn their stop into a panic.
    let (c, dir, mut l, kids) = clocked_run("sigkillrt");
    kill_launcher(&mut l, &kids);
    let log = json(&dir.join("log.json"));
    assert_eq!(log["end"], "signal", "the logger drained and wrote: {log}");
    let timing = json(&dir.join("timing.json"));
    assert!(timing["timing"]["ticks"].as_u64().unwrap() > 0, "{timing}");
    assert_nothing_left(&c.env.prefix);
}

#[test]
fn a_launcher_whose_output_went_away_completes_the_run() {
    // `fnnpid run … 2>&1 | head -3`: the reader is gone before the run ends.
    let c = case("closedout", |s| s.timing.duration_s = 2.0);
    let dir = c.env.path("run");
    let mut cmd = test_support::fnnpid_run("realtime", &c.scenario, &dir, &c.env.prefix);
    cmd.arg("--verbose").arg("--no-report");
    let mut l = test_support::ChildGuard::spawn("fnnpid run", &mut cmd);
    drop((l.take_stdout(), l.take_stderr()));
    assert!(
        wait_until(Duration::from_secs(120), || l.try_wait().is_some()),
        "the run did not end"
    );
    let (status, _) = l.wait_status(Duration::from_secs(1));
    assert_eq!(
        status.code(),
        Some(0),
        "a closed output is no failure of the run"
    );
    for f in ["log.json", "timing.json", "summary.json"] {
        assert!(dir.join(f).is_file(), "{f} written");
    }
    assert_nothing_left(&c.env.prefix);
}
