//! The safety envelope (`[safety]`, `shared::safety::Envelope`) in the
//! in-process simulation: every shipped scenario passes it with every law,
//! with margin, under the defaults; a run that loses control is stopped,
//! with the limit named, within 50 ms of its force error passing the limit;
//! the fault simulation stops it at the same tick with the same words.
//!
//! `cargo test --release -p tools --test safety_envelope -- --nocapture`
//! prints the table of worst values of docs/SAFETY.md ("The safety
//! envelope").
// A test file: it prints the table the defaults were chosen from.
#![allow(clippy::print_stderr)]

use std::path::{Path, PathBuf};

use runfolder::record::TickRecord;
use shared::safety::envelope::tracking_error;
use shared::safety::{Envelope, Limit};
use shared::scenario::{ControllerKind, SafetySpec};
use shared::Scenario;
use tools::sim::faults::StopCause;
use tools::sim::{self, FaultSchedule};

const LAWS: [ControllerKind; 3] = [
    ControllerKind::Pid,
    ControllerKind::FuzzyPid,
    ControllerKind::FnnPid,
];

/// Each default limit is at least this many times the worst value any
/// shipped scenario holds for the hold with any law (the longest saturated
/// run for `saturation_max_s`).
const MARGIN: f64 = 1.5;

/// The force error's RMS over the runs `fnnpid results` passes is held to a
/// smaller margin: its worst (7.91 N over 1 s, an impact on a stiff
/// surface) and the slowest loss of control it must stop (the fixed PID
/// bouncing on the stiff surface with 3 periods of delay, the torque never
/// saturated: 11.8 N) are 1.49× apart, and the default (11 N) sits
/// between, 1.39× above the first.
const RMS_MARGIN: f64 = 1.35;

/// The RMS's growth is a factor per quarter window whose calm value is
/// about 1 (a decaying RMS: below 1): its worst judged over the shipped
/// runs and the sweeps is held this far below the default (1.25).
const GROWTH_MARGIN: f64 = 1.1;

/// The margin of limit `l` (above).
fn margin_of(l: Limit, sweeps: bool) -> f64 {
    match l {
        Limit::ForceErrorGrowth => GROWTH_MARGIN,
        Limit::ForceErrorRms if sweeps => RMS_MARGIN,
        _ => MARGIN,
    }
}

/// The shipped runs that lose control: the fixed PID on the stiff, noisy
/// surface diverges into a chatter, the tip bouncing off the surface (force
/// held for the hold: 0.10 N; the torque saturated 78 % of the time over
/// 0.2 s, in bursts of at most 9 ms: shorter than `saturation_max_s`). The
/// saturation duty stops them; every other run passes with margin.
const LOST: [(&str, &str); 1] = [("stiff-noisy", "pid")];

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

/// Every `scenarios/*.toml`, by file name.
fn shipped() -> Vec<(String, Scenario)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(scenarios_dir())
        .expect("scenarios/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 8, "scenarios/ lost files: {files:?}");
    files
        .into_iter()
        .map(|p| {
            let name = p.file_stem().unwrap_or_default().to_string_lossy().into();
            (name, Scenario::load(&p).unwrap_or_else(|e| panic!("{e}")))
        })
        .collect()
}

fn with_law(s: &Scenario, kind: ControllerKind) -> Scenario {
    let mut spec = s.spec().clone();
    spec.controller.kind = kind;
    Scenario::from_spec(spec, &s.name).unwrap_or_else(|e| panic!("{e}"))
}

/// The paper's scenario, cut to `secs`, with a command delay of `delay`
/// periods that the laws do not schedule for (`[controller.delay] schedule
/// = false`): from 2 periods on it loses control (3: a torque-saturated
/// chatter, the tip bouncing; 6: the force at the sensor's range, the tip
/// metres off its path).
fn losing(delay: u32, secs: f64) -> Scenario {
    let text = std::fs::read_to_string(scenarios_dir().join("paper.toml")).expect("paper.toml");
    let text = format!(
        "{}\n[device]\ncommand_delay_periods = {delay}\n\n[controller.delay]\nschedule = false\n",
        text.replace("duration_s = 10.0", &format!("duration_s = {secs:?}"))
    );
    let s = Scenario::parse(&text, "losing").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.timing.duration_s, secs);
    s
}

fn with_safety(s: &Scenario, safety: SafetySpec) -> Scenario {
    let mut spec = s.spec().clone();
    spec.safety = safety;
    Scenario::from_spec(spec, &s.name).unwrap_or_else(|e| panic!("{e}"))
}

/// The paper's scenario with its delay schedule on, `delay` periods of
/// command delay, cut to `secs` at a period of `period_s`.
fn delayed(delay: u32, secs: f64, period_s: f64) -> Scenario {
    let text = std::fs::read_to_string(scenarios_dir().join("paper.toml")).expect("paper.toml");
    let text = format!(
        "{}\n[device]\ncommand_delay_periods = {delay}\n",
        text.replace("duration_s = 10.0", &format!("duration_s = {secs:?}"))
            .replace("period_s = 0.001", &format!("period_s = {period_s:?}"))
    );
    let s = Scenario::parse(&text, "delayed").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((s.timing.duration_s, s.timing.period_s), (secs, period_s));
    s
}

/// How the fuzzy PID's simulated run of `s` under `spec` ends.
fn fuzzy_end(s: &Scenario, spec: SafetySpec) -> sim::EnvelopeEnd {
    let (_, end) = sim::run_collect_checked(&with_safety(s, spec), ControllerKind::FuzzyPid)
        .unwrap_or_else(|e| panic!("{e}"));
    end
}

/// The largest value `f` of the records keeps for `n` ticks in a row (the
/// largest minimum over every window of `n` records): what a limit with a
/// hold of `n` ticks is compared with.
fn held(recs: &[TickRecord], n: u64, f: impl Fn(&TickRecord) -> f64) -> f64 {
    let xs: Vec<f64> = recs.iter().map(f).collect();
    held_of(&xs, n)
}

/// The largest value of `xs` kept for `n` values in a row.
fn held_of(xs: &[f64], n: u64) -> f64 {
    xs.windows(usize::try_from(n).unwrap_or(1).max(1))
        .map(|w| w.iter().copied().fold(f64::INFINITY, f64::min))
        .fold(0.0, f64::max)
}

/// The force error's RMS per tick as the envelope averages it (armed once
/// the force is within 5 % of its set-point; every tick steps the law in
/// the simulation): what `force_error_rms_sustained_n` is compared with.
fn rms_series(recs: &[TickRecord], s: &Scenario) -> Vec<f64> {
    let decay = (-s.timing.period_s / s.safety.force_error_rms_window_s).exp();
    let (mut armed, mut ms) = (false, 0.0);
    recs.iter()
        .map(|r| {
            let e = r.f_ref - r.f_n;
            armed |= e <= 0.05 * r.f_ref.abs();
            if armed {
                ms = e * e + (ms - e * e) * decay;
            }
            ms.sqrt()
        })
        .collect()
}

/// Each of `worst` raised to the matching one of `values`.
fn raise(worst: &mut [f64], values: &[f64]) {
    for (w, v) in worst.iter_mut().zip(values) {
        *w = w.max(*v);
    }
}

/// One run's worst values, or the worst of several: peaks, then the values
/// held for the hold.
struct Worst {
    peak: [f64; 9],
    held: [f64; 4],
}

impl Worst {
    /// Before any run: every value 0.
    const NONE: Worst = Worst {
        peak: [0.0; 9],
        held: [0.0; 4],
    };

    /// Each value raised to the matching one of `other`.
    fn raise(&mut self, other: &Worst) {
        raise(&mut self.peak, &other.peak);
        raise(&mut self.held, &other.held);
    }

    /// The eight worst figures docs/SAFETY.md's "The defaults" quotes, in its units (mm, ms):
    /// peak (held for the hold) of force error, force, tracking error and
    /// joint speed, then the longest saturation, the force error RMS, the
    /// saturation duty and the RMS's growth.
    fn cells(&self) -> [String; 9] {
        let both = |i: usize, scale: f64| {
            format!("{:.2} ({:.2})", self.peak[i] * scale, self.held[i] * scale)
        };
        [
            both(0, 1.0),
            both(1, 1.0),
            both(2, 1e3),
            both(3, 1.0),
            format!("{:.0}", self.peak[4] * 1e3),
            format!("{:.2}", self.peak[5]),
            format!("{:.3}", self.peak[6]),
            format!("{:.2}", self.peak[7]),
            format!("{:.2}", self.peak[8]),
        ]
    }

    /// What each limit of [`Limit::ALL`] is compared with: the value held
    /// for the hold for the four with a hold, the peak for the others.
    fn against(&self) -> [f64; 9] {
        let (h, p) = (self.held, self.peak);
        [h[0], h[1], h[2], h[3], p[4], p[5], p[6], p[7], p[8]]
    }
}

fn worst_of(s: &Scenario) -> (Worst, Option<shared::safety::Violation>) {
    let (recs, end) =
        sim::run_collect_checked(s, s.controller.kind).unwrap_or_else(|e| panic!("{e}"));
    let p = end.peaks;
    let n = Envelope::for_scenario(s).hold_ticks();
    let rms_hold = ((s.safety.force_error_rms_hold_s / s.timing.period_s).round() as u64).max(1);
    let speed = |r: &TickRecord| r.dq[0].abs().max(r.dq[1].abs());
    let w = Worst {
        peak: [
            p.force_error_n,
            p.force_n,
            p.tracking_error_m,
            p.joint_speed_rad_s,
            p.saturation_s,
            p.force_error_rms_n,
            p.saturation_duty,
            p.force_error_growth,
            held_of(&rms_series(&recs, s), rms_hold),
        ],
        held: [
            held(&recs, n, |r| (r.f_ref - r.f_n).abs()),
            held(&recs, n, |r| r.f_n),
            held(&recs, n, |r| tracking_error(r.x, r.x_cmd)),
            held(&recs, n, speed),
        ],
    };
    (w, end.stop)
}

#[test]
fn every_shipped_scenario_and_law_passes_the_default_envelope_with_margin() {
    let spec = SafetySpec::default();
    let mut cases: Vec<(String, String, Scenario)> = Vec::new();
    for (name, s) in shipped() {
        assert_eq!(
            s.safety, spec,
            "{name}: a shipped scenario keeps the defaults"
        );
        let own = s.controller.kind;
        for k in LAWS.iter().chain(Some(&own).filter(|k| !LAWS.contains(k))) {
            cases.push((name.clone(), k.name().to_string(), with_law(&s, *k)));
        }
    }
    let runs = tools::results::run_parallel(&cases, 2, |(_, _, s)| worst_of(s));
    eprintln!(
        "| scenario | law | force error (N) | force (N) | tracking error (mm) | joint speed (rad/s) | longest saturation (ms) | force error RMS (N) | saturation duty | RMS growth | RMS held (N) |"
    );
    eprintln!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mut worst = Worst::NONE;
    let mut stopped = Vec::new();
    for ((file, law, _), (w, stop)) in cases.iter().zip(&runs) {
        eprintln!("| {file} | {law} | {} |", w.cells().join(" | "));
        let lost = LOST.contains(&(file.as_str(), law.as_str()));
        match stop {
            Some(v) if lost && v.limit == Limit::SaturationDuty => continue,
            Some(v) => stopped.push(format!("{file} {law}: {v}")),
            None if lost => stopped.push(format!("{file} {law}: not stopped")),
            None => {}
        }
        if law == ControllerKind::None.name() {
            // No law, no envelope (`Envelope::for_law`): not a worst case.
            continue;
        }
        worst.raise(w);
    }
    eprintln!("| **worst** | | {} |", worst.cells().join(" | "));
    assert!(
        stopped.is_empty(),
        "stopped by the default envelope (or, of {LOST:?}, not by the saturation duty): {stopped:#?}"
    );
    for (l, value) in Limit::ALL.into_iter().zip(worst.against()) {
        let limit = l.threshold(&spec);
        let margin = margin_of(l, false);
        assert!(
            limit == 0.0 || value * margin <= limit,
            "{}: the worst value {value} is more than 1/{margin} of the default {limit}",
            l.key()
        );
    }
}

/// The first tick, once the force-error limit armed (the error first
/// within it), whose force error is beyond `limit`.
fn first_force_error_beyond(recs: &[TickRecord], limit: f64) -> Option<u64> {
    let mut armed = false;
    recs.iter().find_map(|r| {
        let e = (r.f_ref - r.f_n).abs();
        armed |= e <= limit;
        (armed && e > limit).then_some(r.tick)
    })
}

/// Runs `s` without the envelope (it must lose control: the torque
/// saturates for more than twice as long as allowed) and with the defaults;
/// returns the tick the force error first passed the limit without the
/// envelope, if it did, and the stop.
fn lose(s: &Scenario) -> (Option<u64>, shared::safety::Violation) {
    let spec = SafetySpec::default();
    let off = with_safety(
        s,
        SafetySpec {
            enabled: false,
            ..spec.clone()
        },
    );
    let (recs, end) = sim::run_collect_checked(&off, off.controller.kind).expect("runs");
    assert_eq!(end.stop, None);
    assert_eq!(recs.len() as u64, off.ticks());
    let passed = first_force_error_beyond(&recs, spec.force_error_max_n);
    assert!(
        end.peaks.saturation_s > 2.0 * spec.saturation_max_s,
        "{:?}",
        end.peaks
    );
    eprintln!(
        "{}: envelope off: the force error passes {} N at tick {passed:?}; {:?}",
        s.name, spec.force_error_max_n, end.peaks
    );
    let (recs, end) = sim::run_collect_checked(s, s.controller.kind).expect("runs");
    let v = end.stop.expect("the default envelope stops it");
    eprintln!("{}: defaults: {v}", s.name);
    let text = v.to_string();
    assert!(
        text.starts_with("safety envelope: ") && text.contains(v.key),
        "{text}"
    );
    assert!(text.ends_with(&format!("(tick {})", v.tick)), "{text}");
    assert_eq!(
        recs.last().map(|r| r.tick),
        Some(v.tick),
        "the run ends at the stop"
    );
    (passed, v)
}

#[test]
fn a_run_that_loses_control_is_stopped_within_50_ms_of_its_force_error_passing_the_limit() {
    // Delay 3: a torque-saturated chatter whose force error stays below
    // the limit (the force error's RMS stops it); delay 6: the force error
    // passes the limit 33 ms into the run.
    for delay in [3, 6] {
        let s = losing(delay, 3.0);
        let within = (0.05 / s.timing.period_s).round() as u64;
        let (passed, v) = lose(&s);
        assert_eq!(passed.is_some(), delay == 6, "delay {delay}: {v}");
        if let Some(p) = passed {
            assert!(
                v.tick <= p + within,
                "delay {delay}: {v}: {} ms after the force error passed the limit at tick {p}",
                v.tick.saturating_sub(p)
            );
        }
    }
}

#[test]
fn the_force_error_limit_alone_stops_a_run_within_its_hold_of_the_force_error_staying_beyond() {
    // The violent run: the force error goes beyond 30 N and stays there for
    // more than the hold. With only that limit on, it stops the run at the
    // hold's last tick of the first such stretch, within 50 ms.
    let s = losing(6, 3.0);
    let spec = SafetySpec::default();
    let only = with_safety(
        &s,
        SafetySpec {
            device_force_limit_n: 0.0,
            ..Limit::only(&[Limit::ForceError], &spec)
        },
    );
    let (recs, _) = sim::run_collect_checked(
        &with_safety(
            &s,
            SafetySpec {
                enabled: false,
                device_force_limit_n: 0.0,
                ..spec.clone()
            },
        ),
        s.controller.kind,
    )
    .expect("runs");
    let limit = spec.force_error_max_n;
    let passed = first_force_error_beyond(&recs, limit).expect("passes");
    let hold = Envelope::for_scenario(&only).hold_ticks();
    // The first tick ending `hold` ticks in a row beyond the limit.
    let beyond: Vec<bool> = recs
        .iter()
        .map(|r| (r.f_ref - r.f_n).abs() > limit)
        .collect();
    let want = (0..beyond.len())
        .find(|&k| k + 1 >= hold as usize && beyond[k + 1 - hold as usize..=k].iter().all(|b| *b))
        .expect("the force error stays beyond the limit for the hold") as u64;
    let (_, end) = sim::run_collect_checked(&only, only.controller.kind).expect("runs");
    let v = end.stop.expect("the force-error limit stops it");
    eprintln!("force error only: {v} (first beyond at tick {passed})");
    assert_eq!((v.limit, v.tick, v.ticks), (Limit::ForceError, want, hold));
    assert!(v.value > limit && v.threshold == limit);
    assert!(v.tick <= passed + (0.05 / s.timing.period_s).round() as u64);
}

#[test]
fn the_fault_simulation_stops_at_the_same_tick_with_the_same_outcome() {
    let s = losing(3, 3.0);
    let (want, end) = sim::run_collect_checked(&s, s.controller.kind).expect("runs");
    let v = end.stop.expect("stops");
    let (got, c) =
        sim::run_with_faults(&s, s.controller.kind, &FaultSchedule::none()).expect("runs");
    assert_eq!(c.safe_stop_at, Some(v.tick));
    assert_eq!(c.stop_cause, Some(StopCause::Envelope(v)));
    assert_eq!(c.outcome(), v.to_string());
    assert_eq!(c.after_stop + v.tick + 1, s.ticks());
    // The same records up to the stop, bit for bit; at the stop the fault
    // simulation's `tau` is the torque the plant applied: the SAFE_STOP's
    // safe torque, which a realtime plant takes at its next period instead
    // of the tick's command.
    assert_eq!(got.len() as u64, s.ticks());
    // (Compared as printed: a NaN column equals itself there.)
    let same = |a: &TickRecord, b: &TickRecord| format!("{a:?}") == format!("{b:?}");
    let stop = want.len() - 1;
    for k in 0..stop {
        assert!(
            same(&got[k], &want[k]),
            "record {k}: {:?} != {:?}",
            got[k],
            want[k]
        );
    }
    let safe = TickRecord {
        tau: want[stop].tau,
        ..got[stop]
    };
    assert!(same(&safe, &want[stop]), "{safe:?} != {:?}", want[stop]);
    assert_ne!(got[stop].tau, want[stop].tau);
    // After it the plant applies its safe torque (the SAFE_STOP).
    assert!(c.plant_safe > 0, "{c}");
    let line = c.to_string();
    assert!(
        line.contains(&format!("safe stop at release {}", v.tick)),
        "{line}"
    );
}

/// `fnnpid results`' runs (the robustness sweep, every cell of the
/// stiffness envelope and of the delay and stall sweep, each law): every run
/// that passes there without the envelope is not stopped by the defaults,
/// with the same margin as the shipped scenarios. About a minute on two threads, so not in the default
/// run: `cargo test --release -p tools --test safety_envelope -- --ignored
/// --nocapture` prints the worst values of docs/SAFETY.md.
#[test]
#[ignore]
fn every_run_that_passes_in_fnnpid_results_passes_the_default_envelope_with_margin() {
    let base = Scenario::load(scenarios_dir().join("paper.toml")).expect("paper.toml");
    let mut cases: Vec<(String, Scenario)> = Vec::new();
    for c in tools::results::envelope_cells(true) {
        let s = tools::results::cell_scenario(&base, &c).expect("a cell");
        for k in LAWS {
            cases.push((format!("{} {}", s.name, k.name()), with_law(&s, k)));
        }
    }
    for (k, f, n, law) in tools::results::sweep_jobs() {
        let mut spec = base.spec().clone();
        spec.surface.stiffness = k;
        spec.controller.force_setpoint = f;
        spec.sensor.noise_std = n;
        spec.controller.kind = law;
        let name = format!("sweep k = {k}, f = {f}, noise = {n} {}", law.name());
        cases.push((
            name.clone(),
            Scenario::from_spec(spec, &name).expect("valid"),
        ));
    }
    let spec = SafetySpec::default();
    let runs = tools::results::run_parallel(&cases, 2, |(_, s)| {
        // Passes without the envelope (the sweeps' rule), and what the
        // defaults make of it.
        let off = with_safety(
            s,
            SafetySpec {
                enabled: false,
                ..s.safety.clone()
            },
        );
        let recs = sim::run_collect(&off, off.controller.kind).expect("runs");
        let m = runfolder::metrics::Metrics::compute(&recs, &off);
        let pass = sim::passes(sim::bounded(&recs).0, m.force_settling_s);
        (pass, worst_of(s))
    });
    let mut worst = Worst::NONE;
    let mut stopped = Vec::new();
    let (mut passing, mut failing_stopped, mut failing) = (0, 0, 0);
    for ((name, _), (pass, (w, stop))) in cases.iter().zip(&runs) {
        if !pass {
            failing += 1;
            failing_stopped += usize::from(stop.is_some());
            continue;
        }
        passing += 1;
        if let Some(v) = stop {
            stopped.push(format!("{name}: {v}"));
        }
        worst.raise(w);
    }
    eprintln!(
        "{passing} runs pass, {failing} fail ({failing_stopped} of them stopped by the envelope)"
    );
    let [fe, f, te, js, sat, rms, duty, growth, sustained] = worst.cells();
    eprintln!(
        "worst over the passing runs, peak (held for the hold): force error {fe} N, \
         force {f} N, tracking error {te} mm, joint speed {js} rad/s, \
         longest saturation {sat} ms, force error RMS {rms} N, saturation duty {duty}, \
         RMS growth {growth}, RMS held for its hold {sustained} N"
    );
    // The delay and stall sweep runs through the fault simulation: each run
    // that passes with the envelope off passes with the defaults.
    let off_base = with_safety(
        &base,
        SafetySpec {
            enabled: false,
            ..SafetySpec::default()
        },
    );
    let delay_cases: Vec<(tools::results::DelayCell, ControllerKind)> =
        tools::results::delay_cells(true)
            .into_iter()
            .flat_map(|c| LAWS.map(|k| (c, k)))
            .collect();
    let delay_runs = tools::results::run_parallel(&delay_cases, 2, |(c, k)| {
        let off = tools::results::run_delay_cell(&off_base, c, *k).expect("runs");
        let on = tools::results::run_delay_cell(&base, c, *k).expect("runs");
        // The worst values of the run without the envelope, its saturation
        // read from the torque applied at the limit.
        let s = tools::results::delay_scenario(&off_base, c).expect("a cell");
        let (recs, _) = sim::run_with_faults(&s, *k, &c.faults()).expect("runs");
        let n = Envelope::for_scenario(&s).hold_ticks();
        let limit = s.controller.torque_limit;
        let mut run = 0u64;
        let mut longest = 0u64;
        for r in &recs {
            let sat = r.tau.iter().any(|t| t.abs() >= limit);
            run = if sat { run + 1 } else { 0 };
            longest = longest.max(run);
        }
        let held4 = [
            held(&recs, n, |r| (r.f_ref - r.f_n).abs()),
            held(&recs, n, |r| r.f_n),
            held(&recs, n, |r| tracking_error(r.x, r.x_cmd)),
            held(&recs, n, |r| r.dq[0].abs().max(r.dq[1].abs())),
        ];
        (
            off.pass(c.stall),
            on,
            held4,
            longest as f64 * s.timing.period_s,
        )
    });
    let (mut d_pass, mut d_fail) = (0, 0);
    for ((c, k), (pass, on, h, sat)) in delay_cases.iter().zip(&delay_runs) {
        if !pass {
            d_fail += 1;
            continue;
        }
        d_pass += 1;
        if !on.pass(c.stall) {
            stopped.push(format!(
                "{} {}: {}",
                tools::results::delay_cell_label(c),
                k.name(),
                on.outcome
            ));
        }
        raise(&mut worst.held, h);
        worst.peak[4] = worst.peak[4].max(*sat);
    }
    eprintln!(
        "delay and stall sweep: {d_pass} runs pass, {d_fail} fail; with them, held for the hold: \
         force error {:.2} N, force {:.2} N, tracking error {:.2} mm, joint speed {:.2} rad/s, \
         longest saturation {:.0} ms",
        worst.held[0],
        worst.held[1],
        worst.held[2] * 1e3,
        worst.held[3],
        worst.peak[4] * 1e3
    );
    assert!(stopped.is_empty(), "passing runs stopped: {stopped:#?}");
    // The averaged limits are compared with the peaks of the sweeps' runs
    // (the delay and stall sweep is judged by its outcome above).
    for (l, value) in Limit::ALL.into_iter().zip(worst.against()) {
        let limit = l.threshold(&spec);
        let margin = margin_of(l, true);
        assert!(
            limit == 0.0 || value * margin <= limit,
            "{}: the worst value {value} is more than 1/{margin} of the default {limit}",
            l.key()
        );
    }
}

/// A delay beyond the law's envelope whose oscillation grows slowly: the
/// fuzzy PID with 10 periods of delay at 1 kHz (the gains scheduled for
/// it, predicted unstable, ρ = 1.003) holds a force error RMS of about 2 N
/// for 3 s, then the swing grows 4-fold in a second. Cut to 5 s, the run
/// ended "completed" before the RMS or the duty limit was reached; the
/// growth limit stops it.
#[test]
fn a_short_run_that_diverges_slowly_is_stopped_by_the_rms_growth_not_completed() {
    let s = delayed(10, 5.0, 0.001);
    let run = |spec| fuzzy_end(&s, spec);
    let without = run(SafetySpec {
        force_error_growth_max: 0.0,
        ..SafetySpec::default()
    });
    assert!(
        without.stop.is_none(),
        "the other limits alone stop it, so this test shows nothing: {:?}",
        without.stop
    );
    let p = without.peaks;
    assert!(
        p.force_error_rms_n > 5.0 && p.force_error_growth > 1.25,
        "it diverges at the end: {p:?}"
    );
    let end = run(SafetySpec::default());
    let v = end.stop.expect("stopped");
    assert_eq!(v.limit, Limit::ForceErrorGrowth, "{v}");
    assert!(v.tick > 4000 && v.tick < 5000, "{v}");
}

/// A steady bounce under the RMS limit: the fuzzy PID at 500 Hz with 4
/// periods of delay (ρ = 1.000, on the edge of its envelope) swings at 6-8
/// N RMS for the whole run, the force falling to 0 (the tip leaving the
/// surface) and rising to 24 N. Neither growing nor beyond 11 N RMS, it
/// ended "completed"; the sustained RMS stops it.
#[test]
fn a_steady_bounce_below_the_rms_limit_is_stopped_by_the_sustained_rms() {
    let s = delayed(4, 6.0, 0.002);
    let run = |spec| fuzzy_end(&s, spec);
    let without = run(SafetySpec {
        force_error_rms_sustained_n: 0.0,
        ..SafetySpec::default()
    });
    assert!(
        without.stop.is_none(),
        "the other limits alone stop it, so this test shows nothing: {:?}",
        without.stop
    );
    assert!(
        without.peaks.force_error_rms_n > 6.0,
        "it bounces: {:?}",
        without.peaks
    );
    let v = run(SafetySpec::default()).stop.expect("stopped");
    assert_eq!(v.limit, Limit::ForceErrorRmsSustained, "{v}");
    // 2 s of 500 Hz ticks once the RMS passed 5 N, well before the end.
    assert_eq!(v.ticks, 1000, "{v}");
    assert!(v.tick < 2500, "{v}");
}
