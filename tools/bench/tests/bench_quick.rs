//! `bench --quick` end to end, through the library: every figure the targets
//! and the tables name is present in bench.json and finite. No timing is asserted.
//!
//! The bench spawns `plant_sim`, `controller`, `fnnpid`, `logger` (other
//! packages, so not built for this test by cargo) and `pingpong` from the
//! target directory; the first four are built here, every time, with the
//! same cargo and profile (a no-op when they are up to date), so the test
//! never runs a binary older than its sources.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use bench::BenchArgs;
use clap::Parser;
use serde_json::Value;

#[path = "bench_quick/gate.rs"]
mod gate;

#[derive(Debug, Parser)]
struct Wrapper {
    #[command(flatten)]
    bench: BenchArgs,
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The target profile directory this test runs from (`…/debug` or `…/release`).
fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let deps = exe.parent().expect("deps directory");
    deps.parent().expect("profile directory").to_path_buf()
}

/// Builds the binaries of the other packages the bench spawns into `dir` (the
/// profile directory of this test), with the same cargo and profile.
fn build_loop_binaries(dir: &Path) {
    const OTHERS: [&str; 4] = ["plant_sim", "controller", "fnnpid", "logger"];
    let mut cmd = Command::new(env!("CARGO"));
    cmd.current_dir(workspace())
        .args(["build", "--bins"])
        .args(OTHERS.iter().flat_map(|b| ["-p", b]));
    if dir.file_name().is_some_and(|n| n == "release") {
        cmd.arg("--release");
    }
    if let Some(target) = dir.parent() {
        cmd.env("CARGO_TARGET_DIR", target);
    }
    let status = cmd
        .status()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    assert!(status.success(), "cannot build {OTHERS:?}: {cmd:?} failed");
    for b in OTHERS {
        assert!(
            dir.join(b).is_file(),
            "{b} not built into {}",
            dir.display()
        );
    }
}

/// The scenario the bench runs: the paper's, which must be there.
fn scenario() -> PathBuf {
    let paper = workspace().join("scenarios/paper.toml");
    assert!(
        paper.is_file(),
        "the bench's scenario {} is missing",
        paper.display()
    );
    paper
}

fn get<'a>(v: &'a Value, path: &str) -> &'a Value {
    let mut cur = v;
    for k in path.split('.') {
        cur = cur
            .get(k)
            .unwrap_or_else(|| panic!("bench.json has no `{path}` (missing `{k}`)"));
    }
    cur
}

fn finite(v: &Value, path: &str) {
    let x = get(v, path)
        .as_f64()
        .unwrap_or_else(|| panic!("`{path}` is not a number: {}", get(v, path)));
    assert!(x.is_finite(), "`{path}` is not finite: {x}");
}

/// `bench --quick --out OUT` on the paper's scenario with this profile's
/// binaries, and `extra` flags.
fn quick_args(out: &Path, extra: &[&str]) -> Wrapper {
    let mut args: Vec<std::ffi::OsString> = ["bench", "--quick", "--out"].map(Into::into).into();
    args.push(out.into());
    args.extend(["--scenario".into(), scenario().into()]);
    args.extend(["--bin-dir".into(), bin_dir().into()]);
    args.extend(extra.iter().map(Into::into));
    Wrapper::parse_from(args)
}

#[test]
fn bench_quick_writes_every_figure() {
    let bins = bin_dir();
    build_loop_binaries(&bins);
    let out = tempfile::tempdir().expect("temp dir");
    // Two rounds, so the gated figures have a spread for the gate below.
    // A lateness run lasts jitter-secs / rounds: `--jitter-secs 4` keeps it
    // as long as the one-round quick bench's. No `--rate-secs`: a rate run
    // of quick's 1 s / 2 rounds would end before the paper's motion starts
    // (1 s), so the bench stretches it to that plus a period.
    let w = quick_args(out.path(), &["--rounds", "2", "--jitter-secs", "4"]);
    let before = shared::affinity::usable_cpus();
    let code = bench::run(&w.bench).expect("bench runs");
    // The bench ran off the controller's CPU and gave this thread its CPUs back.
    assert_eq!(shared::affinity::usable_cpus(), before);
    let text = std::fs::read_to_string(out.path().join("bench.json")).expect("bench.json written");
    let v: Value = serde_json::from_str(&text).expect("bench.json is JSON");
    assert_eq!(get(&v, "errors"), &serde_json::json!({}), "stages failed");
    assert_eq!(code, ExitCode::SUCCESS);
    // Each round of the lockstep stage and of the rate sweep is recorded.
    assert_eq!(get(&v, "lockstep.rounds").as_array().map(Vec::len), Some(2));
    assert_eq!(
        get(&v, "rate.round_max_clean_hz").as_array().map(Vec::len),
        Some(2)
    );
    let run_s = get(&v, "rate.run_s").as_f64().unwrap_or(0.0);
    assert!(run_s > 1.0, "a rate run covers the motion start: {run_s} s");
    let json = out.path().join("bench.json");
    gate::passes_a_run_against_itself_and_fails_a_worse_one(&json);
    for key in [
        "lockstep.ratio",
        "lockstep.ratio_over_bound",
        "lockstep.split.ratio",
        "rate.max_clean_hz",
    ] {
        gate::a_higher_baseline_fails(&json, key);
    }
    // The floor and the loop in cyclictest's `-h` format, side by side.
    for name in bench::jitter::HIST_FILES {
        let text = std::fs::read_to_string(out.path().join(name))
            .unwrap_or_else(|e| panic!("{name} not written: {e}"));
        let h = runfolder::hist::CyclicHist::parse(&text)
            .unwrap_or_else(|e| panic!("{name} does not parse as cyclictest -h: {e}"));
        let cols = if name == "floor-and-loop.hist" { 2 } else { 1 };
        assert_eq!(h.columns.len(), cols, "{name}");
    }

    for h in [
        "ipc.loop_rtt_ns",
        "ipc.iceoryx2_rtt_ns",
        "ipc.uds_rtt_ns",
        "jitter.sleep_ns",
        "jitter.spin_ns",
        "jitter.sleep_off_ns",
        "jitter.spin_off_ns",
        "jitter.cyclictest_ns",
        "jitter.cyclictest_laptop_ns",
        "bridge.iceoryx2_hop_ns",
        "bridge.zenoh_hop_ns",
        "bridge.without_bridge.lateness_ns",
        "bridge.with_bridge.lateness_ns",
    ] {
        for p in ["p50", "p99", "p999", "max"] {
            finite(&v, &format!("{h}.{p}"));
        }
    }
    for f in [
        "ipc.loop_over_iceoryx2.p50",
        "ipc.uds_over_loop.p50",
        "jitter.sleep_over_cyclictest.p99",
        "jitter.spin_over_cyclictest.p99",
        "jitter.sleep_off_over_cyclictest_laptop.p99",
        "jitter.spin_off_over_cyclictest_laptop.p99",
        "jitter.cyclictest_laptop_over_cyclictest.p99",
        "jitter.sleep_off_over_sleep.p99",
        "rate.max_clean_hz",
        "lockstep.ticks_per_s",
        "lockstep.inprocess_ticks_per_s",
        "lockstep.ratio",
        "compute.plant_step_ns.p50",
        "machine.cores",
    ] {
        finite(&v, f);
    }
    // The one-way hops from the stamps, each over bare iceoryx2's one-way
    // latency in the same round; the command's less the plant's turnaround
    // (plant_sim prints it).
    finite(&v, "ipc.plant_turnaround_ns.p50");
    for hop in ["command", "state"] {
        for p in ["p50", "p99"] {
            finite(&v, &format!("ipc.one_way.{hop}_over_iceoryx2.{p}"));
        }
    }
    assert_eq!(
        get(&v, "ipc.one_way.rounds")[0]["command_source"],
        "less_plant_turnaround"
    );
    // The rate sweep's misses, each put down to a cause or not.
    let share = get(&v, "misses.attributed_share").as_f64();
    assert!(share.is_some_and(|s| (0.0..=1.0).contains(&s)), "{share:?}");
    // The one-CPU floor of the lockstep pair: measured exactly where the
    // launcher pins the pair (two or three usable CPUs), and only there.
    // The CPUs the bench's children get (the bench itself ran off one).
    let cpus = bench::procs::child_cpus().len();
    if (2..tools::launch::placement::PAIR_BELOW_CPUS).contains(&cpus) {
        for p in ["p50", "p99", "max"] {
            finite(&v, &format!("lockstep.handover_rtt_ns.{p}"));
        }
        finite(&v, "lockstep.one_cpu_bound");
        finite(&v, "lockstep.pair_cpu");
    } else {
        assert!(get(&v, "lockstep.handover_rtt_ns").is_null());
    }
    // The loaded floor: cyclictest beside the rest of the loop (two CPUs or more).
    if get(&v, "machine.cores").as_u64().unwrap_or(1) >= 2 {
        for p in ["p50", "p99", "p999", "max"] {
            finite(&v, &format!("jitter.loaded.cyclictest_ns.{p}"));
        }
        finite(&v, "jitter.loaded.over_unloaded.p99");
        finite(&v, "jitter.loaded.sleep_over_loaded.p99");
        assert!(get(&v, "jitter.loaded.loop_ticks").as_u64().unwrap_or(0) > 0);
        assert_ne!(
            get(&v, "jitter.loaded.controller_cpu"),
            get(&v, "jitter.settings.cpu"),
            "the loaded floor's controller runs away from cyclictest's CPU"
        );
    } else {
        assert!(get(&v, "jitter.loaded_error").is_string());
    }
    // The CPU latency request: asked and held in the runs with it, not asked
    // without it; what was granted is where the target reads it.
    assert_eq!(
        get(&v, "jitter.rt.asked.cpu_latency_us"),
        &serde_json::json!(0)
    );
    assert!(get(&v, "jitter.rt_off.asked.cpu_latency_us").is_null());
    assert!(get(&v, "jitter.rt_off.granted.cpu_latency_us").is_null());
    finite(&v, "rt_granted.granted.cpu_latency_us");
    for law in ["pid", "fuzzy-pid", "fnn-pid"] {
        for p in ["p50", "p99", "max"] {
            finite(&v, &format!("compute_ns.{law}.{p}"));
        }
    }
    let rows = get(&v, "rate.rows")
        .as_array()
        .expect("rate.rows is a list");
    assert_eq!(rows.len(), 5, "one row per rate of the sweep");
    // A rate may fail to run (a debug build cannot keep 20 kHz); then it says why.
    // The lowest rate must run.
    for (i, row) in rows.iter().enumerate() {
        finite(row, "miss_ratio_limit");
        assert!(row["clean"].is_boolean());
        if row["error"].is_null() {
            for f in [
                "miss_ratio",
                "lateness_p99_ns",
                "cyclictest_p99_ns",
                "lateness_over_cyclictest_p99",
                "cyclictest_late_share",
            ] {
                finite(row, f);
            }
            // The tick's phases, whenever the controller reports them.
            let hz = row["hz"].as_u64().unwrap_or(0);
            let summary = out.path().join(format!("rate/round1/{hz}hz/summary.json"));
            let summary: Value = serde_json::from_str(
                &std::fs::read_to_string(&summary).expect("the rate run's summary.json"),
            )
            .expect("summary.json is JSON");
            if summary["timing"].get("phases").is_some() {
                for ph in ["wake", "drain", "compute", "send"] {
                    finite(row, &format!("phases_p99_ns.{ph}"));
                }
            }
            assert!(
                row["ticks"].as_u64().unwrap_or(0) > 0,
                "rate row {i} ran no ticks"
            );
            assert!(row["cyclictest_loops"].as_u64().unwrap_or(0) > 0);
        } else {
            assert!(i > 0, "the 1 kHz run failed: {}", row["error"]);
            assert!(!row["error"].as_str().unwrap_or("").is_empty());
        }
    }
    assert!(get(&v, "machine.preempt_rt").is_boolean());
    assert!(!get(&v, "machine.cpu_model")
        .as_str()
        .unwrap_or("")
        .is_empty());
    assert!(!get(&v, "machine.kernel").as_str().unwrap_or("").is_empty());
    assert!(
        !get(&v, "rt_granted").is_null(),
        "real-time settings granted are recorded"
    );
    assert!(!get(&v, "command").as_str().unwrap_or("").is_empty());
    let footprint = get(&v, "footprint").as_object();
    assert!(
        footprint.is_some_and(|m| !m.is_empty()),
        "footprint recorded"
    );
    // Every target names its bench.json key and has a verdict; the latency
    // targets are all there.
    let targets = get(&v, "targets").as_array().expect("targets is a list");
    for t in targets {
        assert!(t["met"].is_boolean());
        assert!(!t["key"].as_str().unwrap_or("").is_empty());
        // A met target has a measured value.
        if t["met"] == serde_json::json!(true) {
            assert!(t["value"].as_f64().is_some_and(f64::is_finite), "{t}");
        }
    }
    let keys: Vec<&str> = targets.iter().filter_map(|t| t["key"].as_str()).collect();
    for k in [
        "jitter.sleep_over_cyclictest.p99",
        "rate.max_clean_hz",
        "ipc.one_way.command_over_iceoryx2.p50",
        "ipc.one_way.state_over_iceoryx2.p99",
        "misses.attributed_share",
        "lockstep.ratio",
        "rt_granted.granted.cpu_latency_us",
    ] {
        assert!(keys.contains(&k), "no target on `{k}`: {keys:?}");
    }
    let per_rate = keys
        .iter()
        .filter(|k| k.ends_with("lateness_over_cyclictest_p99"))
        .count();
    assert_eq!(per_rate, 2, "rate targets at 1 and 10 kHz: {keys:?}");
    let md = std::fs::read_to_string(out.path().join("bench.md")).expect("bench.md written");
    assert!(md.contains("| target |"), "bench.md has the targets table");
    assert!(md.contains("cyclictest --laptop, no request"));
    assert!(out.path().join("lateness-percentiles.png").is_file());
    assert!(out
        .path()
        .join("lateness-percentiles-no-request.png")
        .is_file());
}

/// `--stages` runs only the stages it names: the others stay null in
/// bench.json and their targets are not evaluated.
#[test]
fn only_the_stages_named_run() {
    let out = tempfile::tempdir().expect("temp dir");
    let w = quick_args(out.path(), &["--stages", "compute"]);
    assert_eq!(w.bench.stages, [bench::Stage::Compute]);
    let code = bench::run(&w.bench).expect("bench runs");
    assert_eq!(code, ExitCode::SUCCESS);
    let text = std::fs::read_to_string(out.path().join("bench.json")).expect("bench.json written");
    let v: Value = serde_json::from_str(&text).expect("bench.json is JSON");
    finite(&v, "compute.plant_step_ns.p50");
    for stage in ["ipc", "jitter", "rate", "lockstep", "bridge"] {
        assert!(
            get(&v, stage).is_null(),
            "`{stage}` ran: {}",
            get(&v, stage)
        );
    }
    let targets = get(&v, "targets").as_array().expect("targets is a list");
    assert!(
        !targets.is_empty(),
        "the compute stage's target is evaluated"
    );
    assert!(
        targets
            .iter()
            .all(|t| t["key"].as_str().is_some_and(|k| k.starts_with("compute"))),
        "only the compute targets: {targets:?}"
    );
}
