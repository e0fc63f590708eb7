//! The CPU-latency request (`runtime.cpu_latency_us`): every process on a
//! clock holds `/dev/cpu_dma_latency` open while its loop runs, reports what
//! it asked and what is in effect, and a refusal is a `degraded:` line, never
//! a failed run. Lockstep and `"off"` hold nothing.
//!
//! Behaviour only: which file descriptors a process holds, what `timing.json`
//! and `summary.json` say. No timing is asserted.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use tests::{
    bin, can_unshare_mounts, is_root, json, pids_with_arg, prerequisite, read_only_bind,
    scenario_with, shown, succeeded, wait_until, ChildGuard, TestEnv,
};

/// Whether process `pid` holds a file descriptor on `/dev/cpu_dma_latency`.
fn holds_request(pid: u32) -> bool {
    let Ok(fds) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return false;
    };
    fds.flatten().any(|fd| {
        std::fs::read_link(fd.path())
            .map(|t| t == Path::new("/dev/cpu_dma_latency"))
            .unwrap_or(false)
    })
}

fn comm(pid: u32) -> String {
    std::fs::read_to_string(format!("/proc/{pid}/comm"))
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

/// Starts `fnnpid run` of a 3 s scenario with `cpu_latency` (TOML value, or
/// none for the default) in `mode`, run by `wrap` (a command the program and
/// its arguments are appended to, e.g. `unshare`) if given; returns, for each of controller,
/// plant_sim and logger seen running, whether it held the request, plus the
/// run's output and folder.
fn run(
    env: &TestEnv,
    mode: &str,
    cpu_latency: Option<shared::scenario::CpuLatency>,
    wrap: Option<Command>,
) -> (
    Vec<(String, bool)>,
    std::process::Output,
    std::path::PathBuf,
) {
    let scenario = env.path("scenario.toml");
    scenario_with(&scenario, |s| {
        // Lockstep runs about 100 k ticks/s: give it as long a wall time as
        // the 3 s realtime run, so the loops are alive when looked at.
        s.timing.duration_s = if mode == "lockstep" { 300.0 } else { 3.0 };
        s.runtime.max_consecutive_misses = Some(0);
        s.runtime.cpu_latency_us = cpu_latency;
    });
    let out_dir = env.path("run");
    let mut cmd = match wrap {
        Some(mut c) => {
            c.arg(bin("fnnpid"));
            c
        }
        None => Command::new(bin("fnnpid")),
    };
    cmd.arg("run")
        .arg("--scenario")
        .arg(&scenario)
        .args([
            "--mode",
            mode,
            "--prefix",
            &env.prefix,
            "--no-report",
            "--out",
        ])
        .arg(&out_dir);
    let launcher = ChildGuard::spawn("fnnpid run", &mut cmd);
    // Look at the children while their loops run.
    let mut seen: Vec<(String, bool)> = Vec::new();
    wait_until(Duration::from_secs(30), || {
        let pids = pids_with_arg(&env.prefix);
        let loops: Vec<u32> = pids
            .into_iter()
            .filter(|&p| matches!(comm(p).as_str(), "controller" | "plant_sim"))
            .collect();
        if loops.len() < 2 {
            return false;
        }
        std::thread::sleep(Duration::from_millis(800));
        seen = pids_with_arg(&env.prefix)
            .into_iter()
            .filter(|&p| matches!(comm(p).as_str(), "controller" | "plant_sim" | "logger"))
            .map(|p| (comm(p), holds_request(p)))
            .collect();
        true
    });
    let out = launcher.wait_output(Duration::from_secs(60));
    (seen, out, out_dir)
}

/// `what` held no request, and the loops `loops` were seen running (holding
/// nothing proves something only if they were looked at).
fn held_nothing(seen: &[(String, bool)], what: &str, loops: &[&str]) {
    for name in loops {
        assert!(
            seen.iter().any(|(n, _)| n == name),
            "{what}: {name} was not seen running: {seen:?}"
        );
    }
    assert!(
        seen.iter().all(|(_, h)| !h),
        "{what} held a request: {seen:?}"
    );
}

#[test]
fn realtime_processes_hold_the_request_and_report_it() {
    if !prerequisite(is_root(), "writing /dev/cpu_dma_latency needs root") {
        return;
    }
    let env = TestEnv::new("cpulat");
    let (seen, out, dir) = run(&env, "realtime", None, None);
    succeeded("fnnpid run", &out);
    let held = |name: &str| seen.iter().any(|(n, h)| n == name && *h);
    assert!(held("controller"), "controller held no request: {seen:?}");
    assert!(held("plant_sim"), "plant_sim held no request: {seen:?}");
    // The logger owns no clock: it asks for nothing.
    assert!(
        !seen.iter().any(|(n, h)| n == "logger" && *h),
        "the logger held a request: {seen:?}"
    );
    let timing = json(&dir.join("timing.json"));
    assert_eq!(timing["rt"]["asked"]["cpu_latency_us"], 0, "{timing}");
    assert_eq!(timing["rt"]["granted"]["cpu_latency_us"], 0, "{timing}");
    let summary = json(&dir.join("summary.json"));
    assert_eq!(summary["rt"]["granted"]["cpu_latency_us"], 0, "{summary}");
    // Nothing is left holding it once the run is over.
    assert!(pids_with_arg(&env.prefix).is_empty());
}

#[test]
fn lockstep_and_off_hold_nothing() {
    let env = TestEnv::new("cpulatoff");
    let (seen, out, dir) = run(&env, "lockstep", None, None);
    succeeded("fnnpid run", &out);
    held_nothing(&seen, "lockstep", &["controller", "plant_sim"]);
    let timing = json(&dir.join("timing.json"));
    assert!(
        timing["rt"]["asked"]["cpu_latency_us"].is_null(),
        "{timing}"
    );
    assert!(
        timing["rt"]["granted"]["cpu_latency_us"].is_null(),
        "{timing}"
    );

    let env = TestEnv::new("cpulatoff2");
    let (seen, out, dir) = run(
        &env,
        "realtime",
        Some(shared::scenario::CpuLatency::Off),
        None,
    );
    succeeded("fnnpid run", &out);
    held_nothing(&seen, "\"off\"", &["controller"]);
    let timing = json(&dir.join("timing.json"));
    assert!(
        timing["rt"]["asked"]["cpu_latency_us"].is_null(),
        "{timing}"
    );
}

#[test]
fn a_refused_request_is_a_degraded_line_and_the_run_completes() {
    // A private mount namespace where /dev/cpu_dma_latency is a read-only
    // file: opening it for writing fails even for root (EROFS).
    if !prerequisite(
        can_unshare_mounts(),
        "needs root and `unshare --mount` (util-linux)",
    ) {
        return;
    }
    let env = TestEnv::new("cpulatrefused");
    let fake = env.path("fake_cpu_dma_latency");
    std::fs::write(&fake, [0u8; 4]).unwrap();
    let wrap = read_only_bind(&fake, Path::new("/dev/cpu_dma_latency"));
    let (_seen, out, dir) = run(&env, "realtime", None, Some(wrap));
    succeeded("fnnpid run", &out);
    let text = shown(&out);
    assert!(
        text.contains("degraded: cpu latency request refused"),
        "no degraded line for the refused request:\n{text}"
    );
    let timing = json(&dir.join("timing.json"));
    assert_eq!(timing["rt"]["asked"]["cpu_latency_us"], 0, "{timing}");
    assert!(
        timing["rt"]["granted"]["cpu_latency_us"].is_null(),
        "{timing}"
    );
    let degraded = timing["degraded"].to_string();
    assert!(degraded.contains("cpu latency request refused"), "{timing}");
    assert!(degraded.contains("/dev/cpu_dma_latency"), "{timing}");
}
