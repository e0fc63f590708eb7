//! `replay` reproduces every command of any run folder, not only lockstep
//! ones: a short realtime run (stale ticks, holds and skipped releases
//! included, whatever this machine's timing gave it) replays with no
//! difference, in process from its recorded inputs; and the same replay still
//! sees a changed gain, so it cannot pass by comparing nothing.

use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

use tests::{
    assert_nothing_left, bin, completed_run, exited_with, json, read_csv, run, scenario_with,
    shown, succeeded, TestEnv,
};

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

#[test]
fn a_realtime_run_replays_with_no_difference_and_a_gain_change_still_shows() {
    let (env, scenario, ticks) = TestEnv::with_short_scenario("replayrt", 1.0);
    let rec = env.path("recorded");
    completed_run("realtime", &scenario, &rec, &env.prefix);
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
        succeeded(&format!("replay {name}"), &out);
        assert!(
            String::from_utf8_lossy(&out.stdout).contains("no difference"),
            "{}",
            shown(&out)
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
    exited_with("replay of a changed gain (differences exit 1)", &out, 1);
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
    let (env, scenario, ticks) = TestEnv::with_short_scenario("replayls", 1.0);
    let rec = env.path("recorded");
    completed_run("lockstep", &scenario, &rec, &env.prefix);
    for (name, extra, engine) in [
        ("proc", &[][..], "controller-lockstep"),
        ("inproc", &["--in-process"][..], "in-process"),
    ] {
        let out_dir = env.path(&format!("replay-{name}"));
        let out = replay(&rec, &out_dir, &format!("{}{name}", env.prefix), extra);
        succeeded(&format!("replay {name}"), &out);
        let s = json(&out_dir.join("replay.json"));
        assert_eq!(s["engine"], engine, "{s}");
        assert_eq!(s["ticks"].as_u64(), Some(ticks), "{s}");
        assert_eq!(s["differences"].as_u64(), Some(0), "{s}");
        assert_nothing_left(&format!("{}{name}", env.prefix));
    }
    assert_nothing_left(&env.prefix);
}
