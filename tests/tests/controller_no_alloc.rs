//! `Controller::step` allocates nothing: a counting global allocator counts
//! this thread's allocations around closed-loop ticks of every law.

use controller::Controller;
use plant_sim::Plant;
use shared::scenario::ControllerKind;
use shared::Scenario;
use tools::sim::observe;

use test_support::allocations;

#[global_allocator]
static GLOBAL: test_support::CountingAlloc = test_support::CountingAlloc;

#[test]
fn step_allocates_nothing_for_any_law() {
    let path = format!(
        "{}/../scenarios/paper-disturbance.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut spec = Scenario::load(&path)
        .unwrap_or_else(|e| panic!("{e}"))
        .spec()
        .clone();
    spec.sensor.noise_std = 0.02;
    let s = Scenario::from_spec(spec.clone(), "noisy").unwrap_or_else(|e| panic!("{e}"));
    closed_loop_allocates_nothing(&s, 0);
    // The delay schedule (a measured loop delay of 4) and the recovery
    // window (a gap of 30 states every second) take their own branches.
    spec.device.command_delay_periods = 3;
    let s = Scenario::from_spec(spec, "noisy, delayed").unwrap_or_else(|e| panic!("{e}"));
    closed_loop_allocates_nothing(&s, 1000);
}

/// Every law over 6 s of `s` in closed loop allocates nothing; with
/// `gap_every` > 0 the law skips 30 states every `gap_every` ticks.
fn closed_loop_allocates_nothing(s: &Scenario, gap_every: u64) {
    for kind in ControllerKind::ALL {
        let mut plant = Plant::new(s);
        let mut ctrl = Controller::new(s, kind).unwrap_or_else(|e| panic!("{e}"));
        let mut during = 0;
        let mut steps = 0u64;
        // 6 s: force build-up, the motion, and the disturbance at 5 s.
        let mut tau = nalgebra::Vector2::zeros();
        for k in 0..6000u64 {
            let p = plant.sample();
            if gap_every == 0 || k % gap_every >= 30 || k < gap_every {
                let obs = observe(&p);
                let before = allocations();
                let out = ctrl.step(&obs);
                let safe = ctrl.safe_output();
                during += allocations() - before;
                steps += 1;
                assert_eq!(safe.tau, nalgebra::Vector2::zeros());
                tau = out.tau;
            }
            plant.step(tau);
        }
        if gap_every > 0 && kind != ControllerKind::None {
            assert_eq!(ctrl.disruptions(), 5, "{kind}: the gaps were not seen");
        }
        assert!(steps >= 5850);
        assert_eq!(during, 0, "{kind}: {during} allocations in {steps} ticks");
    }
    // The counter works: a Vec allocates.
    let before = allocations();
    let v: Vec<u8> = Vec::with_capacity(16);
    assert!(allocations() > before, "counting allocator is not active");
    drop(v);
}

/// A run with misses: recording a late tick (`misses.csv`'s fixed-size
/// array) allocates nothing, also once the array is full.
#[test]
fn recording_misses_allocates_nothing() {
    use controller::misses::{MissLog, MissRow};
    let mut log = MissLog::new(1000, 50_000);
    let before = allocations();
    for k in 0..5000u64 {
        let lateness_ns = 60_000 + k as i64;
        if log.is_late(lateness_ns) {
            log.record(MissRow {
                tick: k,
                planned_ns: k * 1_000_000,
                wake_ns: lateness_ns - 2_000,
                compute_ns: 1_500,
                lateness_ns,
                ..MissRow::default()
            });
        }
        std::hint::black_box(log.rows().last().map(MissRow::blamed));
    }
    assert_eq!(allocations() - before, 0);
    assert_eq!((log.rows().len(), log.dropped), (1000, 4000));
}
