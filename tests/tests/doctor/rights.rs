//! The real-time rights: taken away, the report says MISSING with the fix
//! and exits 1; given back (limits, capabilities, file capabilities on the
//! binaries), OK.

use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::Command;

use tests::{bin, can_unshare_mounts, is_root, prerequisite, shown};
use tools::doctor::{names, CAP_IPC_LOCK, CAP_SYS_NICE};

use super::{doctor_json, expect, line, run, Child, NobodyHome, NOBODY, RIGHTS};

/// `CAP_SYS_RESOURCE`: raising a hard limit.
const CAP_SYS_RESOURCE: u32 = 24;

/// Whether this process may raise a hard limit (`CAP_SYS_RESOURCE`).
fn may_raise_hard_limits() -> bool {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    tools::doctor::Caps::parse(&status).effective >> CAP_SYS_RESOURCE & 1 == 1
}

#[test]
fn without_the_limits_and_capabilities_doctor_says_missing_with_the_limits_conf_fix_and_exits_1() {
    if !prerequisite(is_root(), "dropping capabilities needs root") {
        return;
    }
    let (out, report) = run(doctor_json(), Child::deprived());
    assert_eq!(out.status.code(), Some(1), "{}", shown(&out));
    assert_eq!(report["ready"], false);
    let (found, fix) = expect(&report, names::RTPRIO, "MISSING");
    assert!(found.starts_with("soft 0, hard 0"), "{found}");
    for name in [names::RTPRIO, names::SCHED_FIFO] {
        let (_, fix) = expect(&report, name, "MISSING");
        assert!(
            fix.contains("`@realtime - rtprio 98` in /etc/security/limits.d/"),
            "{fix}"
        );
    }
    assert!(fix.contains("setcap cap_sys_nice,cap_ipc_lock+ep"), "{fix}");
    let (found, _) = expect(&report, names::MEMLOCK, "MISSING");
    assert!(found.starts_with("soft 64 KiB, hard 64 KiB"), "{found}");
    for name in [names::MEMLOCK, names::MLOCKALL] {
        let (_, fix) = expect(&report, name, "MISSING");
        assert!(fix.contains("`@realtime - memlock unlimited`"), "{fix}");
    }
    let (found, _) = expect(&report, names::SCHED_FIFO, "MISSING");
    assert!(found.contains("Operation not permitted"), "{found}");

    // The text report says the same, each fix under its line.
    let mut cmd = Command::new(bin("fnnpid"));
    cmd.arg("doctor");
    Child::deprived().apply(&mut cmd);
    let out = cmd.output().expect("fnnpid doctor runs");
    assert_eq!(out.status.code(), Some(1), "{}", shown(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    let at = text
        .find("\nMISSING SCHED_FIFO ")
        .expect("a SCHED_FIFO line");
    let next: Vec<&str> = text[at + 1..].lines().take(2).collect();
    assert!(
        next[1].trim_start().starts_with("fix: a realtime group"),
        "{text}"
    );
    assert!(text.contains("\nnot ready: "), "{text}");
}

#[test]
fn with_the_rights_restored_the_same_child_says_ok() {
    if !prerequisite(
        is_root(),
        "setting a child's limits and capabilities needs root",
    ) {
        return;
    }
    // The limits as limits.conf sets them, where root may raise a hard limit;
    // elsewhere the rights as root has them (capabilities bypass the limits,
    // which stay lowered), which is what `setcap` gives a binary.
    let child = if may_raise_hard_limits() {
        Child {
            rtprio: Some((98, 98)),
            memlock: Some((libc::RLIM_INFINITY, libc::RLIM_INFINITY)),
            ..Child::deprived()
        }
    } else {
        shared::errln!("note: no CAP_SYS_RESOURCE here: rights restored as root's capabilities");
        Child {
            drop_caps: false,
            ..Child::deprived()
        }
    };
    // The nice-to-haves do not count: no cyclictest or tmux on its PATH.
    let empty = tempfile::tempdir().expect("temporary directory");
    let mut cmd = doctor_json();
    cmd.env("PATH", empty.path());
    let (out, report) = run(cmd, child);
    for name in RIGHTS {
        expect(&report, name, "OK");
    }
    let (_, fix) = expect(&report, names::CYCLICTEST, "WARN");
    assert_eq!(fix, "apt-get install rt-tests");
    let (_, fix) = expect(&report, names::TMUX, "WARN");
    assert_eq!(fix, "apt-get install tmux");
    let missing: Vec<String> = report["checks"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|c| c["status"] == "MISSING")
        .map(|c| c["name"].to_string())
        .collect();
    let code = if missing.is_empty() { 0 } else { 1 };
    assert_eq!(
        out.status.code(),
        Some(code),
        "missing: {missing:?}\n{}",
        shown(&out)
    );
}

/// Sets the file capabilities `cap_sys_nice,cap_ipc_lock+ep` on `path` (what
/// `setcap` writes: revision 2, the effective bit).
fn set_file_caps(path: &Path) -> std::io::Result<()> {
    use std::os::unix::ffi::OsStrExt;
    let mut v = 0x0200_0001u32.to_le_bytes().to_vec();
    for w in [1u32 << CAP_SYS_NICE | 1 << CAP_IPC_LOCK, 0, 0, 0] {
        v.extend(w.to_le_bytes());
    }
    let p = std::ffi::CString::new(path.as_os_str().as_bytes()).expect("a path");
    // SAFETY: NUL-terminated names; `v` is `v.len()` readable bytes.
    let r = unsafe {
        libc::setxattr(
            p.as_ptr(),
            c"security.capability".as_ptr(),
            v.as_ptr().cast(),
            v.len(),
            0,
        )
    };
    if r != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

#[test]
fn as_another_user_setcap_on_the_binaries_grants_what_the_limits_refuse() {
    if !prerequisite(is_root(), "running as nobody needs root") {
        return;
    }
    // Beside the copy of fnnpid, the loop binaries the doctor reads file
    // capabilities from (stand-ins: only their `security.capability` is read).
    let home = NobodyHome::new();
    let (fnnpid, ns) = (&home.fnnpid, &home.ns);
    let loops = [
        home.dir.path().join("controller"),
        home.dir.path().join("plant_sim"),
    ];
    for l in &loops {
        std::fs::write(l, b"").expect("a stand-in");
    }
    let nobody = Child {
        uid: Some(NOBODY),
        drop_caps: false,
        ..Child::deprived()
    };
    let doctor = || {
        let mut cmd = Command::new(fnnpid);
        cmd.args(["doctor", "--json"])
            .env("FNNPID_IOX2_ROOT", ns)
            .env_remove("FNNPID_IOX2_CONFIG");
        run(cmd, nobody)
    };

    let (out, report) = doctor();
    assert_eq!(out.status.code(), Some(1), "{}", shown(&out));
    for name in RIGHTS {
        let (_, fix) = expect(&report, name, "MISSING");
        assert!(fix.contains("setcap cap_sys_nice,cap_ipc_lock+ep"), "{fix}");
    }
    let (found, _) = expect(&report, names::NAMESPACE, "OK");
    assert!(
        found.contains("owner nobody (uid 65534), mode 0700"),
        "{found}"
    );
    let device = std::fs::metadata("/dev/cpu_dma_latency");
    if device.is_ok_and(|m| m.permissions().mode() & 0o002 == 0) {
        let (_, fix) = expect(&report, names::CPU_LATENCY, "MISSING");
        assert!(
            fix.contains("KERNEL==\"cpu_dma_latency\", GROUP=\"realtime\""),
            "{fix}"
        );
    }

    // The loops carry the capabilities: they get the rights, fnnpid does not.
    let set = loops.iter().try_for_each(|l| set_file_caps(l));
    let why = format!(
        "file capabilities in {}: {set:?}",
        home.dir.path().display()
    );
    if !prerequisite(set.is_ok(), &why) {
        return;
    }
    let (_, report) = doctor();
    for name in RIGHTS {
        let (found, _) = expect(&report, name, "OK");
        assert!(
            found.contains("controller, plant_sim carry CAP_"),
            "{found}"
        );
    }
    let (found, _) = expect(&report, names::SCHED_FIFO, "OK");
    assert!(found.starts_with("refused to fnnpid itself"), "{found}");

    // fnnpid too: the kernel grants SCHED_FIFO and mlockall to nobody.
    set_file_caps(fnnpid).expect("file capabilities on fnnpid");
    let (_, report) = doctor();
    let (found, _) = expect(&report, names::SCHED_FIFO, "OK");
    assert!(
        found.starts_with("SCHED_FIFO 80 set and read back"),
        "{found}"
    );
    let (found, _) = expect(&report, names::MLOCKALL, "OK");
    assert!(
        found.starts_with("MCL_CURRENT | MCL_FUTURE granted"),
        "{found}"
    );
}

#[test]
fn a_user_given_the_cpu_latency_device_as_the_udev_rule_does_holds_it() {
    use std::os::unix::fs::{FileTypeExt, MetadataExt};
    let device = std::fs::metadata("/dev/cpu_dma_latency");
    let Ok(device) = device.map(|m| (m.file_type().is_char_device(), m.rdev())) else {
        prerequisite(false, "/dev/cpu_dma_latency (a kernel with PM QoS)");
        return;
    };
    let tools = can_unshare_mounts() && Command::new("setpriv").arg("--help").output().is_ok();
    if !prerequisite(
        device.0 && tools,
        "a private mount namespace and setpriv (root, util-linux)",
    ) {
        return;
    }
    // In a private mount namespace, the device node with the rule's group
    // (nobody's) and mode 0660 is mounted over /dev/cpu_dma_latency; then
    // nobody runs the doctor.
    let home = NobodyHome::new();
    let (major, minor) = (libc::major(device.1), libc::minor(device.1));
    let dev = home.dir.path().join("dev");
    std::fs::create_dir(&dev).expect("mkdir");
    let script = format!(
        "mount -t tmpfs tmpfs '{d}' && mknod '{d}/l' c {major} {minor} && chgrp {NOBODY} '{d}/l' \
         && chmod 0660 '{d}/l' && mount --bind '{d}/l' /dev/cpu_dma_latency && exec \"$@\"",
        d = dev.display()
    );
    let mut cmd = Command::new("unshare");
    cmd.args([
        "--mount",
        "--propagation",
        "private",
        "sh",
        "-c",
        &script,
        "sh",
    ])
    .arg("setpriv")
    .arg(format!("--reuid={NOBODY}"))
    .arg(format!("--regid={NOBODY}"))
    .arg("--clear-groups")
    .arg(&home.fnnpid)
    .args(["doctor", "--json"])
    .env("FNNPID_IOX2_ROOT", &home.ns)
    .env_remove("FNNPID_IOX2_CONFIG");
    let (out, report) = run(cmd, Child::default());
    assert_eq!(report["euid"], NOBODY, "{}", shown(&out));
    let (found, _) = expect(&report, names::CPU_LATENCY, "OK");
    assert!(
        found.starts_with("opened for writing and held, then released"),
        "{found}"
    );
    assert_ne!(
        line(&report, names::CPUIDLE).0,
        "WARN",
        "the request can be held"
    );
}
