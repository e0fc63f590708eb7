//! The report on this machine, and the checks of `/dev/shm` and of the
//! iceoryx2 namespace with what they lack.

use std::process::Command;

use tests::{bin, can_unshare_mounts, is_root, prerequisite, shown};
use tools::doctor::{names, Status};

use super::{doctor_json, expect, run, Child, NOBODY};

#[test]
fn the_report_on_this_machine_names_every_check_with_what_it_found() {
    let r = tools::doctor::examine().expect("the doctor runs");
    let got: Vec<&str> = r.checks.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(got, names::ALL, "every check, in order");
    for c in &r.checks {
        assert!(!c.found.is_empty(), "{c:?}");
        assert_eq!(
            c.fix.is_some(),
            c.status != Status::Ok,
            "a fix for each line not OK: {c:?}"
        );
        assert!(
            c.required || c.status != Status::Missing,
            "a nice-to-have only warns: {c:?}"
        );
    }
    let missing = r.checks.iter().any(|c| c.status == Status::Missing);
    assert_eq!(r.ready, !missing);
    assert!(r.to_text().lines().count() > names::ALL.len());
    if !prerequisite(
        is_root(),
        "the doctor's verdicts as root: run the tests as root",
    ) {
        return;
    }
    // As root the loops get what this process gets: each verdict is the
    // kernel's answer, asked here independently.
    let fifo = std::thread::spawn(|| {
        let p = libc::sched_param { sched_priority: 80 };
        // SAFETY: this short-lived thread's own policy.
        unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &p) == 0 }
    })
    .join()
    .expect("probe thread");
    let device = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")
        .is_ok();
    for (name, granted) in [(names::SCHED_FIFO, fifo), (names::CPU_LATENCY, device)] {
        let c = r.get(name).expect("the check");
        assert_eq!(c.status == Status::Ok, granted, "{c:?}");
    }
}

#[test]
fn a_small_dev_shm_is_missing_with_its_fix() {
    if !prerequisite(
        can_unshare_mounts(),
        "a private mount namespace (root, unshare)",
    ) {
        return;
    }
    let mut cmd = Command::new("unshare");
    cmd.args(["--mount", "--propagation", "private", "sh", "-c"])
        .arg("mount -t tmpfs -o size=1m tmpfs /dev/shm && exec \"$@\"")
        .arg("sh")
        .arg(bin("fnnpid"))
        .args(["doctor", "--json"]);
    let (out, report) = run(cmd, Child::default());
    assert_eq!(out.status.code(), Some(1), "{}", shown(&out));
    let (found, fix) = expect(&report, names::SHM, "MISSING");
    assert!(found.starts_with("1.0 MiB free of 1.0 MiB"), "{found}");
    assert!(fix.contains("mount -o remount,size=1G /dev/shm"), "{fix}");
}

#[test]
fn a_namespace_root_of_another_user_is_missing_with_its_fix() {
    if !prerequisite(is_root(), "a directory of another user needs root") {
        return;
    }
    let dir = tempfile::tempdir().expect("temporary directory");
    let root = dir.path().join("theirs");
    std::fs::create_dir(&root).expect("mkdir");
    std::os::unix::fs::chown(&root, Some(NOBODY), Some(NOBODY)).expect("chown");
    let mut cmd = doctor_json();
    cmd.env("FNNPID_IOX2_ROOT", &root)
        .env_remove("FNNPID_IOX2_CONFIG");
    let (out, report) = run(cmd, Child::default());
    assert_eq!(out.status.code(), Some(1), "{}", shown(&out));
    let (found, fix) = expect(&report, names::NAMESPACE, "MISSING");
    assert!(found.contains("belongs to uid 65534"), "{found}");
    assert_eq!(fix, "set FNNPID_IOX2_ROOT to a directory of yours");
    expect(&report, names::NODES, "WARN");
}
