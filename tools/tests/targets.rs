//! Issue 3's targets on the default scenarios: the FNN-PID meets the paper's
//! numbers, beats the fixed-gain PID on force and tracking IAE with the same
//! file, and the robustness sweep stays bounded and settles within 3 s.
// A test file: its helpers print the figures a failure is read with.
#![allow(clippy::print_stderr)]

use runfolder::metrics::Metrics;
use shared::scenario::ControllerKind;
use shared::Scenario;
use tools::sim;

fn load(name: &str) -> Scenario {
    let path = format!("{}/../scenarios/{name}", env!("CARGO_MANIFEST_DIR"));
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn metrics(s: &Scenario, kind: ControllerKind) -> Metrics {
    let recs = sim::run_collect(s, kind).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(recs.len() as u64, s.ticks());
    Metrics::compute(&recs, s)
}

/// Each (name, value, bound, unit) of `targets` is met: the value is there
/// (a missing one counts as infinite) and at most the bound.
fn check_targets(m: &Metrics, file: &str, targets: &[(&str, Option<f64>, f64, &str)]) {
    for &(name, value, bound, unit) in targets {
        let v = value.unwrap_or(f64::INFINITY);
        assert!(
            v <= bound,
            "{file}: {name} {v} {unit} > {bound} {unit}: {m:?}"
        );
    }
}

/// The paper's steady-state targets: force settling, force and tracking
/// errors.
fn check_steady_targets(m: &Metrics, file: &str) {
    check_targets(
        m,
        file,
        &[
            ("force settling", m.force_settling_s, 1.5, "s"),
            ("max force error", m.force_max_err_n, 0.22, "N"),
            ("tangential error", m.track_tan_max_err_mm, 0.03, "mm"),
            ("normal error", m.track_norm_max_err_mm, 0.03, "mm"),
        ],
    );
}

#[test]
fn paper_scenario_really_moves_along_the_surface() {
    let s = load("paper.toml");
    let c =
        controller::Controller::new(&s, ControllerKind::FnnPid).unwrap_or_else(|e| panic!("{e}"));
    let tr = c.trajectory();
    assert!(tr.length() >= 0.1, "path {} m", tr.length());
    assert!(
        tr.peak_speed() >= 0.05,
        "peak speed {} m/s",
        tr.peak_speed()
    );
    // Both ends on the surface line.
    for p in [s.trajectory.start, s.trajectory.end] {
        assert!(s.surface.penetration(p).abs() < 1e-12);
    }
    assert_eq!(s.controller.force_setpoint, 10.0);
    assert_eq!(s.timing.period_s, 0.001);
    assert_eq!(s.timing.duration_s, 10.0);
    assert_eq!(s.timing.substeps, shared::scenario::DEFAULT_SUBSTEPS);
}

/// The metrics of FNN-PID on scenario `s` (`name`), having asserted that its
/// force and tracking IAE are below PID's (all three laws' metrics printed).
fn fnn_pid_beating_pid(s: &Scenario, name: &str) -> Metrics {
    let fnn = metrics(s, ControllerKind::FnnPid);
    let pid = metrics(s, ControllerKind::Pid);
    let fuzzy = metrics(s, ControllerKind::FuzzyPid);
    eprintln!("{name} fnn-pid {fnn:?}\n{name} fuzzy-pid {fuzzy:?}\n{name} pid {pid:?}");
    assert!(
        fnn.force_iae < pid.force_iae,
        "{name}: force IAE fnn {} >= pid {}",
        fnn.force_iae,
        pid.force_iae
    );
    assert!(
        fnn.track_iae < pid.track_iae,
        "{name}: track IAE fnn {} >= pid {}",
        fnn.track_iae,
        pid.track_iae
    );
    fnn
}

#[test]
fn fnn_pid_meets_the_paper_targets_and_beats_pid() {
    let s = load("paper.toml");
    let fnn = fnn_pid_beating_pid(&s, "paper.toml");
    check_steady_targets(&fnn, "paper.toml");
    assert!(fnn.reconv_x_s.is_none() && fnn.reconv_y_s.is_none() && fnn.reconv_force_s.is_none());
}

#[test]
fn fnn_pid_reconverges_after_the_step_disturbance() {
    let s = load("paper-disturbance.toml");
    assert_eq!(s.disturbances.len(), 1);
    assert_eq!(s.disturbances[0].start_s, 5.0);
    let fnn = fnn_pid_beating_pid(&s, "paper-disturbance.toml");
    check_steady_targets(&fnn, "paper-disturbance.toml");
    check_targets(
        &fnn,
        "paper-disturbance.toml",
        &[
            ("x re-convergence", fnn.reconv_x_s, 0.85, "s"),
            ("y re-convergence", fnn.reconv_y_s, 0.25, "s"),
        ],
    );
    assert!(
        fnn.reconv_force_s.is_some(),
        "force must re-converge: {fnn:?}"
    );
}

/// The full 18-run sweep in release builds (about 2 s); the four extreme
/// corners (softest/stiffest × smallest/largest set-point, with noise) in
/// debug builds, where the full sweep takes minutes.
#[test]
fn robustness_sweep_is_bounded_and_settles_within_3_s() {
    let s = load("paper.toml");
    let rows = if cfg!(debug_assertions) {
        let mut rows = Vec::new();
        for k in [2e3, 5e4] {
            for f in [5.0, 20.0] {
                rows.push(
                    sim::sweep_point(&s, ControllerKind::FnnPid, k, f, 0.02)
                        .unwrap_or_else(|e| panic!("{e}")),
                );
            }
        }
        rows
    } else {
        let rows =
            sim::robustness_sweep(&s, ControllerKind::FnnPid).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(rows.len(), 18);
        rows
    };
    let bad: Vec<_> = rows.iter().filter(|r| !r.ok()).collect();
    assert!(bad.is_empty(), "failing sweep points: {bad:#?}");
}

#[test]
fn runs_are_bit_for_bit_deterministic() {
    let mut s = load("paper-disturbance.toml").spec().clone();
    s.sensor.noise_std = 0.02;
    s.timing.duration_s = 2.0;
    s.disturbances[0].start_s = 1.0;
    let s = Scenario::from_spec(s, "noisy").unwrap_or_else(|e| panic!("{e}"));
    for kind in [
        ControllerKind::Pid,
        ControllerKind::FuzzyPid,
        ControllerKind::FnnPid,
    ] {
        let a = sim::run_collect(&s, kind).unwrap_or_else(|e| panic!("{e}"));
        let b = sim::run_collect(&s, kind).unwrap_or_else(|e| panic!("{e}"));
        assert!(a == b, "{kind}: two runs differ");
    }
}

/// The structure is written in the surface frame, not in world x/y: the same
/// file with the surface tilted by 0.2 rad (trajectory along the new tangent,
/// gravity now off the normal) still meets the steady targets.
#[test]
fn tilted_surface_meets_the_steady_targets() {
    let mut spec = load("paper.toml").spec().clone();
    let a: f64 = 0.2;
    let n = [a.sin(), a.cos()];
    let p0 = spec.trajectory.start;
    spec.surface.normal = n;
    spec.surface.offset = n[0] * p0[0] + n[1] * p0[1];
    // 0.12 m along the tangent, away from the base's inner limit.
    spec.trajectory.end = [p0[0] + 0.12 * a.cos(), p0[1] - 0.12 * a.sin()];
    // 6 s are enough for the force build-up and the 1-4 s motion.
    spec.timing.duration_s = 6.0;
    let s = Scenario::from_spec(spec, "tilted").unwrap_or_else(|e| panic!("{e}"));
    assert!(s.surface.penetration(s.trajectory.end).abs() < 1e-12);
    let m = metrics(&s, ControllerKind::FnnPid);
    eprintln!("tilted fnn-pid {m:?}");
    check_steady_targets(&m, "tilted paper.toml");
}
