//! The realtime run's failures as deterministic experiments
//! (`tools::sim::run_with_faults`): with no fault the loop is `sim::run` bit
//! for bit; the failure recorded in a realtime run (two plant stalls of 8 and
//! 10 periods, contact lost) is reproduced under the old stale policy and
//! absent under the default one; and under many injected gaps the contact is
//! never lost and the force error stays within the paper's 0.22 N.

use runfolder::record::TickRecord;
use shared::scenario::{ControllerKind, SafePolicy};
use shared::Scenario;
use tools::sim::{self, Fault, FaultCounts, FaultSchedule};

/// The paper's steady-state force target (N), the bound lockstep meets with
/// a wide margin (8.7e-5 N): the gaps may cost accuracy, not the target.
const FORCE_BOUND_N: f64 = 0.22;
/// The steady interval of that target (s), as in `runfolder::metrics`.
const STEADY_FROM_S: f64 = 1.5;

fn load(name: &str) -> Scenario {
    let path = format!("{}/../scenarios/{name}", env!("CARGO_MANIFEST_DIR"));
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn with_runtime(s: &Scenario, f: impl FnOnce(&mut shared::scenario::RuntimeSpec)) -> Scenario {
    let mut spec = s.spec().clone();
    f(&mut spec.runtime);
    Scenario::from_spec(spec, &s.name).unwrap_or_else(|e| panic!("{e}"))
}

fn run(s: &Scenario, faults: &FaultSchedule) -> (Vec<TickRecord>, FaultCounts) {
    sim::run_with_faults(s, ControllerKind::FnnPid, faults).unwrap_or_else(|e| panic!("{e}"))
}

/// Ticks after the first contact (0.5 s) where the tip is off the surface.
fn off_surface(recs: &[TickRecord]) -> usize {
    recs.iter()
        .filter(|r| r.t > 0.5 && r.penetration <= 0.0)
        .count()
}

fn max_force_err(recs: &[TickRecord]) -> f64 {
    recs.iter()
        .filter(|r| r.t >= STEADY_FROM_S)
        .map(|r| (r.f_n - r.f_ref).abs())
        .fold(0.0, f64::max)
}

/// runs/paper of the realtime run (telemetry.csv): the state stuck at tick
/// 5193 for releases 5194-5201 with releases 5195, 5197, 5199 skipped, and at
/// 7282 for releases 7283-7292.
fn recorded_realtime_faults() -> FaultSchedule {
    FaultSchedule::none()
        .with(5194, Fault::PlantStall(8))
        .with(5195, Fault::ReleaseMissed)
        .with(5197, Fault::ReleaseMissed)
        .with(5199, Fault::ReleaseMissed)
        .with(7283, Fault::PlantStall(10))
}

/// Every kind of gap, all through the run including the slide (1-4 s).
fn sprinkled() -> FaultSchedule {
    FaultSchedule::parse(
        "lost@1003/37, late:1@1011/53, late:2@1012/53, cmd-late:1@1017/23, \
         miss@1029/101, stall:5@1500/500, stall:10@1750/1000",
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn without_faults_the_loop_is_sim_run_bit_for_bit() {
    let s = load("paper-disturbance.toml");
    for kind in [ControllerKind::Pid, ControllerKind::FnnPid] {
        let want = sim::run_collect(&s, kind).unwrap_or_else(|e| panic!("{e}"));
        let (got, c) = sim::run_with_faults(&s, kind, &FaultSchedule::none())
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(got, want, "{kind}");
        assert_eq!(c.fresh, s.ticks());
        assert_eq!((c.stale, c.missed, c.max_gap), (0, 0, 1));
    }
}

#[test]
fn recorded_failure_is_reproduced_by_the_old_stale_policy_and_gone_with_the_default() {
    let paper = load("paper.toml");
    let faults = recorded_realtime_faults();
    // Old default: hold 2 releases, then zero torque: the contact's stored
    // force throws the tip off the surface, as in the realtime run.
    let old = with_runtime(&paper, |r| {
        r.stale_ticks = 3;
        r.safe_policy = SafePolicy::ZeroTorque;
    });
    let (recs, c) = run(&old, &faults);
    assert_eq!((c.stale, c.missed, c.safe), (15, 3, 11), "{c:?}");
    assert!(off_surface(&recs) >= 6, "{} ticks off", off_surface(&recs));
    assert_eq!(max_force_err(&recs), 10.0, "f_n = 0 after the stall");
    // Default: the stale releases hold the last command, as the plant itself
    // would hold it for runtime.command_timeout_ticks.
    assert_eq!(
        paper.runtime.stale_ticks, paper.runtime.command_timeout_ticks,
        "the controller holds as long as the plant holds"
    );
    let (recs, c) = run(&paper, &faults);
    assert_eq!((c.stale, c.held, c.safe), (15, 15, 0), "{c:?}");
    assert_eq!(off_surface(&recs), 0);
    let e = max_force_err(&recs);
    assert!(e < 1e-3, "max force error {e} N");
}

#[test]
fn under_many_gaps_contact_holds_and_the_force_error_stays_within_target() {
    let clean = load("paper.toml");
    let mut spec = clean.spec().clone();
    spec.sensor.noise_std = 0.02;
    let noisy = Scenario::from_spec(spec, "noisy").unwrap_or_else(|e| panic!("{e}"));
    let faults = sprinkled();
    for s in [&clean, &noisy] {
        let (recs, c) = run(s, &faults);
        assert!(
            c.stale > 500 && c.missed > 80 && c.old_states > 100,
            "{c:?}"
        );
        assert_eq!((c.safe, c.plant_safe), (0, 0), "{c:?}");
        assert!(c.max_gap >= 10, "{c:?}");
        assert_eq!(off_surface(&recs), 0, "{}: contact lost", s.name);
        let e = max_force_err(&recs);
        assert!(e <= FORCE_BOUND_N, "{}: max force error {e} N", s.name);
    }
    // Noise-free, the gaps cost little: 0.009 N measured.
    let (recs, _) = run(&clean, &faults);
    assert!(max_force_err(&recs) < 0.05);
}

#[test]
fn a_stall_longer_than_the_hold_still_ends_in_the_safe_output() {
    let s = load("paper.toml");
    let n = s.runtime.stale_ticks;
    let (_, c) = run(
        &s,
        &FaultSchedule::none().with(6000, Fault::PlantStall(n + 5)),
    );
    assert_eq!(c.stale, u64::from(n) + 5);
    assert_eq!(c.held, u64::from(n) - 1);
    assert_eq!(c.safe, 6);
}

#[test]
fn schedules_parse_and_bad_items_are_named() {
    let got = FaultSchedule::parse("lost@5, late:2@10/3..20,stall:4@7,miss@1,cmd-late:1@2")
        .unwrap_or_else(|e| panic!("{e}"));
    let want = FaultSchedule::none()
        .with(5, Fault::StateLost)
        .every(Fault::StateLate(2), 10, 3, 20)
        .with(7, Fault::PlantStall(4))
        .with(1, Fault::ReleaseMissed)
        .with(2, Fault::CommandLate(1));
    assert_eq!(got, want);
    assert_eq!(got.at(13).collect::<Vec<_>>(), [Fault::StateLate(2)]);
    assert_eq!(got.at(20).count(), 0);
    assert!(FaultSchedule::parse("").is_ok_and(|s| s.is_empty()));
    for bad in [
        "foo@1",
        "lost",
        "late@3",
        "lost:2@3",
        "stall:x@1",
        "lost@1/0",
    ] {
        let e = FaultSchedule::parse(bad).err();
        assert!(e.as_ref().is_some_and(|e| e.item == bad), "{bad}: {e:?}");
    }
}
