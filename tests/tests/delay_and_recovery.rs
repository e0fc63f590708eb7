//! The laws measure the loop delay the plant reports and schedule on it
//! (docs/MODEL.md §25), fall back to the declared delay when it reports
//! none, and come back from a long gap through the recovery window (§26).
//! In process: `Plant` and `Controller`, as `fnnpid sim` runs them.

use controller::{ControlOutput, Controller};
use plant_sim::Plant;
use shared::scenario::ControllerKind;
use shared::scenario::ScenarioSpec;
use shared::Scenario;
use tools::sim::{observe, run_with_faults, FaultSchedule};

fn paper() -> ScenarioSpec {
    let path = format!("{}/../scenarios/paper.toml", env!("CARGO_MANIFEST_DIR"));
    Scenario::load(&path)
        .unwrap_or_else(|e| panic!("{e}"))
        .spec()
        .clone()
}

fn scenario(spec: ScenarioSpec) -> Scenario {
    Scenario::from_spec(spec, "test").unwrap_or_else(|e| panic!("{e}"))
}

/// Runs `ticks` of closed loop; with `report = false` the states carry no
/// applied command (a device that does not report it). `skip` is a range of
/// ticks whose states the law never sees (the plant holds the last torque).
fn run(
    s: &Scenario,
    kind: ControllerKind,
    ticks: u64,
    report: bool,
    skip: std::ops::Range<u64>,
) -> (Vec<ControlOutput>, Vec<f64>, Controller) {
    let mut plant = Plant::new(s);
    let mut ctrl = Controller::new(s, kind).unwrap_or_else(|e| panic!("{e}"));
    let (mut outs, mut forces) = (Vec::new(), Vec::new());
    let mut tau = nalgebra::Vector2::zeros();
    for k in 0..ticks {
        let p = plant.sample();
        forces.push(p.f_n);
        if !skip.contains(&k) {
            let mut obs = observe(&p);
            if !report {
                obs.applied_age = None;
            }
            let out = ctrl.step(&obs);
            tau = out.tau;
            outs.push(out);
        }
        plant.step(tau);
    }
    (outs, forces, ctrl)
}

#[test]
fn the_law_measures_the_reported_delay_and_schedules_on_it() {
    for d in [0u32, 1, 3] {
        let mut spec = paper();
        spec.device.command_delay_periods = d;
        let s = scenario(spec);
        let (outs, _, _) = run(&s, ControllerKind::Pid, 400, true, 0..0);
        // The first command answering tick 0 is seen applied at tick 1 + d.
        let first = outs.iter().position(|o| o.delay.measured.is_some());
        assert_eq!(first, Some(1 + d as usize), "d = {d}");
        assert!(outs[..1 + d as usize].iter().all(|o| o.delay.declared));
        let last = outs.last().map(|o| o.delay).unwrap_or_default();
        assert_eq!((last.used, last.declared), (1 + d, false), "d = {d}");
        assert_eq!(last.measured, Some(1 + d), "one measurement per state");
        // The gains in use: the tuned ones at one period, lower beyond.
        let kd = outs.last().map(|o| o.gains.position[2]).unwrap_or(0.0);
        if d == 0 {
            assert_eq!(kd, s.controller.position.kd);
        } else {
            assert!(kd < 0.6 * s.controller.position.kd, "d = {d}: kd {kd}");
        }
    }
}

#[test]
fn without_a_report_the_declared_delay_is_used() {
    let mut spec = paper();
    spec.device.command_delay_periods = 2;
    spec.controller.delay.declared_periods = 3;
    let s = scenario(spec);
    let (outs, forces, _) = run(&s, ControllerKind::FnnPid, 3000, false, 0..0);
    assert!(outs
        .iter()
        .all(|o| o.delay.declared && o.delay.used == 3 && o.delay.measured.is_none()));
    // Declared right, the law holds the force (last second within 1 mN;
    // measured 3e-4 N).
    let worst = forces[2000..]
        .iter()
        .map(|f| (f - 10.0).abs())
        .fold(0.0, f64::max);
    assert!(worst < 3e-3, "{worst}");
}

/// Force error over the last half second of a fault-simulated run (the
/// realtime plant's guard, the controller's input policy: `fnnpid sim
/// --faults`).
fn after_stall(s: &Scenario, kind: ControllerKind, faults: &str) -> f64 {
    let faults = FaultSchedule::parse(faults).unwrap_or_else(|e| panic!("{e}"));
    let (recs, _) = run_with_faults(s, kind, &faults).unwrap_or_else(|e| panic!("{e}"));
    let end = recs.last().map_or(0.0, |r| r.t);
    recs.iter()
        .filter(|r| r.t >= end - 0.5)
        .map(|r| (r.f_n - r.f_ref).abs())
        .fold(0.0, f64::max)
}

#[test]
fn every_law_comes_back_from_a_stall_with_two_periods_of_delay() {
    // The case of the issue: one period of command delay (loop delay 2), 21
    // states missed at 2.2 s, 3 s. Before the delay schedule and the
    // recovery window the fuzzy PID and the FNN-PID ended 7.5 and 10 N off
    // (bouncing on the surface), the PID 0.02 N. Each of the two alone
    // brings every law back (measured, last 0.5 s: at most 0.006 N with
    // both); the second case takes the schedule away, so the recovery
    // window alone must do it.
    for schedule in [true, false] {
        let mut spec = paper();
        spec.device.command_delay_periods = 1;
        spec.timing.duration_s = 3.0;
        spec.controller.delay.schedule = schedule;
        let s = scenario(spec);
        for kind in [
            ControllerKind::Pid,
            ControllerKind::FuzzyPid,
            ControllerKind::FnnPid,
        ] {
            let worst = after_stall(&s, kind, "stall:21@2200");
            assert!(
                worst < 0.05,
                "{kind} (schedule {schedule}): {worst} N off after the stall"
            );
        }
    }
}

#[test]
fn a_run_without_disruption_is_the_law_unchanged() {
    // One period of loop delay and no gap: no schedule, no window; the
    // reference numbers are those of the paper's own run (docs/RESULTS.md).
    let s = scenario(paper());
    let (outs, _, ctrl) = run(&s, ControllerKind::FnnPid, 2000, true, 0..0);
    assert_eq!(ctrl.disruptions(), 0);
    assert!(outs.iter().all(|o| o.delay.used == 1));
    let (unreported, _, _) = run(&s, ControllerKind::FnnPid, 2000, false, 0..0);
    let same = outs
        .iter()
        .zip(&unreported)
        .all(|(a, b)| a.tau == b.tau && a.gains == b.gains);
    assert!(same, "a reported delay of one period must change nothing");
}
