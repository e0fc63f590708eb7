//! One control tick (both channels) of each law, on observations recorded from
//! a closed-loop run of `scenarios/paper.toml` (t = 0.5 … 1.5 s: force loop
//! active and the arm starting to move), replayed cyclically.
//!
//! Run: `cargo bench -p tests --bench controller` (it lives here because it
//! records its observations from the plant, which the controller crate does
//! not depend on).

use std::hint::black_box;

use controller::{Controller, Observation};
use criterion::{criterion_group, criterion_main, Criterion};
use plant_sim::Plant;
use shared::scenario::ControllerKind;
use shared::Scenario;
use tools::sim::observe;

fn recorded(s: &Scenario) -> Vec<Observation> {
    let mut plant = Plant::new(s);
    let mut c = match Controller::new(s, ControllerKind::FnnPid) {
        Ok(c) => c,
        Err(e) => panic!("{e}"),
    };
    let mut out = Vec::new();
    for k in 0..1500 {
        let p = plant.sample();
        let o = observe(&p);
        if k >= 500 {
            out.push(o);
        }
        plant.step(c.step(&o).tau);
    }
    out
}

fn ticks(cr: &mut Criterion) {
    let path = format!("{}/../scenarios/paper.toml", env!("CARGO_MANIFEST_DIR"));
    let s = match Scenario::load(&path) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    let obs = recorded(&s);
    let mut g = cr.benchmark_group("controller_tick");
    for kind in [
        ControllerKind::None,
        ControllerKind::Pid,
        ControllerKind::FuzzyPid,
        ControllerKind::FnnPid,
    ] {
        let mut c = match Controller::new(&s, kind) {
            Ok(c) => c,
            Err(e) => panic!("{e}"),
        };
        let mut i = 0usize;
        g.bench_function(kind.name(), |b| {
            b.iter(|| {
                let o = c.step(black_box(&obs[i]));
                i = (i + 1) % obs.len();
                black_box(o)
            })
        });
    }
    g.finish();
    let f = controller::law::fuzzy::FuzzyTuner::paper();
    cr.bench_function("fuzzy_infer", |b| {
        b.iter(|| f.infer(black_box(1.3), black_box(-0.7)))
    });
}

criterion_group!(benches, ticks);
criterion_main!(benches);
