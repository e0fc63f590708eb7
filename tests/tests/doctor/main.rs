//! `fnnpid doctor` (`tools::doctor`): the report on this machine names every
//! check with what it found, and each fix it prints is checked against a
//! child that lacks the thing: `fnnpid doctor --json` started with lowered
//! limits (`setrlimit` in `pre_exec`), without `CAP_SYS_NICE` and
//! `CAP_IPC_LOCK` (dropped from the bounding set, so an exec as root cannot
//! gain them) or as user `nobody`, on a 1 MiB `/dev/shm`, with a namespace
//! root of another user. The same child with the rights given back (limits,
//! capabilities, file capabilities on the binaries) says OK.
//!
//! Behaviour only: statuses, fixes and exit codes; no timing. The doctor
//! creates no iceoryx2 node or service.
//!
//! `rights.rs`: the real-time rights and their fixes; `machine.rs`: the
//! report on this machine, `/dev/shm` and the namespace.

mod machine;
mod rights;

use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Command, Output};

use serde_json::Value;
use tests::{bin, shown};
use tools::doctor::{names, CAP_IPC_LOCK, CAP_SYS_NICE};

/// The uid and gid of `nobody`.
const NOBODY: u32 = 65534;
/// The four lines of the real-time rights.
const RIGHTS: [&str; 4] = [
    names::RTPRIO,
    names::SCHED_FIFO,
    names::MEMLOCK,
    names::MLOCKALL,
];

/// What the child lacks, or is given, before it execs `fnnpid doctor`.
#[derive(Debug, Clone, Copy, Default)]
struct Child {
    /// `RLIMIT_RTPRIO` (soft, hard).
    rtprio: Option<(u64, u64)>,
    /// `RLIMIT_MEMLOCK` (soft, hard; bytes).
    memlock: Option<(u64, u64)>,
    /// Drop `CAP_SYS_NICE` and `CAP_IPC_LOCK` from the bounding set.
    drop_caps: bool,
    /// Run as this uid (and gid).
    uid: Option<u32>,
}

impl Child {
    /// The limits and the capabilities taken away, as a user without a
    /// realtime group has them.
    fn deprived() -> Self {
        Self {
            rtprio: Some((0, 0)),
            memlock: Some((64 << 10, 64 << 10)),
            drop_caps: true,
            uid: None,
        }
    }

    /// Prepares `cmd` to start as this child.
    fn apply(self, cmd: &mut Command) {
        let set = |res, (cur, max)| {
            let r = libc::rlimit {
                rlim_cur: cur,
                rlim_max: max,
            };
            // SAFETY: setrlimit reads the struct passed.
            if unsafe { libc::setrlimit(res, &r) } != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        };
        // SAFETY: only async-signal-safe calls (setrlimit, prctl, setgroups,
        // setgid, setuid), no allocation, between fork and exec.
        unsafe {
            cmd.pre_exec(move || {
                if let Some(l) = self.rtprio {
                    set(libc::RLIMIT_RTPRIO, l)?;
                }
                if let Some(l) = self.memlock {
                    set(libc::RLIMIT_MEMLOCK, l)?;
                }
                if self.drop_caps {
                    for cap in [CAP_SYS_NICE, CAP_IPC_LOCK] {
                        if libc::prctl(libc::PR_CAPBSET_DROP, libc::c_ulong::from(cap), 0, 0, 0)
                            != 0
                        {
                            return Err(std::io::Error::last_os_error());
                        }
                    }
                }
                if let Some(uid) = self.uid {
                    if libc::setgroups(0, std::ptr::null()) != 0
                        || libc::setgid(uid) != 0
                        || libc::setuid(uid) != 0
                    {
                        return Err(std::io::Error::last_os_error());
                    }
                }
                Ok(())
            });
        }
    }
}

/// Runs `cmd` (a `fnnpid doctor --json` command line) as `child`; returns
/// its output and its report.
fn run(mut cmd: Command, child: Child) -> (Output, Value) {
    child.apply(&mut cmd);
    let out = cmd.output().expect("fnnpid doctor runs");
    let report = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("the report is JSON ({e}):\n{}", shown(&out)));
    (out, report)
}

/// `fnnpid doctor --json`.
fn doctor_json() -> Command {
    let mut cmd = Command::new(bin("fnnpid"));
    cmd.args(["doctor", "--json"]);
    cmd
}

/// The line `name` of `report`: (status, found, fix).
fn line(report: &Value, name: &str) -> (String, String, String) {
    let c = report["checks"]
        .as_array()
        .and_then(|a| a.iter().find(|c| c["name"] == name))
        .unwrap_or_else(|| panic!("no check `{name}` in {report:#}"));
    let s = |k: &str| c[k].as_str().unwrap_or_default().to_string();
    (s("status"), s("found"), s("fix"))
}

/// Asserts that `name` has `status`, and returns its found and fix.
fn expect(report: &Value, name: &str, status: &str) -> (String, String) {
    let (st, found, fix) = line(report, name);
    assert_eq!(st, status, "`{name}`: {found} (fix: {fix})\n{report:#}");
    (found, fix)
}

/// A directory nobody may enter and read (the workspace may be under a
/// directory nobody cannot), with a copy of `fnnpid` and a namespace root
/// of nobody's (`FNNPID_IOX2_ROOT`), removed on drop.
struct NobodyHome {
    dir: tempfile::TempDir,
    fnnpid: PathBuf,
    ns: PathBuf,
}

impl NobodyHome {
    fn new() -> Self {
        let dir = tempfile::tempdir().expect("temporary directory");
        let mode = |p: &std::path::Path, m| {
            std::fs::set_permissions(p, std::fs::Permissions::from_mode(m)).expect("chmod");
        };
        mode(dir.path(), 0o755);
        let fnnpid = dir.path().join("fnnpid");
        std::fs::copy(bin("fnnpid"), &fnnpid).expect("copy fnnpid");
        let ns = dir.path().join("ns");
        std::fs::create_dir(&ns).expect("namespace root");
        std::os::unix::fs::chown(&ns, Some(NOBODY), Some(NOBODY)).expect("chown");
        mode(&ns, 0o700);
        Self { dir, fnnpid, ns }
    }
}
