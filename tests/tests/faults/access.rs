//! A process of another user can neither open nor publish into the run's
//! services.

use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use shared::msg::JointCommand;
use shared::services::Service;
use test_support::{assert_nothing_left, bin, missing_prerequisite, run, scenario_with, TestEnv};

use crate::{serial, start, Spy};

const INTRUDER: &str = "fnnpid-intruder";

fn ensure_intruder() -> Result<(), String> {
    let exists = Command::new("id")
        .arg("-u")
        .arg(INTRUDER)
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if exists {
        return Ok(());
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
    if out.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

/// A directory every user can read, with copies of the binaries and the
/// scenario (the test's own directory is private).
fn public_dir(env: &TestEnv) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let d = std::env::temp_dir().join(format!("fnnpid-public-{}", env.prefix));
    std::fs::create_dir_all(&d).unwrap();
    std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o755)).unwrap();
    for b in ["controller", "plant_sim"] {
        std::fs::copy(bin(b), d.join(b)).unwrap();
    }
    d
}

#[test]
fn a_process_of_another_user_cannot_open_or_publish_into_the_services() {
    let _serial = serial();
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        missing_prerequisite("creating a second user and running as it needs root");
        return;
    }
    if let Err(e) = ensure_intruder() {
        missing_prerequisite(&format!("cannot create user {INTRUDER}: {e}"));
        return;
    }
    let env = TestEnv::new("access");
    let scenario = env.path("scenario.toml");
    scenario_with(&scenario, |s| {
        s.timing.duration_s = 60.0;
        s.runtime.max_consecutive_misses = 0;
    });
    let public = public_dir(&env);
    std::fs::copy(&scenario, public.join("scenario.toml")).unwrap();
    let mut spy = Spy::<JointCommand>::new(&env.prefix, Service::Command);
    let mut plant = start("plant_sim", &env, &scenario, "realtime", &[]);
    let mut controller = start("controller", &env, &scenario, "realtime", &[]);
    assert!(spy.until(Duration::from_secs(30), |c| c.len() > 200));
    assert_eq!(spy.publishers(), 1);

    // The intruder tries to be a second controller and a second plant.
    for b in ["controller", "plant_sim"] {
        let out = run(
            "intruder",
            Command::new("runuser")
                .args(["-u", INTRUDER, "--"])
                .arg(public.join(b))
                .arg("--scenario")
                .arg(public.join("scenario.toml"))
                .args(["--prefix", &env.prefix, "--mode", "realtime"]),
            Duration::from_secs(30),
        );
        let err = String::from_utf8_lossy(&out.stderr);
        eprintln!("{b} as {INTRUDER}: {}: {err}", out.status);
        assert!(
            !out.status.success(),
            "{b} of another user was let in:\n{err}"
        );
        assert!(err.contains("error"), "the refusal says why:\n{err}");
    }
    // Nor can it touch the files directly.
    let probe = run(
        "intruder probe",
        Command::new("runuser").args(["-u", INTRUDER, "--", "sh", "-c"]).arg(
            "for f in /dev/shm/iox2_* /tmp/iceoryx2/*/* /tmp/iceoryx2/*/*/*; do \
               case \"$f\" in *.global_mgmt) continue;; esac; \
               if [ -e \"$f\" ] && { [ -r \"$f\" ] || [ -w \"$f\" ]; }; then echo \"open: $f\"; fi; \
             done; ls /tmp/iceoryx2/services >/dev/null 2>&1 && echo 'open: services dir'; true",
        ),
        Duration::from_secs(30),
    );
    let open = String::from_utf8_lossy(&probe.stdout);
    assert!(
        open.trim().is_empty(),
        "files another user can open:\n{open}"
    );

    // The run was not disturbed: one publisher, both alive.
    spy.drain();
    assert_eq!(
        spy.publishers(),
        1,
        "only our controller publishes commands"
    );
    assert!(plant.try_wait().is_none() && controller.try_wait().is_none());
    controller.signal(libc::SIGTERM);
    plant.signal(libc::SIGTERM);
    let _ = controller.wait_status(Duration::from_secs(20));
    let _ = plant.wait_status(Duration::from_secs(20));
    let _ = std::fs::remove_dir_all(&public);
    drop(spy);
    assert_nothing_left(&env.prefix);
}
