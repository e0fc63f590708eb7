//! The launcher's duties: bad input starts nothing; a killed launcher leaves
//! no child, and the next run needs no manual clean-up.

use std::process::Command;
use std::time::Duration;

use test_support::{
    assert_nothing_left, bin, nodes_of_pid, pid_alive, pids_with_arg, scenario_with,
    short_scenario, wait_until, ChildGuard, TestEnv,
};

use crate::{assert_ok, check_accounting, fnnpid_run};

#[test]
fn bad_scenario_exits_2_and_starts_nothing() {
    let env = TestEnv::new("badinput");
    let scenario = env.path("bad.toml");
    std::fs::write(&scenario, "[timing]\nperiod_s = -1\n").unwrap();
    let dir = env.path("run");
    let out = fnnpid_run(&scenario, "lockstep", &dir, &env.prefix);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "bad input exits 2:\n{err}");
    assert!(err.contains("bad.toml"), "the error names the file:\n{err}");
    assert!(!dir.exists(), "nothing written for bad input");
    assert_nothing_left(&env.prefix);

    let good = env.path("good.toml");
    short_scenario(&good, 1.0, None);
    let file = env.path("a-file");
    std::fs::write(&file, "x").unwrap();
    let out = fnnpid_run(&good, "lockstep", &file, &env.prefix);
    assert_eq!(
        out.status.code(),
        Some(2),
        "a run folder that is a file is bad input"
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("a-file"));
    assert_nothing_left(&env.prefix);
}

#[test]
fn killed_launcher_leaves_no_child_and_the_next_run_needs_no_cleanup() {
    let env = TestEnv::new("sigkill");
    let scenario = env.path("scenario.toml");
    scenario_with(&scenario, |s| s.timing.duration_s = 60.0);
    let dir = env.path("run");
    let mut cmd = Command::new(bin("fnnpid"));
    cmd.args(["run", "--mode", "realtime", "--scenario"])
        .arg(&scenario)
        .arg("--out")
        .arg(&dir)
        .args(["--prefix", &env.prefix]);
    let mut launcher = ChildGuard::spawn("fnnpid run", &mut cmd);
    let lpid = launcher.pid();
    let children = || -> Vec<u32> {
        pids_with_arg(&env.prefix)
            .into_iter()
            .filter(|p| *p != lpid)
            .collect()
    };
    assert!(
        wait_until(Duration::from_secs(30), || children().len() == 3),
        "the launcher did not start three children: {:?}",
        children()
    );
    let kids = children();
    std::thread::sleep(Duration::from_millis(300));

    launcher.signal(libc::SIGKILL);
    assert!(wait_until(Duration::from_secs(5), || launcher
        .try_wait()
        .is_some()));
    assert!(
        wait_until(Duration::from_secs(15), || kids
            .iter()
            .all(|p| !pid_alive(*p))),
        "children survived the launcher: {:?}",
        kids.iter().filter(|p| pid_alive(**p)).collect::<Vec<_>>()
    );

    // The next run on the same prefix and folder starts without any clean-up.
    let next = env.path("next.toml");
    let ticks = short_scenario(&next, 1.0, None);
    let out = fnnpid_run(&next, "lockstep", &dir, &env.prefix);
    assert_ok("the run after a killed launcher", &out);
    check_accounting(&dir, ticks);
    assert_eq!(
        nodes_of_pid(lpid),
        0,
        "the killed launcher's node is cleaned up"
    );
    for k in &kids {
        assert_eq!(nodes_of_pid(*k), 0, "the node of child {k} is cleaned up");
    }
    assert_nothing_left(&env.prefix);
}
