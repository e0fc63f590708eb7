//! Bad command lines to the four binaries (`fnnpid run`, `plant_sim`,
//! `controller`, `logger`): unknown flags, conflicting or invalid options, a
//! bad prefix or scenario, a run folder that cannot be written. Each is a
//! clear error with exit code 2 before anything starts: no process, no
//! service, no run folder is left behind.

use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

use test_support::{
    assert_nothing_left, bin, can_unshare_mounts, exited_with, is_root, leftover_services,
    prerequisite, read_only_bind, run, short_scenario, TestEnv,
};

/// Runs `name args…` and returns its output.
fn call(name: &str, args: &[&str]) -> Output {
    run(
        name,
        Command::new(bin(name)).args(args),
        Duration::from_secs(60),
    )
}

/// The arguments every process takes, plus `extra`.
fn base<'a>(name: &str, scenario: &'a str, prefix: &'a str, out: &'a str) -> Vec<&'a str> {
    let mut a = vec![
        "--scenario",
        scenario,
        "--prefix",
        prefix,
        "--mode",
        "lockstep",
    ];
    if name != "plant_sim" {
        a.extend(["--out", out]);
    }
    a
}

/// Asserts exit code 2, an error naming `needle`, and nothing left behind.
fn refused(what: &str, out: &Output, needle: &str, env: &TestEnv) {
    let err = exited_with(what, out, 2);
    assert!(
        err.contains(needle),
        "{what}: the error must mention `{needle}`:\n{err}"
    );
    assert!(
        leftover_services(&env.prefix).is_empty(),
        "{what}: a service was created"
    );
    assert_nothing_left(&env.prefix);
}

/// The arguments `run --scenario S --out O --prefix P extra…` of `fnnpid`.
fn run_args<'a>(
    scenario: &'a str,
    out: &'a str,
    prefix: &'a str,
    extra: &[&'a str],
) -> Vec<&'a str> {
    let mut a = vec![
        "run",
        "--scenario",
        scenario,
        "--out",
        out,
        "--prefix",
        prefix,
    ];
    a.extend_from_slice(extra);
    a
}

/// `fnnpid run --scenario S --out O --prefix P extra…`.
fn fnnpid_run(scenario: &str, out: &str, prefix: &str, extra: &[&str]) -> Output {
    call("fnnpid", &run_args(scenario, out, prefix, extra))
}

#[test]
fn unknown_flags_are_refused_by_every_binary() {
    let (env, scenario, _) = TestEnv::with_short_scenario("unknownflag", 1.5);
    let (s, out) = (scenario.to_str().unwrap(), env.path("run"));
    let o = out.to_str().unwrap();
    for name in ["plant_sim", "controller", "logger"] {
        let mut a = base(name, s, &env.prefix, o);
        a.push("--frobnicate");
        refused(name, &call(name, &a), "--frobnicate", &env);
    }
    let out_run = fnnpid_run(s, o, &env.prefix, &["--frobnicate"]);
    refused("fnnpid run", &out_run, "--frobnicate", &env);
    assert!(!out.exists(), "no run folder for a bad command line");
}

#[test]
fn conflicting_and_invalid_options_are_refused() {
    let (env, scenario, _) = TestEnv::with_short_scenario("conflict", 1.5);
    let (s, out) = (scenario.to_str().unwrap(), env.path("run"));
    let o = out.to_str().unwrap();
    // The same option twice with different values.
    for name in ["plant_sim", "controller"] {
        let mut a = base(name, s, &env.prefix, o);
        a.extend(["--mode", "realtime"]);
        refused(name, &call(name, &a), "--mode", &env);
    }
    let r = fnnpid_run(
        s,
        o,
        &env.prefix,
        &["--mode", "lockstep", "--mode", "realtime"],
    );
    refused("fnnpid run --mode twice", &r, "--mode", &env);
    // A mode the launcher does not have, a law that does not exist.
    let r = fnnpid_run(s, o, &env.prefix, &["--mode", "freerun"]);
    refused("fnnpid run --mode freerun", &r, "freerun", &env);
    let r = fnnpid_run(s, o, &env.prefix, &["--controller", "lqr"]);
    refused("fnnpid run --controller lqr", &r, "lqr", &env);
    // A prefix that cannot name a service.
    for name in ["plant_sim", "controller", "logger"] {
        std::fs::create_dir_all(&out).unwrap();
        let a = base(name, s, "a/b", o);
        refused(name, &call(name, &a), "invalid prefix", &env);
        std::fs::remove_dir_all(&out).unwrap();
    }
    let r = fnnpid_run(s, o, "a/b", &[]);
    refused("fnnpid run --prefix a/b", &r, "invalid prefix", &env);
    assert!(!out.exists(), "no run folder for a bad command line");
}

#[test]
fn a_bad_scenario_is_refused_by_every_binary_naming_the_key() {
    let env = TestEnv::new("badscenario");
    let scenario = env.path("bad.toml");
    let good = env.path("good.toml");
    short_scenario(&good, 1.5, None);
    let text = std::fs::read_to_string(&good)
        .unwrap()
        .replace("stiffness = 10000.0", "stiffness = -5.0");
    assert!(text.contains("stiffness = -5.0"), "the edit applies");
    std::fs::write(&scenario, text).unwrap();
    let (s, out) = (scenario.to_str().unwrap(), env.path("run"));
    let o = out.to_str().unwrap();
    for name in ["plant_sim", "controller", "logger"] {
        std::fs::create_dir_all(&out).unwrap();
        let a = base(name, s, &env.prefix, o);
        refused(name, &call(name, &a), "surface.stiffness", &env);
        std::fs::remove_dir_all(&out).unwrap();
    }
    let r = fnnpid_run(s, o, &env.prefix, &[]);
    refused("fnnpid run", &r, "surface.stiffness", &env);
    assert!(!out.exists(), "no run folder for a bad scenario");
}

#[test]
fn a_run_folder_that_cannot_be_written_is_refused_before_anything_starts() {
    let (env, scenario, _) = TestEnv::with_short_scenario("unwritable", 1.5);
    let s = scenario.to_str().unwrap();
    // Under a regular file, and under /proc (refused even to root).
    let file = env.path("a-file");
    std::fs::write(&file, "x").unwrap();
    let under_file = file.join("run");
    let under_proc = Path::new("/proc/fnnpid-cannot-exist/run");
    for dir in [under_file.as_path(), under_proc] {
        let d = dir.to_str().unwrap();
        let r = fnnpid_run(s, d, &env.prefix, &[]);
        refused("fnnpid run", &r, d, &env);
        let c = call("controller", &base("controller", s, &env.prefix, d));
        refused("controller", &c, "--out", &env);
        let l = call("logger", &base("logger", s, &env.prefix, d));
        refused("logger", &l, "does not exist", &env);
    }
    // A read-only directory: for a user other than root its mode (0555)
    // refuses the write; root (as CI runs) ignores the mode, so there it is
    // also mounted read-only, in a private mount namespace around `fnnpid
    // run` (`read_only_bind`), where even root's write fails (EROFS).
    use std::os::unix::fs::PermissionsExt;
    let ro = env.path("read-only");
    std::fs::create_dir_all(&ro).unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    let mut cmd = if is_root() {
        if !prerequisite(
            can_unshare_mounts(),
            "as root, a read-only run folder needs a read-only bind mount: `unshare --mount` (util-linux)",
        ) {
            return;
        }
        let mut c = read_only_bind(&ro, &ro);
        c.arg(bin("fnnpid"));
        c
    } else {
        Command::new(bin("fnnpid"))
    };
    let d = ro.join("run");
    let d = d.to_str().unwrap();
    cmd.args(run_args(s, d, &env.prefix, &[]));
    let r = run("fnnpid run", &mut cmd, Duration::from_secs(60));
    refused("fnnpid run (read-only parent)", &r, d, &env);
    assert!(
        !Path::new(d).exists(),
        "no run folder in a read-only directory"
    );
}

#[test]
fn a_cpu_this_machine_does_not_give_is_refused_before_anything_starts() {
    // Scenario validation cannot know the machine: `runtime.cpu` one past
    // the last usable CPU passes it, and must still be refused (not run
    // degraded) by the launcher, the controller and the bench.
    let env = TestEnv::new("badcpu");
    let cpus = shared::affinity::usable_cpus();
    let beyond = cpus[cpus.len() - 1] + 1;
    let scenario = env.path("scenario.toml");
    test_support::scenario_with(&scenario, |spec| {
        spec.timing.duration_s = 1.5;
        spec.runtime.cpu = Some(beyond);
    });
    let s = scenario.to_str().unwrap();
    let out = env.path("run");
    let o = out.to_str().unwrap();
    let needle = format!("runtime.cpu = {beyond}");
    let r = fnnpid_run(s, o, &env.prefix, &[]);
    refused("fnnpid run", &r, &needle, &env);
    assert!(
        !out.exists(),
        "no run folder for a CPU the machine does not give"
    );
    let c = call("controller", &base("controller", s, &env.prefix, o));
    refused("controller", &c, &needle, &env);
    let allowed = format!("allowed: {}", cpus[0]);
    assert!(
        String::from_utf8_lossy(&c.stderr).contains(&allowed),
        "the refusal names the CPUs allowed"
    );
    let bench_out = env.path("bench");
    let cpu = beyond.to_string();
    let b = call(
        "fnnpid",
        &[
            "bench",
            "--quick",
            "--scenario",
            s,
            "--cpu",
            &cpu,
            "--out",
            bench_out.to_str().unwrap(),
        ],
    );
    refused("fnnpid bench", &b, &format!("--cpu {beyond}"), &env);
    assert!(!bench_out.exists(), "the bench writes nothing on bad input");
}
