//! `fnnpid report` and `fnnpid replay` read a run from `ticks.csv` or from
//! `run.mcap` alike (docs/RECORDINGS.md, "Reading a run back"), and `fnnpid
//! run` attaches `summary.json` to `run.mcap`: one real lockstep run, then
//! its folder with and without the CSV files, and with a truncated MCAP.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use runfolder::recording::read_recording;
use test_support::{
    assert_nothing_left, bin, completed_run, exited_with, json, succeeded, TestEnv,
};

fn fnnpid(what: &str, args: &[&str], dirs: &[&Path]) -> Output {
    let mut cmd = Command::new(bin("fnnpid"));
    cmd.args(args);
    for d in dirs {
        cmd.arg(d);
    }
    test_support::run(what, &mut cmd, Duration::from_secs(120))
}

/// A copy of the run folder `from` at `to` without the files `drop`.
fn copy_without(from: &Path, to: &Path, drop: &[&str]) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let name = e.file_name();
        if e.path().is_file() && !drop.iter().any(|d| name == **d) {
            std::fs::copy(e.path(), to.join(&name)).unwrap();
        }
    }
}

/// The files of two reports that differ (by name), and those only one has.
fn differing(a: &[(PathBuf, Vec<u8>)], b: &[(PathBuf, Vec<u8>)]) -> Vec<String> {
    let names = |x: &[(PathBuf, Vec<u8>)]| x.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
    let mut out: Vec<String> = a
        .iter()
        .filter(|f| !b.contains(f))
        .map(|f| f.0.display().to_string())
        .collect();
    if names(a) != names(b) {
        out.push(format!("{:?} vs {:?}", names(a), names(b)));
    }
    out
}

/// `report.md` and every PNG of a report folder, by name.
fn report_files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut files: Vec<(PathBuf, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "png" || x == "md"))
        .map(|p| (p.file_name().unwrap().into(), std::fs::read(&p).unwrap()))
        .collect();
    files.sort();
    files
}

fn report(env: &TestEnv, run: &Path, out: &str, from: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let out = env.path(out);
    let o = fnnpid(
        "fnnpid report",
        &[
            "report",
            "--from",
            from,
            "--out",
            &out.display().to_string(),
        ],
        &[run],
    );
    succeeded(&format!("fnnpid report --from {from}"), &o);
    report_files(&out)
}

fn replay(env: &TestEnv, run: &Path, out: &str, extra: &[&str]) -> serde_json::Value {
    let out = env.path(out);
    let prefix = format!(
        "{}-{}",
        env.prefix,
        out.file_name().unwrap().to_string_lossy()
    );
    let mut args = vec!["replay", "--prefix", &prefix, "--out"];
    let out_s = out.display().to_string();
    let run_s = run.display().to_string();
    args.extend([out_s.as_str(), "--run", run_s.as_str()]);
    args.extend(extra);
    let o = fnnpid("fnnpid replay", &args, &[]);
    succeeded(&format!("fnnpid replay {extra:?}"), &o);
    json(&out.join("replay.json"))
}

#[test]
fn report_and_replay_read_a_run_from_run_mcap_as_from_ticks_csv() {
    let (env, scenario, ticks) = TestEnv::with_short_scenario("recreaders", 1.5);
    let dir = env.path("run");
    completed_run("lockstep", &scenario, &dir, &env.prefix);

    // (c) summary.json is attached to run.mcap, as written.
    let r = read_recording(&dir.join("run.mcap")).expect("run.mcap reads");
    assert_eq!(
        r.attachment_names(),
        ["scenario.toml", "log.json", "summary.json"]
    );
    let summary = std::fs::read(dir.join("summary.json")).unwrap();
    assert_eq!(r.attachment("summary.json").unwrap().data, summary);
    assert_eq!(r.rows.len() as u64, ticks);
    let csv = runfolder::read_ticks(&dir.join("ticks.csv")).unwrap();
    let text = |rows: &[runfolder::record::TickRecord]| {
        let mut s = String::new();
        rows.iter().for_each(|x| x.write_csv(&mut s));
        s
    };
    assert!(
        text(&r.rows) == text(&csv),
        "the MCAP's rows are ticks.csv's"
    );

    // (a) The same report from either file, also without the CSV files.
    // Named as long as `run`: report.md names the folder (padded tables).
    let mcap_only = env.path("mco");
    copy_without(&dir, &mcap_only, &["ticks.csv", "telemetry.csv"]);
    let from_csv = report(&env, &dir, "report-csv", "csv");
    assert!(from_csv.len() > 1, "report.md and figures: {from_csv:?}");
    let d = differing(&from_csv, &report(&env, &dir, "report-mcap", "mcap"));
    assert!(d.is_empty(), "--from mcap: {d:?}");
    let mut alone = report(&env, &mcap_only, "report-auto", "auto");
    for (name, bytes) in &mut alone {
        if name.as_os_str() == "report.md" {
            let text = String::from_utf8_lossy(bytes);
            let (a, b) = (mcap_only.display().to_string(), dir.display().to_string());
            *bytes = text.replace(&a, &b).into_bytes();
        }
    }
    let d = differing(&from_csv, &alone);
    assert!(d.is_empty(), "run.mcap alone: {d:?}");

    // (b) The replay from run.mcap alone gives the CSV's verdict.
    let a = replay(&env, &dir, "replay-csv", &["--from", "csv"]);
    let b = replay(&env, &mcap_only, "replay-mcap", &[]);
    for k in [
        "ticks",
        "compared",
        "differences",
        "engine",
        "delay_differing",
    ] {
        assert_eq!(a[k], b[k], "{k}: csv {a}, mcap {b}");
    }
    assert_eq!(b["ticks"].as_u64(), Some(ticks), "{b}");
    assert_eq!(b["differences"].as_u64(), Some(0), "{b}");
    let c = replay(&env, &mcap_only, "replay-inproc", &["--in-process"]);
    assert_eq!(c["differences"].as_u64(), Some(0), "{c}");
    assert_eq!(c["engine"], "in-process", "{c}");

    // (d) A truncated run.mcap: an error naming it, not a panic.
    let cut = env.path("cut");
    copy_without(&mcap_only, &cut, &[]);
    let bytes = std::fs::read(cut.join("run.mcap")).unwrap();
    std::fs::write(cut.join("run.mcap"), &bytes[..bytes.len() / 2]).unwrap();
    let o = fnnpid(
        "fnnpid report",
        &["report", "--out"],
        &[&env.path("r-cut"), &cut],
    );
    let err = exited_with("fnnpid report on a truncated run.mcap", &o, 2);
    assert!(
        err.contains("run.mcap") && !err.contains("panicked"),
        "{err}"
    );
    let out = env.path("replay-cut");
    let o = fnnpid(
        "fnnpid replay",
        &["replay", "--out", &out.display().to_string(), "--run"],
        &[&cut],
    );
    let err = exited_with("fnnpid replay on a truncated run.mcap", &o, 2);
    assert!(
        err.contains("run.mcap") && !err.contains("panicked"),
        "{err}"
    );
    assert_nothing_left(&env.prefix);
}
