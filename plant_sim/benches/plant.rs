//! Micro-benchmarks of the plant's hot path: one RK4 substep of the arm in
//! contact, and one control period (`Plant::step`, `timing.substeps` substeps
//! plus the sensor reading). Run with `cargo bench -p plant_sim`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::Vector2;
use plant_sim::Plant;
use shared::Scenario;

/// Tip pressing on the surface y = −0.5 with friction, noise and a disturbance:
/// the most expensive path through the model.
fn scenario() -> String {
    test_support::scenario::passive(
        test_support::scenario::ON_SURFACE_Q,
        "normal = [0.0, 1.0]\noffset = -0.5\nstiffness = 1e5\ndamping = 20.0\n\
         friction_coulomb = 0.3\nfriction_viscous = 1.0",
        "[sensor]\nnoise_std = 0.05\n\n\
         [[disturbance]]\nkind = \"ee-force\"\nvalue = [1.0, -0.5]\nstart_s = 0.0",
    )
}

fn bench(c: &mut Criterion) {
    let scenario = match Scenario::parse(&scenario(), "<bench>") {
        Ok(s) => s,
        Err(e) => panic!("bench scenario: {e}"),
    };
    let mut plant = Plant::new(&scenario);
    let arm = plant.dynamics().arm;
    let push = |p: &Plant| {
        let q = p.state().q;
        arm.gravity(&q) + arm.jacobian(&q).transpose() * Vector2::new(0.0, -10.0)
    };
    // Settle into contact first.
    for _ in 0..500 {
        let tau = push(&plant);
        plant.step(tau);
    }
    assert!(
        plant.sample().penetration > 0.0,
        "bench must run in contact"
    );
    let (x, tau, dt, t) = (plant.state(), push(&plant), plant.dt(), plant.time());
    let dynamics = plant.dynamics().clone();
    c.bench_function("rk4_substep_in_contact", |b| {
        b.iter(|| dynamics.rk4_step(black_box(t), black_box(dt), black_box(&x), black_box(&tau)))
    });
    let substeps = scenario.timing.substeps;
    c.bench_function(&format!("plant_step_{substeps}_substeps_in_contact"), |b| {
        b.iter(|| {
            plant.step(black_box(tau));
            black_box(plant.sample())
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
