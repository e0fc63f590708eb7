//! A logger killed mid-run (docs/RECORDINGS.md, "A logger that died"):
//! `fnnpid run --mode realtime`, its logger sent SIGKILL once `run.mcap` holds
//! more than one chunk; the run fails (exit 1), says that `run.mcap` was
//! recovered, and the folder then reads: `runfolder`'s reader gives a prefix
//! of the ticks logged, Python's `mcap` (with `mcap_ros2`'s decoder) decodes
//! every message and `rosbags` opens the folder as a rosbag2 bag, with the
//! same count. `fnnpid recover` on it then has nothing to do.

use std::process::Command;
use std::time::Duration;

use runfolder::recording::{read_recording, RECOVERED_METADATA};
use test_support::{
    assert_nothing_left, bin, exited_with, fnnpid_run, launched_children, program_of, python,
    succeeded, wait_until, ChildGuard, TestEnv,
};

/// Whether Python imports the readers' packages; a failure under CI.
fn readers_ready() -> bool {
    test_support::python_imports(&["mcap", "mcap_ros2", "rosbags"])
}

/// Decodes every message with `mcap` + `mcap_ros2`, and counts the bag's
/// messages with `rosbags`: prints `mcap_count rosbags_count`.
const READERS: &str = r#"
import sys
from pathlib import Path
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
d = Path(sys.argv[1])
with open(d / "run.mcap", "rb") as f:
    n = sum(1 for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
with Reader(d) as bag:
    m = sum(1 for _ in bag.messages())
    assert m == bag.message_count, (m, bag.message_count)
print(n, m)
"#;

/// The ticks of `telemetry.csv`'s complete lines (the logger was killed
/// mid-write).
fn csv_ticks(path: &std::path::Path) -> Vec<u64> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let complete = text.rfind('\n').map_or("", |at| &text[..at]);
    complete
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next()?.parse().ok())
        .collect()
}

#[test]
fn a_killed_loggers_recording_is_recovered_and_reads() {
    let (env, scenario, ticks) = TestEnv::with_short_scenario("recrecover", 6.0);
    let dir = env.path("run");
    let mut cmd = fnnpid_run("realtime", &scenario, &dir, &env.prefix);
    cmd.arg("--no-report");
    let launcher = ChildGuard::spawn("fnnpid run", &mut cmd);
    let kids = launched_children(&env.prefix, launcher.pid());
    let logger = *kids
        .iter()
        .find(|p| program_of(**p).as_deref() == Some("logger"))
        .expect("a logger among the children");
    // More than one chunk (1 MiB uncompressed, about 1.7 s) on disk.
    let mcap = dir.join("run.mcap");
    let grown = wait_until(Duration::from_secs(60), || {
        std::fs::metadata(&mcap).is_ok_and(|m| m.len() > 800_000)
    });
    assert!(grown, "run.mcap did not grow past 800 kB");
    // SAFETY: kill(2) on a child of the launcher we started, still running.
    assert_eq!(unsafe { libc::kill(logger as i32, libc::SIGKILL) }, 0);
    let out = launcher.wait_output(Duration::from_secs(120));
    let stderr = exited_with("fnnpid run (logger killed)", &out, 1);
    assert!(stderr.contains("logger failed"), "{stderr}");
    assert!(
        stderr.contains("run.mcap: recovered: ") && stderr.contains("messages kept"),
        "{stderr}"
    );
    assert_nothing_left(&env.prefix);

    // Our reader: a prefix of the ticks the logger logged.
    let r = read_recording(&mcap).expect("the recovered run.mcap reads");
    let kept = r.ticks();
    assert!(
        !kept.is_empty() && (kept.len() as u64) < ticks,
        "{}",
        kept.len()
    );
    assert!(kept.windows(2).all(|w| w[0] < w[1]), "ticks in order");
    let csv = csv_ticks(&dir.join("telemetry.csv"));
    let n = kept.len().min(csv.len());
    assert_eq!(kept[..n], csv[..n], "the MCAP's ticks are telemetry.csv's");
    let messages: u64 = r.counts.values().sum();
    assert_eq!(
        r.metadata[RECOVERED_METADATA]["messages_kept"],
        messages.to_string()
    );
    assert!(stderr.contains(&format!("recovered: {messages} messages kept")));
    assert!(dir.join("metadata.yaml").is_file(), "metadata.yaml written");
    // summary.json was attached to the recovered file.
    assert_eq!(r.attachment_names().last(), Some(&"summary.json"));

    // Nothing left to do.
    let again = test_support::run(
        "fnnpid recover",
        Command::new(bin("fnnpid")).arg("recover").arg(&dir),
        Duration::from_secs(60),
    );
    succeeded("fnnpid recover", &again);
    assert!(String::from_utf8_lossy(&again.stdout).contains("nothing to recover"));

    // The readers nobody here wrote.
    if !readers_ready() {
        return;
    }
    let py = Command::new(python())
        .args(["-c", READERS])
        .arg(&dir)
        .output()
        .expect("run python");
    assert!(
        py.status.success(),
        "python readers failed: {}",
        String::from_utf8_lossy(&py.stderr)
    );
    let counts = String::from_utf8_lossy(&py.stdout).trim().to_string();
    assert_eq!(counts, format!("{messages} {messages}"), "mcap, rosbags");
}
