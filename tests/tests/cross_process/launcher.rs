//! The launcher's duties: bad input starts nothing; a killed launcher leaves
//! no child, and the next run needs no manual clean-up.

use std::time::Duration;

use test_support::{
    assert_nothing_left, completed_run, cpus_allowed, fnnpid_run, kill_launcher, launched_children,
    nodes_of_pid, prerequisite, program_of, run_fnnpid, short_scenario, wait_until, ChildGuard,
    TestEnv,
};

use crate::check_accounting;

#[test]
fn bad_scenario_exits_2_and_starts_nothing() {
    let env = TestEnv::new("badinput");
    let scenario = env.path("bad.toml");
    std::fs::write(&scenario, "[timing]\nperiod_s = -1\n").unwrap();
    let dir = env.path("run");
    let out = run_fnnpid("lockstep", &scenario, &dir, &env.prefix);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "bad input exits 2:\n{err}");
    assert!(err.contains("bad.toml"), "the error names the file:\n{err}");
    assert!(!dir.exists(), "nothing written for bad input");
    assert_nothing_left(&env.prefix);

    let good = env.path("good.toml");
    short_scenario(&good, 1.0, None);
    let file = env.path("a-file");
    std::fs::write(&file, "x").unwrap();
    let out = run_fnnpid("lockstep", &good, &file, &env.prefix);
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
    let (env, scenario, _) = TestEnv::with_scenario("sigkill", |s| s.timing.duration_s = 60.0);
    let dir = env.path("run");
    let mut launcher = ChildGuard::spawn(
        "fnnpid run",
        &mut fnnpid_run("realtime", &scenario, &dir, &env.prefix),
    );
    let lpid = launcher.pid();
    let kids = launched_children(&env.prefix, lpid);
    std::thread::sleep(Duration::from_millis(300));
    kill_launcher(&mut launcher, &kids);

    // The next run on the same prefix and folder starts without any clean-up.
    let next = env.path("next.toml");
    let ticks = short_scenario(&next, 1.0, None);
    completed_run("lockstep", &next, &dir, &env.prefix);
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

/// On a clock with `runtime.cpu` set, the launcher keeps the logger (and
/// itself) off the controller's CPU and starts the plant on every usable CPU,
/// not on the launcher's own pinned set (docs/ARCHITECTURE.md). Needs two
/// usable CPUs (on one nothing can move).
#[test]
fn on_a_clock_the_logger_keeps_off_a_pinned_controller_and_the_plant_stays_free() {
    let usable = shared::affinity::usable_cpus();
    if !prerequisite(
        usable.len() >= 2,
        "two usable CPUs (the placement pins nothing on one)",
    ) {
        return;
    }
    let ctrl_cpu = usable[usable.len() - 1];
    let others: Vec<usize> = usable.iter().copied().filter(|&c| c != ctrl_cpu).collect();
    let (env, scenario, _) = TestEnv::with_scenario("placement", |s| {
        s.timing.duration_s = 60.0;
        s.runtime.cpu = Some(ctrl_cpu);
    });
    let dir = env.path("run");
    let launcher = ChildGuard::spawn(
        "fnnpid run",
        &mut fnnpid_run("realtime", &scenario, &dir, &env.prefix),
    );
    let kids = launched_children(&env.prefix, launcher.pid());
    let of = |name: &str| {
        let pid = kids
            .iter()
            .copied()
            .find(|&p| program_of(p).as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no {name} among the children {kids:?}"));
        cpus_allowed(pid).unwrap_or_else(|| panic!("{name} ({pid}) has no CPU list"))
    };
    let (logger, plant) = (of("logger"), of("plant_sim"));
    // The launcher pins itself once its last child is started.
    let launcher_pinned = wait_until(Duration::from_secs(10), || {
        cpus_allowed(launcher.pid()).as_ref() == Some(&others)
    });
    launcher.signal(libc::SIGTERM);
    let (status, err) = launcher.wait_status(Duration::from_secs(30));
    assert_eq!(status.code(), Some(130), "interrupted run:\n{err}");
    assert_nothing_left(&env.prefix);
    assert_eq!(plant, usable, "the plant is started on every usable CPU");
    assert_eq!(logger, others, "the logger keeps off CPU {ctrl_cpu}");
    assert!(launcher_pinned, "the launcher keeps off CPU {ctrl_cpu}");
}

/// A second `fnnpid run` on the folder or the prefix of a live run is
/// refused (exit 2) before it changes anything: the two would otherwise
/// write into each other's files, or its logger record the other's ticks.
#[test]
fn a_live_runs_folder_or_prefix_is_refused_and_left_as_it_is() {
    let (env, scenario, _) = TestEnv::with_short_scenario("busy", 60.0);
    let dir = env.path("run");
    let first = ChildGuard::spawn(
        "fnnpid run",
        &mut fnnpid_run("realtime", &scenario, &dir, &env.prefix),
    );
    let kids = launched_children(&env.prefix, first.pid());
    assert!(!kids.is_empty());
    // Its loop running: every service of the prefix has its peers.
    std::thread::sleep(Duration::from_millis(1000));
    let written = std::fs::read(dir.join("scenario.toml")).expect("the first run's scenario");

    let other = env.path("other.toml");
    short_scenario(&other, 1.0, None);
    // The same folder, another prefix.
    let refused = |out: std::process::Output, says: &str| {
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            out.status.code() == Some(2) && err.contains(says),
            "{says}:\n{err}"
        );
    };
    let busy = format!("{}b", env.prefix);
    refused(
        run_fnnpid("realtime", &other, &dir, &busy),
        "is being written by another run",
    );
    // The same prefix, another folder.
    let dir2 = env.path("run2");
    refused(
        run_fnnpid("realtime", &other, &dir2, &env.prefix),
        "is in use by a live run",
    );
    assert!(!dir2.exists(), "nothing written for a refused prefix");

    assert_eq!(std::fs::read(dir.join("scenario.toml")).unwrap(), written);
    first.signal(libc::SIGINT);
    let (status, err) = first.wait_status(Duration::from_secs(60));
    assert_eq!(
        status.code(),
        Some(130),
        "the first run went on undisturbed:\n{err}"
    );
    assert!(dir.join("summary.json").is_file());
    assert_nothing_left(&env.prefix);
}
