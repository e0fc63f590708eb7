//! `run.mcap` and `metadata.yaml` (docs/RECORDINGS.md), read by the tools
//! people use: `python/read_recording.py` decodes every message of the MCAP
//! with `mcap` + `mcap-ros2-support` and reads the JointState and
//! WrenchStamped messages through `rosbags`' rosbag2 reader, and checks that
//! the telemetry ticks are `ticks.csv`'s and that logged + lost = ticks.
//!
//! The runs are 2.5 s (the target is a 10 s run: the checks do not
//! depend on the length, and CI's time is shared).

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use test_support::{
    assert_nothing_left, completed_run, json, logged_run, python, repo_file, shown, TestEnv,
};

/// Whether Python imports the readers' packages; a failure under CI.
fn reader_ready() -> bool {
    test_support::python_imports(&["mcap", "mcap_ros2", "rosbags"])
}

/// `read_recording.py --json` on `dir`: its report; the test fails with the
/// reader's output when a check failed.
fn read(dir: &Path) -> serde_json::Value {
    let out = Command::new(python())
        .arg(repo_file("python/read_recording.py"))
        .arg(dir)
        .arg("--json")
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "read_recording.py failed:\n{}",
        shown(&out)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("not JSON ({e}):\n{}", shown(&out)))
}

/// The report agrees with `log.json`, and the channels' counts with it;
/// the attachments are `attachments`.
fn check(dir: &Path, ticks: u64, attachments: &[&str]) -> serde_json::Value {
    let r = read(dir);
    let log = json(&dir.join("log.json"));
    assert_eq!(r["failures"], serde_json::json!([]), "{r}");
    assert_eq!(r["ticks"].as_u64(), Some(ticks), "{r}");
    for k in ["ticks_logged", "ticks_lost"] {
        assert_eq!(r[k], log[k], "{k}: MCAP {r}, log.json {log}");
    }
    let logged = r["ticks_logged"].as_u64().expect("ticks_logged");
    let lost = r["ticks_lost"].as_u64().expect("ticks_lost");
    assert_eq!(logged + lost, ticks);
    let counts = &r["counts"];
    assert_eq!(counts["/fnnpid/telemetry"].as_u64(), Some(logged), "{r}");
    assert_eq!(counts["/fnnpid/state"], log["state_samples"], "{r}");
    assert_eq!(counts["/fnnpid/command"], log["command_samples"], "{r}");
    for t in ["/joint_states", "/contact_wrench"] {
        assert_eq!(r["rosbags_counts"][t], counts["/fnnpid/state"], "{t}: {r}");
    }
    assert_eq!(r["attachments"], serde_json::json!(attachments), "{r}");
    assert_eq!(r["run"]["contract_version"], "2", "{r}");
    r
}

#[test]
fn a_realtime_run_is_a_recording_every_reader_opens() {
    if !reader_ready() {
        return;
    }
    let (env, scenario, ticks) = TestEnv::with_short_scenario("recording", 2.5);
    let dir = env.path("run");
    completed_run("realtime", &scenario, &dir, &env.prefix);
    // `fnnpid run` attaches summary.json after the logger's two.
    let r = check(&dir, ticks, &["scenario.toml", "log.json", "summary.json"]);
    assert_eq!(r["run"]["mode"], "realtime", "{r}");
    assert!(dir.join("metadata.yaml").is_file());
    // The loop's lateness in cyclictest's `-h` format, read by the reader the
    // bench reads cyclictest's own output with: one wake-up per release.
    let hist = dir.join(runfolder::hist::LATENESS_HIST_FILE);
    let text = std::fs::read_to_string(&hist).expect("fnnpid run writes lateness.hist");
    let h =
        runfolder::hist::CyclicHist::parse(&text).expect("lateness.hist parses as cyclictest -h");
    assert_eq!(h.columns.len(), 1, "one thread: the controller's loop");
    let wakeups = h.columns[0].total() + h.columns[0].overflows;
    assert!(
        wakeups > ticks / 2 && wakeups <= ticks,
        "{wakeups} wake-ups in lateness.hist for {ticks} ticks"
    );
    assert_nothing_left(&env.prefix);
}

#[test]
fn a_stalled_logger_records_its_gaps_in_the_mcap_too() {
    if !reader_ready() {
        return;
    }
    let (env, scenario, ticks) = TestEnv::with_scenario("recstall", |s| {
        s.timing.duration_s = 2.5;
        s.runtime.realtime_logger_buffer = 64;
        s.runtime.max_consecutive_misses = Some(0);
    });
    let dir = env.path("run");
    let (logger, plant, controller) = logged_run(&env, &scenario, &dir, "realtime");
    std::thread::sleep(Duration::from_millis(500));
    logger.signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(700));
    logger.signal(libc::SIGCONT);
    for (name, p) in [
        ("controller", controller),
        ("plant_sim", plant),
        ("logger", logger),
    ] {
        let (s, err) = p.wait_status(Duration::from_secs(60));
        assert!(s.success(), "{name} failed ({s}):\n{err}");
    }
    // Processes started by hand: no launcher, no summary.json.
    let r = check(&dir, ticks, &["scenario.toml", "log.json"]);
    assert!(
        r["ticks_lost"].as_u64() >= Some(64),
        "a stalled logger loses ticks and the MCAP says so: {r}"
    );
    assert_nothing_left(&env.prefix);
}

#[test]
fn no_mcap_writes_the_csv_files_only() {
    // Through `fnnpid run --no-mcap`: the launcher passes it to the logger.
    let (env, scenario, ticks) = TestEnv::with_short_scenario("recnomcap", 1.5);
    let dir = env.path("run");
    let out = test_support::run(
        "fnnpid run --no-mcap",
        test_support::fnnpid_run("lockstep", &scenario, &dir, &env.prefix).arg("--no-mcap"),
        Duration::from_secs(120),
    );
    test_support::succeeded("fnnpid run --no-mcap", &out);
    let log = json(&dir.join("log.json"));
    assert_eq!(log["ticks_logged"].as_u64(), Some(ticks), "{log}");
    assert!(dir.join("ticks.csv").is_file());
    assert!(!dir.join("run.mcap").exists(), "--no-mcap wrote run.mcap");
    assert!(!dir.join("metadata.yaml").exists());
    assert_nothing_left(&env.prefix);
}
