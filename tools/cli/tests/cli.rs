//! The `fnnpid` command line, driven as a user drives it: the built binary,
//! real files in a temporary directory, exit codes and the files left behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use runfolder::record::{TickRecord, COLUMNS};
use runfolder::{self, read_ticks, Percentiles, RunFolder, Summary, SummaryMetrics, Timing};

fn fnnpid(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fnnpid"))
        .args(args)
        .output()
        .expect("the fnnpid binary runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn paper() -> String {
    workspace()
        .join("scenarios/paper.toml")
        .display()
        .to_string()
}

fn assert_ok(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed ({:?})\nstdout:\n{}\nstderr:\n{}",
        out.status.code(),
        text(&out.stdout),
        text(&out.stderr)
    );
}

fn is_png(p: &Path) -> bool {
    std::fs::read(p).is_ok_and(|b| b.starts_with(b"\x89PNG\r\n\x1a\n") && b.len() > 1000)
}

/// Every one of `names` in `dir` is a PNG image.
fn assert_pngs(dir: &Path, names: &[&str]) {
    for png in names {
        assert!(is_png(&dir.join(png)), "{png} is a PNG");
    }
}

/// Runs `fnnpid report` on the run folders `runs` into `rep`.
fn report_output(runs: &[&Path], rep: &Path) -> Output {
    let mut args = vec!["report".to_string()];
    args.extend(runs.iter().map(|r| r.display().to_string()));
    args.extend(["--out".to_string(), rep.display().to_string()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    fnnpid(&args)
}

/// [`report_output`], which must succeed; returns its stdout.
fn report(runs: &[&Path], rep: &Path) -> String {
    let out = report_output(runs, rep);
    assert_ok(&out, "fnnpid report");
    text(&out.stdout)
}

/// Runs `fnnpid sim --scenario scenario --out dir`, then `extra`.
fn sim_into(scenario: &str, dir: &Path, extra: &[&str]) -> Output {
    let dir = dir.display().to_string();
    let mut args = vec!["sim", "--scenario", scenario, "--out", &dir];
    args.extend_from_slice(extra);
    fnnpid(&args)
}

/// Runs `fnnpid sim` on the paper scenario into `tmp/name`; it must
/// succeed. Returns the run folder.
fn sim(tmp: &Path, name: &str, controller: &str) -> PathBuf {
    let dir = tmp.join(name);
    let out = sim_into(&paper(), &dir, &["--controller", controller]);
    assert_ok(&out, "fnnpid sim");
    dir
}

/// `out` is a usage error (exit 2); returns its stderr. `what` names the
/// command on failure.
fn usage_error(out: &Output, what: &str) -> String {
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{what}: {err}");
    err
}

#[test]
fn help_explains_every_command() {
    let out = fnnpid(&["--help"]);
    assert_ok(&out, "--help");
    let help = text(&out.stdout);
    for cmd in ["sim", "run", "report", "surface", "results"] {
        assert!(
            help.contains(&format!("  {cmd} ")),
            "--help lists `{cmd}`:\n{help}"
        );
    }
    assert!(help.contains("Exit status"), "{help}");
    for cmd in ["sim", "run", "report", "surface", "results"] {
        let out = fnnpid(&[cmd, "--help"]);
        assert_ok(&out, &format!("{cmd} --help"));
        assert!(text(&out.stdout).contains("Usage: fnnpid"), "{cmd} --help");
    }
    let out = fnnpid(&["sim", "--help"]);
    let help = text(&out.stdout);
    for v in ["pid", "fuzzy-pid", "fnn-pid", "none"] {
        assert!(
            help.contains(v),
            "sim --help names controller `{v}`:\n{help}"
        );
    }
}

#[test]
fn usage_errors_exit_2() {
    for args in [
        &["--no-such-flag"][..],
        &["sim", "--bogus"],
        &["sim", "--scenario", "x.toml"],
        &[
            "sim",
            "--scenario",
            "x.toml",
            "--out",
            "o",
            "--controller",
            "lqr",
        ],
        &["no-such-command"],
        &["report"],
        &[],
    ] {
        let err = usage_error(&fnnpid(args), &format!("{args:?}"));
        assert!(!err.is_empty(), "{args:?} says why");
    }
}

#[test]
fn run_refuses_a_bad_plant_program_before_anything_starts() {
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("run");
    let o = out_dir.display().to_string();
    let not_exec = tmp.path().join("device.txt");
    std::fs::write(&not_exec, "not a program").unwrap();
    let missing = tmp.path().join("no-such-device").display().to_string();
    let not_exec = not_exec.display().to_string();
    let scenario = paper();
    let run = |extra: &[&str]| {
        let mut args = vec!["run", "--scenario", &scenario, "--out", &o];
        args.extend_from_slice(extra);
        fnnpid(&args)
    };
    for (plant, why) in [
        (missing.as_str(), "No such file"),
        (not_exec.as_str(), "not executable"),
        ("fnnpid-no-such-program", "not found on PATH"),
    ] {
        let out = run(&["--mode", "triggered", "--plant", plant]);
        let err = usage_error(&out, &format!("--plant {plant}"));
        assert!(err.contains(plant) && err.contains(why), "{err}");
        assert!(!out_dir.exists(), "nothing written for --plant {plant}");
    }
    // --plant-arg needs --plant.
    let err = usage_error(&run(&["--plant-arg", "x"]), "--plant-arg alone");
    assert!(err.contains("--plant"), "{err}");
    assert!(!out_dir.exists());
}

#[test]
fn bad_scenario_exits_2_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(paper()).unwrap();
    let cases = [
        ("not-toml.toml", "this is [not toml".to_string()),
        ("unknown-key.toml", format!("{good}\nno_such_key = 1\n")),
        (
            "invalid-value.toml",
            toml_with(&good, |v| {
                v["surface"]["stiffness"] = toml::Value::Float(-5.0)
            }),
        ),
    ];
    for (name, body) in cases {
        let file = tmp.path().join(name);
        std::fs::write(&file, body).unwrap();
        let out_dir = tmp.path().join(format!("out-{name}"));
        let err = usage_error(&sim_into(&file.display().to_string(), &out_dir, &[]), name);
        assert!(err.starts_with("error: "), "{name}: {err}");
        if name == "invalid-value.toml" {
            assert!(err.contains("surface.stiffness"), "names the key: {err}");
        }
        assert!(!out_dir.exists(), "{name}: nothing written");
    }
    let missing = tmp.path().join("missing.toml");
    let out_dir = tmp.path().join("out-missing");
    let out = sim_into(&missing.display().to_string(), &out_dir, &[]);
    let err = usage_error(&out, "missing.toml");
    assert!(err.contains("missing.toml"), "{err}");
    assert!(!out_dir.exists());
}

fn toml_with(text: &str, edit: impl FnOnce(&mut toml::Value)) -> String {
    let mut v: toml::Value = toml::from_str(text).unwrap();
    edit(&mut v);
    toml::to_string(&v).unwrap()
}

#[test]
fn sim_writes_the_run_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = sim(tmp.path(), "run", "pid");

    // scenario.toml: the scenario as run, with the override applied.
    let as_run = shared::Scenario::load(dir.join(runfolder::SCENARIO_FILE)).unwrap();
    assert_eq!(
        as_run.controller.kind,
        shared::scenario::ControllerKind::Pid
    );
    let original = shared::Scenario::load(paper()).unwrap();
    let mut expect = original.spec().clone();
    expect.controller.kind = shared::scenario::ControllerKind::Pid;
    assert_eq!(as_run.spec(), &expect);

    // ticks.csv: the required columns and one row per tick.
    let csv = std::fs::read_to_string(dir.join(runfolder::TICKS_FILE)).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for col in [
        "t", "q1", "q2", "dq1", "dq2", "x", "y", "x_ref", "y_ref", "f_n", "f_ref", "tau1", "tau2",
        "kp", "ki", "kd", "kp_f", "ki_f", "kd_f",
    ] {
        assert!(header.contains(&col), "ticks.csv has `{col}`: {header:?}");
    }
    let ticks = read_ticks(&dir.join(runfolder::TICKS_FILE)).unwrap();
    assert_eq!(ticks.len() as u64, original.ticks());
    for (i, k) in ticks.iter().enumerate() {
        assert_eq!(k.tick, i as u64);
    }

    // summary.json: identity and the metrics.
    let summary = runfolder::read_summary(&dir.join(runfolder::SUMMARY_FILE)).unwrap();
    assert_eq!(summary.controller, "pid");
    assert_eq!(summary.mode, "sim");
    assert_eq!(summary.outcome.as_deref(), Some("completed"));
    assert_eq!(summary.ticks, original.ticks());
    // The metrics are the library's (`runfolder::metrics`, whose own test
    // pins the keys scripts read) of the run's own ticks.csv, exactly.
    let want = runfolder::metrics::Metrics::compute(&ticks, &as_run);
    assert_eq!(
        summary.metrics,
        SummaryMetrics::complete(want),
        "summary.json's metrics are those of its ticks.csv"
    );
    assert!(
        summary
            .metrics
            .values
            .as_ref()
            .unwrap()
            .reconv_x_s
            .is_none(),
        "no disturbance: null"
    );
}

#[test]
fn sim_is_deterministic_and_ticks_round_trip_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let a = sim(tmp.path(), "a", "fnn-pid");
    let b = sim(tmp.path(), "b", "fnn-pid");
    let csv_a = std::fs::read(a.join(runfolder::TICKS_FILE)).unwrap();
    let csv_b = std::fs::read(b.join(runfolder::TICKS_FILE)).unwrap();
    assert!(
        csv_a == csv_b,
        "two runs of the same scenario give the same ticks.csv"
    );

    // Parse, write again: the same bytes, so every f64 came back with its bits.
    let ticks = read_ticks(&a.join(runfolder::TICKS_FILE)).unwrap();
    let again = RunFolder::create(&tmp.path().join("c")).unwrap();
    let mut w = again.ticks_writer().unwrap();
    for t in &ticks {
        w.push(t).unwrap();
    }
    assert_eq!(w.finish().unwrap(), ticks.len() as u64);
    let csv_c = std::fs::read(tmp.path().join("c").join(runfolder::TICKS_FILE)).unwrap();
    assert!(
        csv_a == csv_c,
        "read_ticks → TicksWriter reproduces ticks.csv byte for byte"
    );
    let back = read_ticks(&tmp.path().join("c").join(runfolder::TICKS_FILE)).unwrap();
    let bits = |r: &TickRecord| {
        let mut s = String::new();
        r.write_csv(&mut s);
        s
    };
    assert!(ticks
        .iter()
        .zip(&back)
        .all(|(x, y)| x == y || bits(x) == bits(y)));
}

#[test]
fn surface_writes_csv_and_png() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("surface");
    let out = fnnpid(&[
        "surface",
        "--out",
        &dir.display().to_string(),
        "--points",
        "21",
    ]);
    assert_ok(&out, "fnnpid surface");
    let csv = std::fs::read_to_string(dir.join("surface.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("e,ec,dkp,dki,dkd"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 21 * 21);
    for r in &rows {
        assert_eq!(r.len(), 5);
        assert!((-3.0..=3.0).contains(&r[0]) && (-3.0..=3.0).contains(&r[1]));
        assert!(
            r[2].abs() <= 0.3 + 1e-12 && r[3].abs() <= 0.06 + 1e-12 && r[4].abs() <= 3.0 + 1e-12
        );
    }
    assert_eq!((rows[0][0], rows[0][1]), (-3.0, -3.0));
    assert_eq!((rows[440][0], rows[440][1]), (3.0, 3.0));
    assert_pngs(
        &dir,
        &[
            "fig06_surfaces.png",
            "fig06_dkp_3d.png",
            "fig06_dki_3d.png",
            "fig06_dkd_3d.png",
        ],
    );
}

#[test]
fn report_on_sim_folders_writes_figures_and_table() {
    let tmp = tempfile::tempdir().unwrap();
    let pid = sim(tmp.path(), "pid", "pid");
    let fnn = sim(tmp.path(), "fnn", "fnn-pid");
    let rep = tmp.path().join("report");
    report(&[&pid, &fnn], &rep);
    assert_pngs(
        &rep,
        &[
            "fig07_force.png",
            "fig08_force_error.png",
            "fig09_tracking.png",
            "fig10_tracking_error.png",
        ],
    );
    // No disturbance and no timing in sim runs: those figures are skipped, and said so.
    assert!(!rep.join("fig11_disturbance_xy.png").exists());
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    assert!(md.contains("| run | controller | mode | ticks |"), "{md}");
    assert!(md.contains("| pid |") && md.contains("| fnn-pid |"), "{md}");
    assert!(md.contains("![fig07_force.png](fig07_force.png)"), "{md}");
    assert!(md.contains("skipped"), "{md}");
}

/// A run folder as a process run leaves it: a disturbance in the scenario and
/// a `timing` section in the summary. Synthetic ticks; the report must draw
/// Figures 11-12 and the lateness percentiles.
#[test]
fn report_draws_disturbance_and_lateness_when_present() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rt");
    let rf = RunFolder::create(&dir).unwrap();
    let base = shared::Scenario::load(paper()).unwrap();
    let mut spec = base.spec().clone();
    spec.disturbances = vec![shared::scenario::Disturbance {
        kind: shared::scenario::DisturbanceKind::EeForce,
        value: [1.0, -1.0],
        start_s: 0.5,
        end_s: None,
    }];
    spec.timing.duration_s = 1.0;
    let sc = shared::Scenario::from_spec(spec, "test").unwrap();
    rf.write_scenario(&sc).unwrap();
    let mut w = rf.ticks_writer().unwrap();
    for i in 0..1000u64 {
        let t = i as f64 * 1e-3;
        w.push(&TickRecord {
            tick: i,
            t,
            x: [0.5 + 1e-4 * t, 0.4],
            x_ref: [0.5, 0.4],
            x_cmd: [0.5, 0.4 - 1e-4],
            f_n: 10.0 * (1.0 - (-t / 0.1).exp()),
            f_ref: 10.0,
            ..TickRecord::default()
        })
        .unwrap();
    }
    w.finish().unwrap();
    let pct = Percentiles {
        p50: 2000,
        p90: 3000,
        p99: 8000,
        p999: 20000,
        p9999: 40000,
        max: 50000,
    };
    let summary = Summary {
        scenario: "test".into(),
        controller: "fnn-pid".into(),
        mode: "realtime".into(),
        ticks: 1000,
        metrics: SummaryMetrics::complete(runfolder::metrics::Metrics {
            force_settling_s: Some(0.3),
            force_max_err_n: None,
            track_tan_max_err_mm: None,
            track_norm_max_err_mm: None,
            reconv_x_s: Some(0.1),
            reconv_y_s: None,
            reconv_force_s: None,
            force_iae: f64::NAN,
            track_iae: f64::NAN,
        }),
        timing: Some(Timing {
            ticks: 1000,
            lateness_ns: pct,
            compute_ns: pct,
            cycle_ns: pct,
            state_age_ns: pct,
            ..Timing::default()
        }),
        delay: None,
        rt: None,
        outcome: Some("completed".into()),
        log: Some(runfolder::LogFile {
            ticks: 1000,
            ticks_logged: 1000,
            ..runfolder::LogFile::default()
        }),
        degraded: vec!["SCHED_FIFO refused (EPERM)".into()],
        misses: None,
    };
    rf.write_summary(&summary).unwrap();
    assert_eq!(COLUMNS[0], "tick");
    write_timing_hlog(&dir.join(runfolder::TIMING_HLOG_FILE));

    let rep = tmp.path().join("report");
    report(&[&dir], &rep);
    assert_pngs(
        &rep,
        &[
            "fig07_force.png",
            "fig11_disturbance_xy.png",
            "fig12_disturbance_force.png",
            "lateness_percentiles.png",
        ],
    );
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    assert!(md.contains("## Loop timing"), "{md}");
    assert!(
        !md.contains("timing.hlog"),
        "the interval log read cleanly: {md}"
    );
    assert!(md.contains("degraded: SCHED_FIFO refused"), "{md}");
}

#[test]
fn a_folder_given_twice_is_drawn_once_and_namesakes_are_told_apart_by_path() {
    let tmp = tempfile::tempdir().unwrap();
    let a = sim(&tmp.path().join("a"), "run", "fnn-pid");
    let b = sim(&tmp.path().join("b"), "run", "fnn-pid");
    let said = report(&[&a, &a, &b], &tmp.path().join("report"));
    assert!(
        said.contains(&format!(
            "run folder `{}` given more than once: drawn once",
            a.display()
        )),
        "{said}"
    );
    let loaded = tools::report::load_runs(&[a.clone(), a.clone(), b.clone()]).unwrap();
    let labels: Vec<&str> = loaded.runs.iter().map(|r| r.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            format!("fnn-pid ({})", a.display()),
            format!("fnn-pid ({})", b.display())
        ],
        "two folders named `run`: the legend names their paths"
    );
}

#[test]
fn a_run_without_ticks_is_left_out_of_a_report_of_several_and_refused_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let pid = sim(tmp.path(), "pid", "pid");
    let empty = sim(tmp.path(), "empty", "fnn-pid");
    // A run that stopped before its first tick: the header alone.
    let ticks = empty.join("ticks.csv");
    let csv = std::fs::read_to_string(&ticks).unwrap();
    let header = csv.lines().next().unwrap();
    std::fs::write(&ticks, format!("{header}\n")).unwrap();
    let rep = tmp.path().join("report");
    let said = report(&[&pid, &empty], &rep);
    let why = format!("run folder `{}` has no ticks", empty.display());
    assert!(said.contains(&why) && said.contains("left out"), "{said}");
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    assert!(
        md.contains(&why),
        "report.md names the folder left out:\n{md}"
    );
    assert!(md.contains("| pid |"), "{md}");
    // Alone, the empty run is an input error.
    let out = report_output(&[&empty], &tmp.path().join("rep2"));
    let err = usage_error(&out, "report on one empty run");
    assert!(err.contains(&why), "{err}");
}

#[test]
fn report_on_a_folder_that_is_not_a_run_exits_2() {
    let tmp = tempfile::tempdir().unwrap();
    let out = fnnpid(&[
        "report",
        &tmp.path().join("nothing-here").display().to_string(),
        "--out",
        &tmp.path().join("rep").display().to_string(),
    ]);
    let err = usage_error(&out, "report on no run folder");
    assert!(err.contains("summary.json"), "{err}");
}

#[test]
fn sim_into_an_unwritable_place_exits_2() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let out = sim_into(&paper(), &file.join("run"), &[]);
    let err = usage_error(&out, "sim --out below a file");
    assert!(err.contains("cannot create run folder"), "{err}");
}

/// A folder another writer holds (the lock `fnnpid run` and `fnnpid sim`
/// take, here held by the test) is refused with exit 2 and left as it was;
/// once the lock is dropped the same sim goes through.
#[test]
fn sim_into_a_folder_another_run_is_writing_exits_2_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let folder = RunFolder::create(&dir).unwrap();
    let lock = folder.lock().unwrap();
    let out = sim_into(&paper(), &dir, &[]);
    let err = usage_error(&out, "sim --out a locked folder");
    assert!(err.contains("is being written by another run"), "{err}");
    let left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        left,
        [runfolder::LOCK_FILE],
        "nothing written beside the lock"
    );
    drop(lock);
    assert_ok(
        &sim_into(&paper(), &dir, &[]),
        "sim once the lock is dropped",
    );
    assert!(dir.join(runfolder::SUMMARY_FILE).is_file());
}

#[test]
fn sim_into_an_earlier_process_run_folder_leaves_none_of_its_files() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    std::fs::create_dir_all(&dir).unwrap();
    // What an earlier `fnnpid run` left, and the sim does not write.
    for f in ["scenario.toml", "telemetry.csv", "timing.json", "log.json"] {
        std::fs::write(dir.join(f), "earlier run\n").unwrap();
    }
    assert_ok(
        &sim_into(&paper(), &dir, &[]),
        "sim over an earlier run folder",
    );
    for f in ["telemetry.csv", "timing.json", "log.json"] {
        assert!(
            !dir.join(f).exists(),
            "{f} of the earlier run is still there"
        );
    }
    assert!(dir.join(runfolder::SUMMARY_FILE).is_file());
    // A folder that is not a run folder is refused, as `fnnpid run` refuses it.
    let other = tmp.path().join("notes");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("todo.txt"), "keep me\n").unwrap();
    let err = usage_error(
        &sim_into(&paper(), &other, &[]),
        "sim --out a folder of other files",
    );
    assert!(err.contains("is not empty and not a run folder"), "{err}");
    assert!(other.join("todo.txt").is_file());
}

/// An HdrHistogram interval log as the controller writes it: one interval a
/// second, tags `lateness` and `compute`, values in ns.
fn write_timing_hlog(path: &Path) {
    use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
    use hdrhistogram::serialization::V2DeflateSerializer;
    use hdrhistogram::Histogram;
    let mut buf = Vec::new();
    let mut ser = V2DeflateSerializer::new();
    {
        let mut log = IntervalLogWriterBuilder::new()
            .with_start_time(std::time::SystemTime::UNIX_EPOCH)
            .begin_log_with(&mut buf, &mut ser)
            .unwrap();
        for s in 0..3u64 {
            for tag in ["lateness", "compute"] {
                let mut h = Histogram::<u64>::new(3).unwrap();
                for i in 1..=1000u64 {
                    h.record(1000 + i * i / 50 + s * 100).unwrap();
                }
                let t = std::time::Duration::from_secs(s);
                log.write_histogram(&h, t, std::time::Duration::from_secs(1), Tag::new(tag))
                    .unwrap();
            }
        }
    }
    std::fs::write(path, buf).unwrap();
}

/// `results` on shortened copies of the default scenarios (1 s and 6 s
/// instead of 10 s, so the 60 runs stay quick in debug builds): one page with
/// the three tables and every sweep point; a missing scenario is exit 2.
#[test]
fn results_writes_the_page() {
    let tmp = tempfile::tempdir().unwrap();
    let short = |name: &str, duration_s: f64| {
        let text = std::fs::read_to_string(workspace().join("scenarios").join(name)).unwrap();
        let file = tmp.path().join(name);
        std::fs::write(
            &file,
            toml_with(&text, |v| {
                v["timing"]["duration_s"] = toml::Value::Float(duration_s)
            }),
        )
        .unwrap();
        file.display().to_string()
    };
    // The disturbance scenario keeps its step at 5 s.
    let (p, d) = (
        short("paper.toml", 1.0),
        short("paper-disturbance.toml", 6.0),
    );
    let page = |out: &Path| {
        let o = fnnpid(&[
            "results",
            "--paper",
            &p,
            "--disturbance",
            &d,
            "--out",
            &out.display().to_string(),
        ]);
        assert_ok(&o, "fnnpid results");
        assert!(
            text(&o.stdout).contains("targets met:"),
            "{}",
            text(&o.stdout)
        );
        std::fs::read_to_string(out).unwrap()
    };
    let a = page(&tmp.path().join("docs/RESULTS.md"));
    for section in [
        "## Targets (FNN-PID)",
        "## All metrics, default scenarios",
        "## Robustness sweep",
    ] {
        assert!(a.contains(section), "{section}:\n{a}");
    }
    let sweep_rows = a
        .lines()
        .skip_while(|l| !l.starts_with("| stiffness"))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .count();
    assert_eq!(
        sweep_rows, 18,
        "3 stiffnesses × 3 set-points × 2 noise levels"
    );

    let o = fnnpid(&[
        "results",
        "--paper",
        "no-such.toml",
        "--out",
        &tmp.path().join("x.md").display().to_string(),
    ]);
    usage_error(&o, "results --paper no-such.toml");
    assert!(!tmp.path().join("x.md").exists());
}

#[test]
fn sim_with_faults_reproduces_a_realtime_stall_deterministically() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |name: &str, faults: &str| {
        let dir = tmp.path().join(name);
        let out = sim_into(&paper(), &dir, &["--faults", faults]);
        assert_ok(&out, "fnnpid sim --faults");
        (
            text(&out.stderr),
            std::fs::read(dir.join(runfolder::TICKS_FILE)).unwrap(),
        )
    };
    let (err, first) = run("a", "stall:8@5194,stall:10@7283");
    assert!(
        err.contains("faults injected:") && err.contains("18 stale (18 held, 0 safe)"),
        "{err}"
    );
    // The same schedule gives the same bytes; no fault gives plain `sim`.
    let (_, again) = run("b", "stall:8@5194,stall:10@7283");
    assert_eq!(first, again);
    let (_, none) = run("c", "");
    let plain = sim(tmp.path(), "plain", "fnn-pid");
    assert_eq!(
        none,
        std::fs::read(plain.join(runfolder::TICKS_FILE)).unwrap()
    );
    assert_ne!(first, none);
    // A schedule the controller would not survive: its safe stop is the
    // run's outcome in summary.json, as a process run's would be.
    let (_, _) = run("d", "lost@100/1");
    let s = runfolder::read_summary(&tmp.path().join("d").join(runfolder::SUMMARY_FILE)).unwrap();
    let outcome = s.outcome.unwrap_or_default();
    assert!(
        outcome.starts_with("safe stop: plant lost") && outcome.contains("at release"),
        "{outcome}"
    );
}

#[test]
fn sim_with_a_bad_fault_schedule_exits_2_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let out = sim_into(&paper(), &dir, &["--faults", "stall@x"]);
    let err = usage_error(&out, "sim --faults stall@x");
    assert!(
        err.contains("--faults") && err.contains("`stall@x`") && err.contains("KIND one of"),
        "{err}"
    );
    assert!(!dir.exists());
}
