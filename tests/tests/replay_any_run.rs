//! `replay` reproduces every command of any run folder, not only lockstep
//! ones: a short realtime run (stale ticks, holds and skipped releases
//! included, whatever this machine's timing gave it) replays with no
//! difference, in process from its recorded inputs; and the same replay still
//! sees a changed gain, so it cannot pass by comparing nothing.

use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

use tests::{assert_nothing_left, bin, read_csv, run, scenario_with, short_scenario, TestEnv};

fn fnnpid_run(scenario: &Path, mode: &str, out: &Path, prefix: &str) -> Output {
    run(
        "fnnpid run",
        Command::new(bin("fnnpid"))
            .args(["run", "--mode", mode, "--scenario"])
            .arg(scenario)
            .arg("--out")
            .arg(out)
            .arg("--prefix")
            .arg(prefix),
        Duration::from_secs(120),
    )
}

fn replay(run_dir: &Path, out: &Path, prefix: &str, extra: &[&str]) -> Output {
    run(
        "replay",
        Command::new(bin("replay"))
            .arg("--run")
            .arg(run_dir)
            .arg("--out")
            .arg(out)
            .arg("--prefix")
            .arg(prefix)
            .args(extra),
        Duration::from_secs(120),
    )
}

fn text(out: &Output) -> String {
    format!(
        "status {}\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn json(path: &Path) -> serde_json::Value {
    let t = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&t).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn a_realtime_run_replays_with_no_difference_and_a_gain_change_still_shows() {
    let env = TestEnv::new("replayrt");
    let scenario = env.path("scenario.toml");
    let ticks = short_scenario(&scenario, 1.0, None);
    let rec = env.path("recorded");
    let out = fnnpid_run(&scenario, "realtime", &rec, &env.prefix);
    assert!(
        out.status.success(),
        "fnnpid run --mode realtime: {}",
        text(&out)
    );
    let (_, rows) = read_csv(&rec.join("telemetry.csv"));
    assert_eq!(
        rows.len() as u64,
        ticks,
        "every tick's telemetry was logged"
    );

    // As the run was recorded: the automatic choice (in process unless every
    // tick stepped on its own state), then in process in any case.
    for (name, extra) in [("auto", &[][..]), ("inproc", &["--in-process"][..])] {
        let out_dir = env.path(&format!("replay-{name}"));
        let out = replay(&rec, &out_dir, &format!("{}{name}", env.prefix), extra);
        assert!(out.status.success(), "replay {name}: {}", text(&out));
        assert!(
            String::from_utf8_lossy(&out.stdout).contains("no difference"),
            "{}",
            text(&out)
        );
        let s = json(&out_dir.join("replay.json"));
        assert_eq!(s["ticks"].as_u64(), Some(ticks), "{s}");
        assert_eq!(s["compared"].as_u64(), Some(2 * ticks), "{s}");
        assert_eq!(s["differences"].as_u64(), Some(0), "{s}");
        assert_eq!(s["decisions_differing"].as_u64(), Some(0), "{s}");
        if name == "inproc" {
            assert_eq!(s["engine"], "in-process", "{s}");
        }
    }

    // A changed gain changes commands: the replay reports them.
    let edited = env.path("edited.toml");
    scenario_with(&edited, |s| {
        s.runtime.max_consecutive_misses = Some(0);
        s.timing.duration_s = 1.0;
        s.controller.position.kp *= 1.5;
    });
    let out_dir = env.path("replay-gain");
    let scen = edited.display().to_string();
    let out = replay(
        &rec,
        &out_dir,
        &format!("{}g", env.prefix),
        &["--in-process", "--scenario", &scen],
    );
    assert_eq!(
        out.status.code(),
        Some(1),
        "differences exit 1: {}",
        text(&out)
    );
    let s = json(&out_dir.join("replay.json"));
    let n = s["differences"].as_u64().expect("differences");
    assert!(n > 0 && n <= 2 * ticks, "{s}");
    for p in [
        env.prefix.clone(),
        format!("{}auto", env.prefix),
        format!("{}inproc", env.prefix),
        format!("{}g", env.prefix),
    ] {
        assert_nothing_left(&p);
    }
}

#[test]
fn a_lockstep_run_replays_the_same_in_process_as_through_the_controller() {
    let env = TestEnv::new("replayls");
    let scenario = env.path("scenario.toml");
    let ticks = short_scenario(&scenario, 1.0, None);
    let rec = env.path("recorded");
    let out = fnnpid_run(&scenario, "lockstep", &rec, &env.prefix);
    assert!(
        out.status.success(),
        "fnnpid run --mode lockstep: {}",
        text(&out)
    );
    for (name, extra, engine) in [
        ("proc", &[][..], "controller-lockstep"),
        ("inproc", &["--in-process"][..], "in-process"),
    ] {
        let out_dir = env.path(&format!("replay-{name}"));
        let out = replay(&rec, &out_dir, &format!("{}{name}", env.prefix), extra);
        assert!(out.status.success(), "replay {name}: {}", text(&out));
        let s = json(&out_dir.join("replay.json"));
        assert_eq!(s["engine"], engine, "{s}");
        assert_eq!(s["ticks"].as_u64(), Some(ticks), "{s}");
        assert_eq!(s["differences"].as_u64(), Some(0), "{s}");
        assert_nothing_left(&format!("{}{name}", env.prefix));
    }
    assert_nothing_left(&env.prefix);
}
