//! A causal device: `python/plant.py --causal` samples, publishes its state,
//! then applies over the next period the command it read at that tick (the
//! answer to its previous state), so the loop delay is 2 periods; with
//! `--stall-at 1.5 --stall-ms 30` its loop blocks once for 30 ms.
//! `fnnpid run --mode triggered --plant` runs it on the paper scenario cut to
//! 3 s, 20 times, half of them with the stall. Every run either holds the
//! force within 0.5 N of its set-point from 2.5 s to the end, or the safety
//! envelope stopped it (`ENVELOPE_EXIT_CODE`, the limit named in
//! `summary.json`'s outcome): none completes with the force lost. Every state
//! reports a command at least 2 periods old, and the controller measured a
//! loop delay of 2 (median of `summary.json`'s `delay`, most of the
//! `delay_measured` column). Each run has its own prefix and leaves nothing
//! behind.
//!
//! The same 20 runs with `[controller.delay] schedule = false` are the
//! second test, with the same rule: there the loop loses control (a
//! torque-saturated chatter, the force swinging between 0 and 3 times its
//! set-point) and the envelope must stop every run that does (figures for
//! docs/HARDWARE.md, "A causal device"); both print one line per run. This is a test binary of its own
//! (tests/Cargo.toml), so its runs of a real-time Python device do not share
//! the machine with the other hardware tests; its two tests take turns.

use std::path::Path;
use std::process::{Command, Output};
use std::sync::Mutex;
use std::time::Duration;

use runfolder::{read_summary, read_ticks, SUMMARY_FILE, TICKS_FILE};
use shared::safety::envelope::{is_envelope_outcome, ENVELOPE_EXIT_CODE};
use test_support::{
    assert_nothing_left, bin, python, python_ready, repo_file, run, shown, which, TestEnv,
};

/// Runs of each test; every other one stalls.
const RUNS: usize = 20;
/// The scenario's length (s).
const DURATION_S: f64 = 3.0;
/// From when the force must hold (s).
const HOLD_FROM_S: f64 = 2.5;
/// How close it must hold (N).
const HOLD_N: f64 = 0.5;
/// The stall: when (s) and how long (ms).
const STALL_AT_S: f64 = 1.5;
const STALL_MS: u32 = 30;
const RUN_TIMEOUT: Duration = Duration::from_secs(120);

/// One run at a time, whichever test asks.
static MACHINE: Mutex<()> = Mutex::new(());

/// What one run gave.
struct Figures {
    stall: bool,
    code: Option<i32>,
    outcome: String,
    /// Largest |f_ref − f_n| from [`HOLD_FROM_S`] on (N), and over how many rows.
    hold_err: f64,
    hold_rows: usize,
    /// The last row's t (s).
    last_t: f64,
    /// `summary.json` `delay`: median, smallest, largest, measurements,
    /// those of 2 periods.
    p50: Option<u64>,
    min: Option<u64>,
    max: Option<u64>,
    measurements: u64,
    of_two: u64,
    /// Rows whose `delay_measured` is 2, of the rows with one.
    measured_two: usize,
    measured_rows: usize,
    /// Smallest `applied_age` reported, and by how many rows.
    youngest: Option<u32>,
    reported: usize,
}

impl Figures {
    fn line(&self, i: usize) -> String {
        let code = self.code.map_or("signal".to_string(), |c| c.to_string());
        let hold = if self.hold_rows == 0 {
            format!("no rows from {HOLD_FROM_S} s (last t {:.3} s)", self.last_t)
        } else {
            format!("{:.3} N", self.hold_err)
        };
        let n = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
        format!(
            "causal run {i:2}: {:8} exit {code}, max |force error| from {HOLD_FROM_S} s: {hold}; \
             delay p50 {} min {} max {} ({} of {} measurements 2); {}",
            if self.stall { "stall" } else { "no stall" },
            n(self.p50),
            n(self.min),
            n(self.max),
            self.of_two,
            self.measurements,
            self.outcome
        )
    }
}

/// `fnnpid run --mode triggered --plant python3 --plant-arg python/plant.py
/// --plant-arg --causal [stall]` on the paper scenario cut to
/// [`DURATION_S`], its own prefix and folder; its figures, after checking
/// that nothing of it is left.
fn causal_run(i: usize, stall: bool, schedule: bool) -> (Figures, Output) {
    let (env, scenario, _) = TestEnv::with_scenario(&format!("causal{i}"), |s| {
        s.timing.duration_s = DURATION_S;
        // A shared machine: the controller's own misses never stop the run.
        s.runtime.max_consecutive_misses = Some(0);
        s.controller.delay.schedule = schedule;
    });
    let dir = env.path("run");
    let mut cmd = Command::new(bin("fnnpid"));
    cmd.args(["run", "--verbose", "--mode", "triggered", "--scenario"])
        .arg(&scenario)
        .arg("--out")
        .arg(&dir)
        .arg("--prefix")
        .arg(&env.prefix)
        .arg("--plant")
        .arg(which(&python()))
        .arg("--plant-arg")
        .arg(repo_file("python/plant.py"))
        .args(["--plant-arg", "--causal"]);
    if stall {
        let (at, ms) = (STALL_AT_S.to_string(), STALL_MS.to_string());
        for a in ["--stall-at", &at, "--stall-ms", &ms] {
            cmd.arg("--plant-arg").arg(a);
        }
    }
    let out = run(
        "fnnpid run --plant plant.py --causal",
        &mut cmd,
        RUN_TIMEOUT,
    );
    let figures = figures(&dir, stall, &out);
    assert_nothing_left(&env.prefix);
    (figures, out)
}

fn figures(dir: &Path, stall: bool, out: &Output) -> Figures {
    let summary = read_summary(&dir.join(SUMMARY_FILE))
        .unwrap_or_else(|e| panic!("{e}; the run:\n{}", shown(out)));
    let rows = read_ticks(&dir.join(TICKS_FILE))
        .unwrap_or_else(|e| panic!("{e}; the run:\n{}", shown(out)));
    let window: Vec<f64> = rows
        .iter()
        .filter(|r| r.t >= HOLD_FROM_S - 1e-9 && r.f_n.is_finite())
        .map(|r| (r.f_ref - r.f_n).abs())
        .collect();
    let measured: Vec<f64> = rows
        .iter()
        .map(|r| r.delay_measured)
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    let ages: Vec<u32> = rows.iter().filter_map(|r| r.applied()).collect();
    let d = summary.delay.clone();
    let at =
        |f: fn(&shared::delay::DelaySummary) -> Option<u32>| d.as_ref().and_then(f).map(u64::from);
    Figures {
        stall,
        code: out.status.code(),
        outcome: summary.outcome.clone().unwrap_or_default(),
        hold_err: window.iter().copied().fold(0.0, f64::max),
        hold_rows: window.len(),
        last_t: rows.last().map_or(f64::NAN, |r| r.t),
        p50: at(|d| d.p50),
        min: at(|d| d.min),
        max: at(|d| d.max),
        measurements: d.as_ref().map_or(0, |d| d.measurements),
        of_two: d
            .as_ref()
            .and_then(|d| d.counts.get(&2).copied())
            .unwrap_or(0),
        measured_two: measured.iter().filter(|&&d| d == 2.0).count(),
        measured_rows: measured.len(),
        youngest: ages.iter().copied().min(),
        reported: ages.len(),
    }
}

/// The rule of every run: it held the force, or the envelope stopped it.
fn check(i: usize, f: &Figures, out: &Output) {
    let run = || format!("run {i}: {}\n{}", f.line(i), shown(out));
    match f.code {
        Some(0) => {
            assert_eq!(f.outcome, "completed", "{}", run());
            assert!(
                f.hold_rows > 0 && f.last_t >= DURATION_S - 0.01,
                "a completed run has its rows to the end: {}",
                run()
            );
            assert!(
                f.hold_err < HOLD_N,
                "completed with the force lost (max |error| {:.3} N from {HOLD_FROM_S} s): {}",
                f.hold_err,
                run()
            );
        }
        Some(c) if c == i32::from(ENVELOPE_EXIT_CODE) => {
            assert!(
                is_envelope_outcome(&f.outcome) && f.outcome.contains(" beyond safety."),
                "exit {c} names the limit in summary.json: {}",
                run()
            );
        }
        _ => panic!("neither completed nor stopped by the envelope: {}", run()),
    }
}

/// The loop delay of a causal device, as the states report it and the
/// controller measured it: never younger than 2, mostly exactly 2.
fn check_delay(i: usize, f: &Figures, out: &Output) {
    let run = || format!("run {i}: {}\n{}", f.line(i), shown(out));
    assert!(
        f.reported > 0,
        "the states report the applied command: {}",
        run()
    );
    assert_eq!(
        f.youngest,
        Some(2),
        "no state reports a command younger than 2: {}",
        run()
    );
    assert_eq!(f.p50, Some(2), "summary.json delay: {}", run());
    assert_eq!(f.min, Some(2), "summary.json delay: {}", run());
    assert!(
        f.of_two * 10 >= f.measurements * 9,
        "nine in ten measurements are 2: {}",
        run()
    );
    assert!(
        f.measured_two * 10 >= f.measured_rows * 9 && f.measured_rows > 0,
        "ticks.csv delay_measured is 2 on nine rows in ten ({} of {}): {}",
        f.measured_two,
        f.measured_rows,
        run()
    );
}

/// The 20 runs, each line printed as it comes; checked by the caller, once
/// all have run (so a failure still leaves every figure printed).
fn causal_runs(schedule: bool) -> Vec<(Figures, Output)> {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    (0..RUNS)
        .map(|i| {
            let (f, out) = causal_run(i, i % 2 == 1, schedule);
            eprintln!("{}", f.line(i));
            (f, out)
        })
        .collect()
}

/// The plant ran causal, and stalled exactly when asked and reached.
fn check_plant(i: usize, f: &Figures, out: &Output) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("plant.py: ready: prefix"), "{}", shown(out));
    let stalled = stderr.contains("plant.py: stalled ");
    assert!(
        !stalled || f.stall,
        "run {i}: a stall not asked for: {}",
        shown(out)
    );
    // A run the envelope stopped before the stall never got to it.
    if f.stall && f.last_t > STALL_AT_S + 0.01 {
        assert!(stalled, "run {i}: no stall: {}", shown(out));
    }
}

#[test]
fn a_causal_device_with_and_without_a_stall_holds_the_force_or_is_stopped_by_the_envelope() {
    if !python_ready() {
        return;
    }
    for (i, (f, out)) in causal_runs(true).iter().enumerate() {
        check_plant(i, f, out);
        check(i, f, out);
        check_delay(i, f, out);
    }
}

#[test]
fn a_causal_device_without_the_delay_schedule_never_completes_with_the_force_lost() {
    if !python_ready() {
        return;
    }
    for (i, (f, out)) in causal_runs(false).iter().enumerate() {
        check_plant(i, f, out);
        check(i, f, out);
        check_delay(i, f, out);
    }
}
