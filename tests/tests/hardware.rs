//! External I/O processes against the real `controller` and `logger`: the Rust
//! hardware template (`hwio_template`, loopback device), the Python plant
//! (`python/plant.py`, PyPI `iceoryx2`), triggered mode (the device owns the
//! clock), `fnnpid run --plant` with the template and the Python plant in the
//! simulator's place (a bad `--plant` starts nothing; a plant that dies early
//! leaves partial metrics and the logger's safe-stop end), and replay of
//! recorded run folders into the controller.
//!
//! Every test has its own prefix and directory (`tests::TestEnv`), guards its
//! children (killed and reaped on failure) and ends with
//! `assert_nothing_left(prefix)`. The Python tests need `iceoryx2` importable by
//! `python3` (or `$FNNPID_PYTHON`); `.ci/run` installs it with
//! `pip install -r python/requirements.txt`. Where it is missing they print why
//! and return — except under CI (`CI=true`), where they fail.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use tests::{
    assert_nothing_left, bin, read_csv, repo_file, run, scenario_with, wait_until, ChildGuard,
    TestEnv,
};

const RUN_TIMEOUT: Duration = Duration::from_secs(120);

/// The paper scenario cut to 1 s (1000 ticks): the force settles near 10 N in
/// about 0.3 s. Realtime-type runs never safe-stop on misses here (the test
/// machine is shared): `max_consecutive_misses = 0`.
fn one_second(dest: &Path) -> u64 {
    scenario_with(dest, |s| {
        s.timing.duration_s = 1.0;
        s.runtime.max_consecutive_misses = 0;
        s.runtime.plant_lost_ticks = 100_000;
    })
}

fn python() -> String {
    std::env::var("FNNPID_PYTHON").unwrap_or_else(|_| "python3".to_string())
}

/// Whether the Python `iceoryx2` package can be imported; prints why not.
/// Under CI (`CI=true`, where `.ci/run` installs it) a missing package fails
/// the test instead: the Python path must run there.
fn python_ready() -> bool {
    let out = Command::new(python())
        .args(["-c", "import iceoryx2"])
        .output();
    let why = match out {
        Ok(o) if o.status.success() => return true,
        Ok(o) => format!(
            "python `iceoryx2` is not importable ({}); install it with \
             `pip install -r python/requirements.txt`",
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Err(e) => format!("cannot run `{}`: {e}", python()),
    };
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "under CI the Python tests must run: {why}"
    );
    println!("SKIPPED: {why}");
    false
}

/// Waits until the logger's `telemetry` subscription exists (it is created
/// last), so the run cannot start before the logger sees tick 0.
fn wait_logger_ready(prefix: &str, logger: &mut ChildGuard) {
    use shared::services;
    let node = services::node("hwtest").expect("test node");
    let tele = services::open_observer::<shared::msg::Telemetry>(
        &node,
        prefix,
        services::Service::Telemetry,
        16_384,
    )
    .expect("telemetry service");
    let ready = wait_until(Duration::from_secs(30), || {
        assert!(logger.try_wait().is_none(), "the logger exited early");
        services::peers(&tele).1 >= 1
    });
    assert!(ready, "the logger did not subscribe within 30 s");
}

/// The logger of a run in `mode` (the mode sizes the services it creates).
fn logger(env: &TestEnv, scenario: &Path, dir: &Path, mode: &str) -> ChildGuard {
    std::fs::create_dir_all(dir).expect("run folder");
    let mut g = ChildGuard::spawn(
        "logger",
        Command::new(bin("logger"))
            .arg("--scenario")
            .arg(scenario)
            .arg("--prefix")
            .arg(&env.prefix)
            .arg("--out")
            .arg(dir)
            .args(["--mode", mode]),
    );
    wait_logger_ready(&env.prefix, &mut g);
    g
}

fn controller(env: &TestEnv, scenario: &Path, mode: &str, dir: &Path) -> ChildGuard {
    ChildGuard::spawn(
        "controller",
        Command::new(bin("controller"))
            .arg("--scenario")
            .arg(scenario)
            .arg("--prefix")
            .arg(&env.prefix)
            .arg("--mode")
            .arg(mode)
            .arg("--out")
            .arg(dir),
    )
}

fn check_success(what: &str, out: &Output) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{what} failed ({}):\n--- stdout\n{stdout}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

/// Telemetry of every tick reached the logger: log.json and one row per tick.
fn assert_every_tick_logged(dir: &Path, ticks: u64) {
    let log = json(&dir.join("log.json"));
    assert_eq!(log["ticks_logged"].as_u64(), Some(ticks), "log.json: {log}");
    assert_eq!(log["ticks_lost"].as_u64(), Some(0), "log.json: {log}");
    let (_, rows) = read_csv(&dir.join("telemetry.csv"));
    assert_eq!(rows.len() as u64, ticks, "telemetry.csv rows");
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], k.to_string(), "telemetry.csv row {k}");
    }
}

/// (f_n, f_ref) of every `ticks.csv` row.
fn forces(dir: &Path) -> Vec<(f64, f64)> {
    let (h, rows) = read_csv(&dir.join("ticks.csv"));
    let col = |name: &str| h.iter().position(|c| c == name).expect(name);
    let (f, r) = (col("f_n"), col("f_ref"));
    rows.iter()
        .map(|row| (row[f].parse().unwrap(), row[r].parse().unwrap()))
        .collect()
}

/// The force moves to the set-point: the mean error of the last 100 ticks is a
/// small fraction of the first 100's, and the last force is within 1 N.
fn assert_force_settles(dir: &Path) {
    let f = forces(dir);
    assert!(f.len() >= 500, "{} rows", f.len());
    let err = |s: &[(f64, f64)]| s.iter().map(|(f, r)| (r - f).abs()).sum::<f64>() / s.len() as f64;
    let first = err(&f[..100]);
    let last = err(&f[f.len() - 100..]);
    let (f_end, r_end) = f[f.len() - 1];
    assert!(r_end > 0.0, "a force set-point is configured");
    assert!(
        last < 0.2 * first && (r_end - f_end).abs() < 1.0,
        "force did not settle: mean |error| first 100 ticks {first:.3} N, last 100 {last:.3} N, \
         final f_n {f_end:.3} N for f_ref {r_end} N"
    );
}

/// Starts logger + I/O process + controller, waits for all three; returns the
/// I/O process's stdout.
fn close_the_loop(
    env: &TestEnv,
    scenario: &Path,
    dir: &Path,
    io: &mut Command,
    mode: &str,
) -> String {
    let logger = logger(env, scenario, dir, mode);
    let io_proc = ChildGuard::spawn("I/O process", io);
    let ctrl = controller(env, scenario, mode, dir);
    let c = ctrl.wait_output(RUN_TIMEOUT);
    check_success("controller", &c);
    let io_out = io_proc.wait_output(RUN_TIMEOUT);
    let io_stdout = check_success("I/O process", &io_out);
    check_success("logger", &logger.wait_output(RUN_TIMEOUT));
    io_stdout
}

fn hwio(env: &TestEnv, scenario: &Path, clock: &str) -> Command {
    hwio_waiting(env, scenario, clock, 2)
}

fn hwio_waiting(env: &TestEnv, scenario: &Path, clock: &str, subscribers: u32) -> Command {
    let mut cmd = Command::new(bin("hwio_template"));
    cmd.arg("--scenario")
        .arg(scenario)
        .arg("--prefix")
        .arg(&env.prefix)
        .arg("--clock")
        .arg(clock)
        .arg("--wait-subscribers")
        .arg(subscribers.to_string());
    cmd
}

fn python_plant(env: &TestEnv, scenario: &Path, clock: &str) -> Command {
    let mut cmd = Command::new(python());
    cmd.arg(repo_file("python/plant.py"))
        .arg("--scenario")
        .arg(scenario)
        .arg("--prefix")
        .arg(&env.prefix)
        .arg("--clock")
        .arg(clock)
        .arg("--wait-subscribers")
        .arg("2");
    cmd
}

#[test]
fn template_lockstep_closes_the_loop_with_controller_and_logger() {
    let env = TestEnv::new("hwlock");
    let scenario = env.path("scenario.toml");
    let ticks = one_second(&scenario);
    let dir = env.path("run");
    let out = close_the_loop(
        &env,
        &scenario,
        &dir,
        &mut hwio(&env, &scenario, "lockstep"),
        "lockstep",
    );
    assert!(out.contains("hwio: ready: prefix"), "{out}");
    assert!(out.contains("hwio: stopping: run ended"), "{out}");
    assert!(
        out.contains(&format!(
            "{ticks} states published, {ticks} commands applied"
        )),
        "{out}"
    );
    assert_every_tick_logged(&dir, ticks);
    assert_force_settles(&dir);
    assert_nothing_left(&env.prefix);
}

#[test]
fn template_device_clock_drives_a_triggered_controller() {
    let env = TestEnv::new("hwtrig");
    let scenario = env.path("scenario.toml");
    let ticks = one_second(&scenario);
    let dir = env.path("run");
    let out = close_the_loop(
        &env,
        &scenario,
        &dir,
        &mut hwio(&env, &scenario, "device"),
        "triggered",
    );
    assert!(out.contains("hwio: stopping: run ended"), "{out}");
    assert_every_tick_logged(&dir, ticks);
    let timing = json(&dir.join("timing.json"));
    assert_eq!(timing["mode"], "triggered", "{timing}");
    assert_eq!(timing["timing"]["ticks"].as_u64(), Some(ticks), "{timing}");
    assert!(
        timing["timing"]["skipped"].is_u64(),
        "missed device cycles are counted: {timing}"
    );
    assert_nothing_left(&env.prefix);
}

#[test]
fn template_stops_cleanly_on_sigterm() {
    let env = TestEnv::new("hwterm");
    let scenario = env.path("scenario.toml");
    scenario_with(&scenario, |s| {
        s.timing.duration_s = 30.0;
        s.runtime.max_consecutive_misses = 0;
        s.runtime.plant_lost_ticks = 200;
        s.runtime.stale_ticks = 3;
    });
    let dir = env.path("run");
    std::fs::create_dir_all(&dir).unwrap();
    let io = ChildGuard::spawn(
        "hwio_template",
        &mut hwio_waiting(&env, &scenario, "device", 1),
    );
    let ctrl = controller(&env, &scenario, "triggered", &dir);
    std::thread::sleep(Duration::from_millis(1500));
    io.signal(libc::SIGTERM);
    let out = io.wait_output(Duration::from_secs(20));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(143), "{stdout}");
    assert!(stdout.contains("hwio: stopping: signal 15"), "{stdout}");
    // The controller sees no more states: safe output, then "plant lost".
    let c = ctrl.wait_output(Duration::from_secs(60));
    let err = String::from_utf8_lossy(&c.stderr);
    assert_eq!(c.status.code(), Some(1), "{err}");
    assert!(err.contains("plant lost"), "{err}");
    assert_nothing_left(&env.prefix);
}

#[test]
fn python_plant_closes_the_loop_with_controller_and_logger() {
    if !python_ready() {
        return;
    }
    let env = TestEnv::new("pylock");
    let scenario = env.path("scenario.toml");
    let ticks = one_second(&scenario);
    let dir = env.path("run");
    let out = close_the_loop(
        &env,
        &scenario,
        &dir,
        &mut python_plant(&env, &scenario, "lockstep"),
        "lockstep",
    );
    assert!(out.contains("plant.py: ready: prefix"), "{out}");
    assert!(
        out.contains(&format!(
            "{ticks} states published, {ticks} commands applied"
        )),
        "{out}"
    );
    assert_every_tick_logged(&dir, ticks);
    assert_force_settles(&dir);
    assert_nothing_left(&env.prefix);
}

#[test]
fn python_plant_with_its_own_clock_drives_a_triggered_controller() {
    if !python_ready() {
        return;
    }
    let env = TestEnv::new("pytrig");
    let scenario = env.path("scenario.toml");
    let ticks = one_second(&scenario);
    let dir = env.path("run");
    let out = close_the_loop(
        &env,
        &scenario,
        &dir,
        &mut python_plant(&env, &scenario, "device"),
        "triggered",
    );
    assert!(out.contains("plant.py: stopping: run ended"), "{out}");
    assert_every_tick_logged(&dir, ticks);
    let timing = json(&dir.join("timing.json"));
    assert_eq!(timing["mode"], "triggered", "{timing}");
    assert_nothing_left(&env.prefix);
}

#[test]
fn python_mirror_matches_the_rust_messages() {
    use shared::msg::{JointCommand, PlantState, Telemetry};
    use std::mem::{align_of, offset_of, size_of};
    if !python_ready() {
        return;
    }
    let script = r#"
import ctypes, sys
sys.path.insert(0, sys.argv[1])
import fnnpid_contract as c
for t in (c.PlantState, c.JointCommand, c.Telemetry):
    fields = ",".join(f"{n}@{getattr(t, n).offset}" for n, _ in t._fields_)
    print(t.type_name(), ctypes.sizeof(t), ctypes.alignment(t), fields)
"#;
    let out = Command::new(python())
        .args(["-c", script])
        .arg(repo_file("python"))
        .output()
        .expect("run python");
    let stdout = check_success("python layout probe", &out);
    // SAFETY: `type_name` is unsafe only because an impl could lie; these are derived.
    let names = unsafe {
        use iceoryx2::prelude::ZeroCopySend;
        [
            <PlantState as ZeroCopySend>::type_name(),
            <JointCommand as ZeroCopySend>::type_name(),
            <Telemetry as ZeroCopySend>::type_name(),
        ]
    };
    let expected = [
        format!(
            "{} {} {} tick@{},stamp_ns@{},t@{},q@{},dq@{},ee@{},ee_vel@{},force@{},f_n@{},penetration@{},flags@{},reserved@{}",
            names[0], size_of::<PlantState>(), align_of::<PlantState>(),
            offset_of!(PlantState, tick), offset_of!(PlantState, stamp_ns), offset_of!(PlantState, t),
            offset_of!(PlantState, q), offset_of!(PlantState, dq), offset_of!(PlantState, ee),
            offset_of!(PlantState, ee_vel), offset_of!(PlantState, force), offset_of!(PlantState, f_n),
            offset_of!(PlantState, penetration), offset_of!(PlantState, flags), offset_of!(PlantState, reserved)
        ),
        format!(
            "{} {} {} tick@{},stamp_ns@{},tau@{},state_stamp_ns@{},flags@{},reserved@{}",
            names[1], size_of::<JointCommand>(), align_of::<JointCommand>(),
            offset_of!(JointCommand, tick), offset_of!(JointCommand, stamp_ns), offset_of!(JointCommand, tau),
            offset_of!(JointCommand, state_stamp_ns), offset_of!(JointCommand, flags), offset_of!(JointCommand, reserved)
        ),
        format!(
            "{} {} {} tick@{},state_tick@{},t@{},x_ref@{},x_cmd@{},f_ref@{},gains_position@{},gains_force@{},tau@{},lateness_ns@{},compute_ns@{},cycle_ns@{},state_age_ns@{},misses@{},stale@{},rejected@{},consecutive_misses@{},flags@{}",
            names[2], size_of::<Telemetry>(), align_of::<Telemetry>(),
            offset_of!(Telemetry, tick), offset_of!(Telemetry, state_tick), offset_of!(Telemetry, t),
            offset_of!(Telemetry, x_ref), offset_of!(Telemetry, x_cmd), offset_of!(Telemetry, f_ref),
            offset_of!(Telemetry, gains_position), offset_of!(Telemetry, gains_force), offset_of!(Telemetry, tau),
            offset_of!(Telemetry, lateness_ns), offset_of!(Telemetry, compute_ns), offset_of!(Telemetry, cycle_ns),
            offset_of!(Telemetry, state_age_ns), offset_of!(Telemetry, misses), offset_of!(Telemetry, stale),
            offset_of!(Telemetry, rejected), offset_of!(Telemetry, consecutive_misses), offset_of!(Telemetry, flags)
        ),
    ];
    let got: Vec<&str> = stdout.lines().collect();
    assert_eq!(
        got, expected,
        "python/fnnpid_contract.py has drifted from shared/src/msg.rs"
    );
}

#[test]
fn python_requirement_pins_the_iceoryx2_version_of_cargo_lock() {
    let lock = std::fs::read_to_string(repo_file("Cargo.lock")).expect("Cargo.lock");
    let mut rust = None;
    let mut lines = lock.lines();
    while let Some(l) = lines.next() {
        if l.trim() == "name = \"iceoryx2\"" {
            rust = lines
                .next()
                .and_then(|v| v.trim().strip_prefix("version = \""))
                .and_then(|v| v.strip_suffix('"'))
                .map(str::to_string);
            break;
        }
    }
    let rust = rust.expect("iceoryx2 in Cargo.lock");
    let req = std::fs::read_to_string(repo_file("python/requirements.txt")).expect("requirements");
    let pins: Vec<&str> = req
        .lines()
        .map(str::trim)
        .filter(|l| l.starts_with("iceoryx2"))
        .collect();
    assert_eq!(
        pins,
        [format!("iceoryx2=={rust}")],
        "python/requirements.txt must pin iceoryx2 to the crate's exact version"
    );
}

/// Records a lockstep run of `scenario` with `fnnpid run` into `dir`.
fn record_lockstep(env: &TestEnv, scenario: &Path, dir: &Path) {
    let out = run(
        "fnnpid run",
        Command::new(bin("fnnpid"))
            .args(["run", "--mode", "lockstep", "--scenario"])
            .arg(scenario)
            .arg("--out")
            .arg(dir)
            .arg("--prefix")
            .arg(&env.prefix),
        RUN_TIMEOUT,
    );
    check_success("fnnpid run --mode lockstep", &out);
}

fn replay(env: &TestEnv, run_dir: &Path, out: &Path, scenario: Option<&PathBuf>) -> Output {
    let mut cmd = Command::new(bin("replay"));
    cmd.arg("--run")
        .arg(run_dir)
        .arg("--out")
        .arg(out)
        .arg("--prefix")
        .arg(format!("{}r", env.prefix));
    if let Some(s) = scenario {
        cmd.arg("--scenario").arg(s);
    }
    run("replay", &mut cmd, RUN_TIMEOUT)
}

#[test]
fn replay_of_a_lockstep_run_reports_no_difference() {
    let env = TestEnv::new("replaysame");
    let scenario = env.path("scenario.toml");
    let ticks = one_second(&scenario);
    let rec = env.path("recorded");
    record_lockstep(&env, &scenario, &rec);
    let out_dir = env.path("replay");
    let out = replay(&env, &rec, &out_dir, None);
    let stdout = check_success("replay", &out);
    assert!(stdout.contains("no difference"), "{stdout}");
    let summary = json(&out_dir.join("replay.json"));
    assert_eq!(summary["ticks"].as_u64(), Some(ticks), "{summary}");
    assert_eq!(summary["compared"].as_u64(), Some(2 * ticks), "{summary}");
    assert_eq!(summary["differences"].as_u64(), Some(0), "{summary}");
    let (header, rows) = read_csv(&out_dir.join("replay.csv"));
    assert_eq!(
        header,
        ["tick", "joint", "recorded", "replayed", "difference"]
    );
    assert!(rows.is_empty());
    assert_nothing_left(&env.prefix);
    assert_nothing_left(&format!("{}r", env.prefix));
}

#[test]
fn replay_after_changing_a_gain_reports_the_differences() {
    let env = TestEnv::new("replaygain");
    let scenario = env.path("scenario.toml");
    let ticks = one_second(&scenario);
    let rec = env.path("recorded");
    record_lockstep(&env, &scenario, &rec);
    let edited = env.path("edited.toml");
    scenario_with(&edited, |s| {
        s.timing.duration_s = 1.0;
        s.controller.position.kp *= 1.5;
    });
    let out_dir = env.path("replay");
    let out = replay(&env, &rec, &out_dir, Some(&edited));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "differences exit 1: {stdout}");
    let summary = json(&out_dir.join("replay.json"));
    let n = summary["differences"].as_u64().expect("differences");
    assert!(n > 0 && n <= 2 * ticks, "{summary}");
    let (_, rows) = read_csv(&out_dir.join("replay.csv"));
    assert_eq!(rows.len() as u64, n, "one replay.csv line per difference");
    let first: u64 = rows[0][0].parse().unwrap();
    assert_eq!(summary["first_difference_tick"].as_u64(), Some(first));
    for r in &rows {
        let (a, b): (f64, f64) = (r[2].parse().unwrap(), r[3].parse().unwrap());
        assert_ne!(a.to_bits(), b.to_bits(), "{r:?}");
        assert!(r[1] == "1" || r[1] == "2", "{r:?}");
    }
    assert_nothing_left(&env.prefix);
    assert_nothing_left(&format!("{}r", env.prefix));
}

/// `fnnpid run --plant PROGRAM [--plant-arg A]… --mode MODE` into `dir`.
fn fnnpid_run_plant(
    env: &TestEnv,
    scenario: &Path,
    dir: &Path,
    mode: &str,
    plant: &Path,
    plant_args: &[&Path],
) -> Output {
    let mut cmd = Command::new(bin("fnnpid"));
    cmd.args(["run", "--verbose", "--mode", mode, "--scenario"])
        .arg(scenario)
        .arg("--out")
        .arg(dir)
        .arg("--prefix")
        .arg(&env.prefix)
        .arg("--plant")
        .arg(plant);
    for a in plant_args {
        cmd.arg("--plant-arg").arg(a);
    }
    run("fnnpid run --plant", &mut cmd, RUN_TIMEOUT)
}

#[test]
fn fnnpid_run_with_the_template_as_plant_in_triggered_mode_completes_with_a_report() {
    let env = TestEnv::new("runplanttrig");
    let scenario = env.path("scenario.toml");
    let ticks = one_second(&scenario);
    let dir = env.path("run");
    let out = fnnpid_run_plant(
        &env,
        &scenario,
        &dir,
        "triggered",
        &bin("hwio_template"),
        &[],
    );
    let stdout = check_success("fnnpid run --plant hwio_template --mode triggered", &out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stdout.contains("report "), "{stdout}");
    assert!(
        stderr.contains("--mode triggered") && stderr.contains("hwio: ready: prefix"),
        "the template got the run's mode: {stderr}"
    );
    assert!(stderr.contains("hwio: stopping: run ended"), "{stderr}");
    assert!(dir.join("report/report.md").is_file(), "report rendered");
    assert_every_tick_logged(&dir, ticks);
    let summary = json(&dir.join("summary.json"));
    assert_eq!(summary["mode"], "triggered", "{summary}");
    assert_eq!(summary["ticks"].as_u64(), Some(ticks), "{summary}");
    assert!(
        summary["metrics"]["force_settling_s"].is_number(),
        "{summary}"
    );
    // Every tick is there; on a loaded machine a device cycle may be skipped,
    // and the rows that used its state say so.
    if let Some(why) = summary["metrics"].get("incomplete") {
        let why = why.as_str().unwrap_or_default();
        assert!(
            !why.contains("not recorded") && why.contains("without their state"),
            "{summary}"
        );
    }
    assert_eq!(summary["log"]["end"], "last-tick", "{summary}");
    let timing = json(&dir.join("timing.json"));
    assert_eq!(timing["mode"], "triggered", "{timing}");
    assert_nothing_left(&env.prefix);
}

#[test]
fn fnnpid_run_with_the_template_as_plant_in_lockstep_logs_every_tick() {
    let env = TestEnv::new("runplantlock");
    let scenario = env.path("scenario.toml");
    let ticks = one_second(&scenario);
    let dir = env.path("run");
    let out = fnnpid_run_plant(
        &env,
        &scenario,
        &dir,
        "lockstep",
        &bin("hwio_template"),
        &[],
    );
    check_success("fnnpid run --plant hwio_template --mode lockstep", &out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!(
            "{ticks} states published, {ticks} commands applied"
        )),
        "{stderr}"
    );
    assert_every_tick_logged(&dir, ticks);
    assert_force_settles(&dir);
    assert_eq!(json(&dir.join("summary.json"))["mode"], "lockstep");
    assert_nothing_left(&env.prefix);
}

#[test]
fn fnnpid_run_with_the_python_plant_through_plant_arg() {
    if !python_ready() {
        return;
    }
    let env = TestEnv::new("runplantpy");
    let scenario = env.path("scenario.toml");
    let ticks = one_second(&scenario);
    let dir = env.path("run");
    let python = which(&python());
    let script = repo_file("python/plant.py");
    let out = fnnpid_run_plant(&env, &scenario, &dir, "lockstep", &python, &[&script]);
    check_success(
        "fnnpid run --plant python3 --plant-arg python/plant.py",
        &out,
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("plant.py: ready: prefix"), "{stderr}");
    assert_every_tick_logged(&dir, ticks);
    assert_force_settles(&dir);
    assert_nothing_left(&env.prefix);
}

/// The absolute path of `prog` (a path, or a name on PATH).
fn which(prog: &str) -> PathBuf {
    if prog.contains('/') {
        return PathBuf::from(prog);
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .map(|d| d.join(prog))
        .find(|p| p.is_file())
        .unwrap_or_else(|| panic!("`{prog}` not on PATH"))
}

#[test]
fn fnnpid_run_with_a_plant_that_dies_early_keeps_partial_metrics_and_the_safe_stop() {
    use std::os::unix::fs::PermissionsExt;
    let env = TestEnv::new("runplantdies");
    let scenario = env.path("scenario.toml");
    let ticks = scenario_with(&scenario, |s| {
        s.timing.duration_s = 30.0;
        s.runtime.max_consecutive_misses = 0;
    });
    // A device that fails after 1.5 s (killed by `timeout`, exit 124).
    let plant = env.path("dying-plant.sh");
    std::fs::write(
        &plant,
        format!(
            "#!/bin/sh\nexec timeout -s TERM 1.5 {} \"$@\"\n",
            bin("hwio_template").display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&plant, std::fs::Permissions::from_mode(0o755)).unwrap();
    let dir = env.path("run");
    let out = fnnpid_run_plant(&env, &scenario, &dir, "triggered", &plant, &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(1),
        "a failing plant fails the run:\n{stderr}"
    );
    assert!(stderr.contains("plant failed (exit code 124)"), "{stderr}");
    // The controller, told to stop, commanded the safe stop; the logger ended
    // on it by itself and accounted for every tick.
    let log = json(&dir.join("log.json"));
    assert_eq!(log["end"], "safe-stop", "{log}");
    let (logged, lost) = (
        log["ticks_logged"].as_u64().unwrap(),
        log["ticks_lost"].as_u64().unwrap(),
    );
    assert_eq!(logged + lost, ticks, "{log}");
    assert!(logged > 100 && lost > ticks / 2, "{log}");
    assert_eq!(
        log["lost_after_stop"].as_u64(),
        Some(ticks - logged),
        "{log}"
    );
    // summary.json: the metrics of the ticks run, and why they are partial.
    let summary = json(&dir.join("summary.json"));
    let m = &summary["metrics"];
    assert!(m["force_iae"].is_number(), "{summary}");
    let why = m["incomplete"].as_str().unwrap_or_default();
    assert!(
        why.contains(&format!("of {ticks} ticks")) && why.contains("not recorded"),
        "{summary}"
    );
    assert_nothing_left(&env.prefix);
}

#[test]
fn fnnpid_run_refuses_a_bad_plant_before_anything_starts() {
    let env = TestEnv::new("runplantbad");
    let scenario = env.path("scenario.toml");
    one_second(&scenario);
    let dir = env.path("run");
    for plant in [
        env.path("no-such-device"),
        scenario.clone(),             // not executable
        env.dir.path().to_path_buf(), // a directory
    ] {
        let out = fnnpid_run_plant(&env, &scenario, &dir, "triggered", &plant, &[]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{}: exit 2:\n{err}",
            plant.display()
        );
        assert!(
            err.contains("--plant") && err.contains(&plant.display().to_string()),
            "the error names the program:\n{err}"
        );
        assert!(!dir.exists(), "nothing written for a bad --plant");
        assert_nothing_left(&env.prefix);
    }
}

#[test]
fn python_mirror_matches_the_rust_constants() {
    if !python_ready() {
        return;
    }
    let script = r#"
import sys
sys.path.insert(0, sys.argv[1])
import fnnpid_contract as c
print(c.CONTRACT_VERSION, c.LOOP_BUFFER, c.DEFAULT_LOGGER_BUFFER,
      c.DEFAULT_REALTIME_LOGGER_BUFFER, c.FUTURE_TOLERANCE_NS,
      c.logger_buffer_for({}, True), c.logger_buffer_for({}, False),
      c.logger_buffer_for({"realtime_logger_buffer": 64}, False),
      c.connection_lead_ns({}, 1_000_000), c.connection_lead_ns({}, 100_000),
      c.connection_lead_ns({"connection_lead_ns": 0}, 1_000_000))
"#;
    let out = Command::new(python())
        .args(["-c", script])
        .arg(repo_file("python"))
        .output()
        .expect("run python");
    let stdout = check_success("python constants probe", &out);
    let rt = shared::scenario::RuntimeSpec::default();
    let lead = |period_s: f64| {
        rt.connection_lead_ns(&shared::scenario::Timing {
            period_s,
            substeps: 10,
            duration_s: 1.0,
        })
    };
    let expected = format!(
        "{} {} {} {} {} {} {} 64 {} {} 0",
        shared::msg::CONTRACT_VERSION,
        shared::services::LOOP_BUFFER,
        rt.logger_buffer,
        rt.realtime_logger_buffer,
        shared::msg::FUTURE_TOLERANCE_NS,
        rt.logger_buffer_for(true),
        rt.logger_buffer_for(false),
        lead(1e-3),
        lead(1e-4),
    );
    assert_eq!(
        stdout.trim(),
        expected,
        "python/fnnpid_contract.py's constants have drifted from shared/"
    );
}
