//! Two users on one machine: another user's run beside ours, on the same
//! prefix, both complete; each user has its own iceoryx2 namespace (root
//! directory and `/dev/shm` prefix, `shared::namespace`), and neither can
//! open the other's: a process pointed at the other user's namespace is
//! refused with a message naming the owner, and the other user's files can
//! be neither listed nor opened.

use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use shared::msg::JointCommand;
use shared::namespace::{self, CONFIG_ENV, ROOT_ENV};
use test_support::{
    assert_nothing_left, bin, is_root, json, missing_prerequisite, pids_with_arg, prerequisite,
    run, services_under, wait_until, ChildGuard, TestEnv,
};

use crate::{launcher, serial, Spy};

const INTRUDER: &str = "fnnpid-intruder";

/// The uid of [`INTRUDER`], creating the user when it does not exist.
fn ensure_intruder() -> Result<u32, String> {
    let uid = || {
        Command::new("id")
            .arg("-u")
            .arg(INTRUDER)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .and_then(|o| String::from_utf8_lossy(&o.stdout).trim().parse().ok())
    };
    if let Some(u) = uid() {
        return Ok(u);
    }
    let out = Command::new("useradd")
        .args([
            "--system",
            "--no-create-home",
            "--shell",
            "/usr/sbin/nologin",
            INTRUDER,
        ])
        .output()
        .map_err(|e| format!("useradd: {e}"))?;
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    uid().ok_or_else(|| format!("no uid for {INTRUDER} after useradd"))
}

/// A directory every user can read, with copies of the binaries and the
/// scenario (the test's own directory is private), and a run folder the
/// intruder owns.
fn public_dir(env: &TestEnv, scenario: &Path, uid: u32) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let d = std::env::temp_dir().join(format!("fnnpid-public-{}", env.prefix));
    std::fs::create_dir_all(&d).unwrap();
    std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o755)).unwrap();
    for b in ["fnnpid", "logger", "controller", "plant_sim"] {
        std::fs::copy(bin(b), d.join(b)).unwrap();
    }
    std::fs::copy(scenario, d.join("scenario.toml")).unwrap();
    let theirs = d.join("theirs");
    std::fs::create_dir_all(&theirs).unwrap();
    std::os::unix::fs::chown(&theirs, Some(uid), Some(uid)).unwrap();
    d
}

/// `cmd` as the intruder, with none of our namespace settings.
fn as_intruder(public: &Path, extra_env: &[(&str, String)], program: &str) -> Command {
    let mut c = Command::new("runuser");
    c.current_dir(public)
        .args(["-u", INTRUDER, "--", "env"])
        .args(["-u", ROOT_ENV, "-u", CONFIG_ENV, "-u", "XDG_RUNTIME_DIR"])
        .args(extra_env.iter().map(|(k, v)| format!("{k}={v}")))
        .arg(public.join(program));
    c
}

/// An iceoryx2 config file naming exactly `root` and `prefix`.
fn config_file(path: &Path, root: &str, prefix: &str) -> PathBuf {
    std::fs::write(
        path,
        format!("[global]\nroot-path = \"{root}\"\nprefix = \"{prefix}\"\n"),
    )
    .unwrap();
    path.to_path_buf()
}

/// Is a `controller` of user `uid` running with `prefix` on its command line?
fn controller_of(prefix: &str, uid: u32) -> bool {
    pids_with_arg(prefix).into_iter().any(|p| {
        let comm = std::fs::read_to_string(format!("/proc/{p}/comm")).unwrap_or_default();
        let owner = std::fs::metadata(format!("/proc/{p}")).map(|m| m.uid());
        comm.trim() == "controller" && owner.ok() == Some(uid)
    })
}

/// A controller on `prefix` in the namespace of `config`: it must be refused
/// before it opens anything, saying whose the root is.
fn assert_refused(who: &str, mut cmd: Command, scenario: &Path, prefix: &str, owner: u32) {
    let out = run(
        who,
        cmd.arg("--scenario")
            .arg(scenario)
            .args(["--prefix", prefix, "--mode", "realtime"]),
        Duration::from_secs(30),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    eprintln!("{who}: {}: {err}", out.status);
    assert_eq!(out.status.code(), Some(1), "{who} was let in:\n{err}");
    assert!(
        err.contains("is refused") && err.contains(&format!("belongs to uid {owner}")),
        "{who}: the refusal names the owner:\n{err}"
    );
}

/// Names of the services under `prefix` in the namespace `root`, `shm_prefix`
/// (read directly with iceoryx2: root may read another user's files).
fn services_in(root: &str, shm_prefix: &str, prefix: &str) -> Vec<String> {
    use iceoryx2::prelude::{Config, FileName, Path as IoxPath, SemanticString};
    let mut config = Config::default();
    config
        .global
        .set_root_path(&IoxPath::new(root.as_bytes()).unwrap());
    config.global.prefix = FileName::new(shm_prefix.as_bytes()).unwrap();
    services_under(&config, prefix)
}

#[test]
fn another_users_run_beside_ours_completes_and_neither_can_open_the_others_services() {
    let _serial = serial();
    if !prerequisite(
        is_root(),
        "creating a second user and running as it needs root",
    ) {
        return;
    }
    let uid = match ensure_intruder() {
        Ok(u) => u,
        Err(e) => {
            missing_prerequisite(&format!("cannot create user {INTRUDER}: {e}"));
            return;
        }
    };
    let (env, scenario, ticks) = TestEnv::with_scenario("access", |s| {
        s.timing.duration_s = 6.0;
        s.runtime.max_consecutive_misses = Some(0);
        // The intruder runs without real-time priority on a shared machine.
        s.runtime.plant_lost_ticks = 100_000;
    });
    let public = public_dir(&env, &scenario, uid);
    let ours = namespace::namespace().expect("our namespace");
    let (our_root, our_prefix) = (ours.root().to_string(), ours.prefix());
    let (their_root, their_prefix) = (format!("/tmp/iceoryx2-{uid}/"), namespace::user_prefix(uid));

    // Both runs, same prefix, at the same time.
    let our_dir = env.path("ours");
    let mut our_run = launcher(&env, &scenario, "realtime", &our_dir);
    let mut their_run = ChildGuard::spawn(
        "their fnnpid run",
        as_intruder(&public, &[], "fnnpid")
            .args(["run", "--mode", "realtime", "--scenario", "scenario.toml"])
            .args(["--out", "theirs", "--prefix", &env.prefix]),
    );
    assert!(
        wait_until(Duration::from_secs(30), || controller_of(&env.prefix, 0)
            && controller_of(&env.prefix, uid)),
        "both controllers should run"
    );
    // Ours is alone in our namespace: one command publisher.
    let mut spy = Spy::<JointCommand>::new(&env.prefix);
    spy.wait_for(Duration::from_secs(10), "no commands", |c| c.len() > 100);
    assert_eq!(
        spy.publishers(),
        1,
        "only our controller publishes in our namespace"
    );

    // The intruder, given our exact root and prefix, is refused by the check…
    let ours_toml = config_file(&public.join("ours.toml"), &our_root, &our_prefix);
    let cmd = as_intruder(
        &public,
        &[(CONFIG_ENV, ours_toml.display().to_string())],
        "controller",
    );
    assert_refused(
        "intruder in our namespace",
        cmd,
        &public.join("scenario.toml"),
        &env.prefix,
        0,
    );
    // …and the kernel: it can neither list our root nor open our segments.
    let probe = run(
        "intruder probe",
        Command::new("runuser").args(["-u", INTRUDER, "--", "sh", "-c"]).arg(format!(
            "ls {our_root} >/dev/null 2>&1 && echo 'open: {our_root}'; \
             for f in /dev/shm/{our_prefix}*; do \
               case \"$f\" in *.global_mgmt) continue;; esac; \
               if [ -e \"$f\" ] && {{ [ -r \"$f\" ] || [ -w \"$f\" ]; }}; then echo \"open: $f\"; fi; \
             done; true"
        )),
        Duration::from_secs(30),
    );
    let open = String::from_utf8_lossy(&probe.stdout);
    assert!(
        open.trim().is_empty(),
        "files another user can open:\n{open}"
    );

    // We, given theirs, are refused too (root could read the files: the check
    // is what keeps a run out of another user's namespace).
    assert!(
        wait_until(Duration::from_secs(10), || Path::new(&their_root).is_dir()),
        "their root {their_root} exists"
    );
    let theirs_toml = config_file(&env.path("theirs.toml"), &their_root, &their_prefix);
    let mut cmd = Command::new(bin("controller"));
    cmd.env(CONFIG_ENV, &theirs_toml).env_remove(ROOT_ENV);
    assert_refused("us in their namespace", cmd, &scenario, &env.prefix, uid);

    // Both runs complete, every tick accounted for, undisturbed.
    spy.drain();
    assert_eq!(spy.publishers(), 1);
    drop(spy);
    for (who, run, dir) in [
        ("our run", &mut our_run, our_dir.clone()),
        ("their run", &mut their_run, public.join("theirs")),
    ] {
        assert!(
            wait_until(Duration::from_secs(60), || run.try_wait().is_some()),
            "{who} did not finish"
        );
        let log = json(&dir.join("log.json"));
        assert_eq!(
            log["ticks_logged"].as_u64().unwrap() + log["ticks_lost"].as_u64().unwrap(),
            ticks,
            "{who}: {log}"
        );
        let summary = json(&dir.join("summary.json"));
        assert_eq!(summary["ticks"].as_u64(), Some(ticks), "{who}: {summary}");
    }
    let (status, err) = our_run.wait_status(Duration::from_secs(1));
    assert!(status.success(), "our run: {status}\n{err}");
    let (status, err) = their_run.wait_status(Duration::from_secs(1));
    assert!(status.success(), "their run: {status}\n{err}");

    // Each namespace is the user's own, private, and left clean.
    for (root, owner) in [(&our_root, 0), (&their_root, uid)] {
        let md = std::fs::symlink_metadata(root).unwrap();
        assert_eq!(md.uid(), owner, "{root}");
        assert_eq!(md.mode() & 0o077, 0, "{root} is private: {:o}", md.mode());
    }
    assert_eq!(
        services_in(&their_root, &their_prefix, &env.prefix),
        Vec::<String>::new()
    );
    let _ = std::fs::remove_dir_all(&public);
    assert_nothing_left(&env.prefix);
}
