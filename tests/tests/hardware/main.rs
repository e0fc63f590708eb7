//! External I/O processes against the real `controller` and `logger`: the Rust
//! hardware template (`hwio_template`, loopback device), the Python plant
//! (`python/plant.py`, PyPI `iceoryx2`), triggered mode (the device owns the
//! clock), `fnnpid run --plant` with the template and the Python plant in the
//! simulator's place (a bad `--plant` starts nothing; a plant that dies early
//! leaves partial metrics and the logger's safe-stop end), and replay of
//! recorded run folders into the controller. One file per subject. The
//! causal Python device (`causal.rs`) is a test binary of its own,
//! `causal_device`, so its 20 real-time runs share the machine with nothing.
//!
//! Every test has its own prefix and directory (`test_support::TestEnv`), guards its
//! children (killed and reaped on failure) and ends with
//! `assert_nothing_left(prefix)`. The Python tests need `iceoryx2` importable by
//! `python3` (or `$FNNPID_PYTHON`); `.ci/run` installs it with
//! `pip install -r python/requirements.txt`. Where it is missing they fail
//! under CI (`CI=true`, which `.ci/run` sets) and elsewhere print
//! "skipped: why" and return (`test_support::missing_prerequisite`).

mod python;
mod replay;
mod run_plant;
mod template;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// A finished child exited well; its stdout (`test_support::succeeded`).
use test_support::succeeded as check_success;
use test_support::{
    assert_nothing_left, bin, json, process, read_csv, repo_file, start_logger, ChildGuard, TestEnv,
};
pub(crate) use test_support::{python, python_ready};

const RUN_TIMEOUT: Duration = Duration::from_secs(120);

/// A test's [`TestEnv`] (`name`) and its scenario: the paper's cut to 1 s
/// (1000 ticks), in which the force settles near 10 N in about 0.3 s.
/// Realtime-type runs never safe-stop on misses here (the test machine is
/// shared): `max_consecutive_misses = 0`. Returns the env, the scenario's
/// path and its ticks.
fn one_second(name: &str) -> (TestEnv, PathBuf, u64) {
    TestEnv::with_scenario(name, |s| {
        s.timing.duration_s = 1.0;
        s.runtime.max_consecutive_misses = Some(0);
        s.runtime.plant_lost_ticks = 100_000;
    })
}

fn controller(env: &TestEnv, scenario: &Path, mode: &str, dir: &Path) -> ChildGuard {
    ChildGuard::spawn(
        "controller",
        process("controller", scenario, &env.prefix, mode)
            .arg("--out")
            .arg(dir),
    )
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

/// How a test starts an I/O process (`hwio`, `python_plant`) on a clock.
type Io = fn(&TestEnv, &Path, &str) -> Command;

/// On [`one_second`]`(name)`: starts the logger, the I/O process `io` on
/// `clock` and the controller in `mode`, waits for all three, and checks that
/// every tick was logged. Returns the env, the ticks, the run folder and the
/// I/O process's stdout.
fn close_the_loop(name: &str, io: Io, clock: &str, mode: &str) -> (TestEnv, u64, PathBuf, String) {
    let (env, scenario, ticks) = one_second(name);
    let dir = env.path("run");
    let logger = start_logger(&env.prefix, &scenario, &dir, mode);
    let io_proc = ChildGuard::spawn("I/O process", &mut io(&env, &scenario, clock));
    let ctrl = controller(&env, &scenario, mode, &dir);
    let c = ctrl.wait_output(RUN_TIMEOUT);
    check_success("controller", &c);
    let io_out = io_proc.wait_output(RUN_TIMEOUT);
    let io_stdout = check_success("I/O process", &io_out);
    check_success("logger", &logger.wait_output(RUN_TIMEOUT));
    assert_every_tick_logged(&dir, ticks);
    (env, ticks, dir, io_stdout)
}

/// The loop delay the controller measured on the I/O process, as
/// `timing.json` holds it (docs/CONTRACT.md, "The loop delay"): every state
/// but the first reported the command it was produced with.
fn assert_delay_measured(dir: &Path, ticks: u64) -> serde_json::Value {
    let delay = json(&dir.join("timing.json"))["delay"].clone();
    let n = delay["measurements"].as_u64().expect("delay.measurements");
    assert!(n > ticks / 2 && n < ticks, "{delay}");
    assert!(delay["min"].as_u64() >= Some(1), "{delay}");
    delay
}

/// The I/O process `io` in lockstep closes the loop with the controller and
/// the logger: every tick published, applied and logged, the force settles,
/// each state reports the command answering the one before it (loop delay
/// 1), nothing left. Returns the I/O process's stdout.
fn lockstep_loop_closes(name: &str, io: Io) -> String {
    let (env, ticks, dir, out) = close_the_loop(name, io, "lockstep", "lockstep");
    let counts = format!("{ticks} states published, {ticks} commands applied");
    assert!(out.contains(&counts), "{out}");
    assert_force_settles(&dir);
    let (h, rows) = read_csv(&dir.join("ticks.csv"));
    let c = h
        .iter()
        .position(|c| c == "applied_age")
        .expect("applied_age");
    for (k, r) in rows.iter().enumerate() {
        let want = if k == 0 { "-1.0" } else { "1.0" };
        assert_eq!(r[c], want, "ticks.csv applied_age of tick {k}");
    }
    let delay = assert_delay_measured(&dir, ticks);
    assert_eq!(delay["measurements"].as_u64(), Some(ticks - 1), "{delay}");
    assert_eq!(delay["max"].as_u64(), Some(1), "{delay}");
    assert_nothing_left(&env.prefix);
    out
}

/// The I/O process `io` on its own clock (`device`) drives a triggered
/// controller: every tick logged, `timing.json` says `triggered`, nothing
/// left. Returns its stdout, `timing.json` and the number of ticks.
fn device_clock_drives_a_triggered_controller(
    name: &str,
    io: Io,
) -> (String, serde_json::Value, u64) {
    let (env, ticks, dir, out) = close_the_loop(name, io, "device", "triggered");
    let timing = json(&dir.join("timing.json"));
    assert_eq!(timing["mode"], "triggered", "{timing}");
    assert_delay_measured(&dir, ticks);
    assert_nothing_left(&env.prefix);
    (out, timing, ticks)
}

fn hwio(env: &TestEnv, scenario: &Path, clock: &str) -> Command {
    hwio_waiting(env, scenario, clock, 2)
}

fn hwio_waiting(env: &TestEnv, scenario: &Path, clock: &str, subscribers: u32) -> Command {
    io_process(
        Command::new(bin("hwio_template")),
        env,
        scenario,
        clock,
        subscribers,
    )
}

fn python_plant(env: &TestEnv, scenario: &Path, clock: &str) -> Command {
    let mut cmd = Command::new(python());
    cmd.arg(repo_file("python/plant.py"));
    io_process(cmd, env, scenario, clock, 2)
}

/// `cmd` (an I/O process) with the arguments both take: the scenario, the
/// prefix, the clock, and how many subscribers of its state it waits for.
fn io_process(
    mut cmd: Command,
    env: &TestEnv,
    scenario: &Path,
    clock: &str,
    subscribers: u32,
) -> Command {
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
