//! Bit-exact reproducibility: the same scenario and seed give the same history
//! bit for bit; another seed gives other noise (and only other noise).

mod common;

use common::scenario;
use nalgebra::Vector2;
use plant_sim::{Plant, PlantSample};

/// Pressing contact with friction, a disturbance and sensor noise: every part of
/// the model is exercised.
fn noisy(seed: u64) -> shared::Scenario {
    let surface = "normal = [0.0, 1.0]\noffset = -0.5\nstiffness = 1e5\ndamping = 20.0\nfriction_coulomb = 0.3\nfriction_viscous = 1.0";
    let extra = format!(
        "[sensor]\nnoise_std = 0.05\nseed = {seed}\n\n[[disturbance]]\nkind = \"ee-force\"\nvalue = [1.0, -0.5]\nstart_s = 0.25\nend_s = 0.4"
    );
    scenario(common::on_surface(), surface, &extra)
}

/// Runs 1000 ticks under a torque that depends on the measured force (as a
/// controller's would), and returns every sample as raw bits.
fn history(s: &shared::Scenario) -> Vec<Vec<u64>> {
    let mut plant = Plant::new(s);
    let arm = plant.dynamics().arm;
    let mut out = Vec::new();
    for _ in 0..1000 {
        let smp = plant.sample();
        out.push(bits(&smp));
        let q = smp.q;
        let push = Vector2::new(0.5, -8.0 - 0.1 * smp.f_n);
        plant.step(arm.gravity(&q) + arm.jacobian(&q).transpose() * push);
    }
    out
}

/// A plant with its tip at rest on the surface y = −0.5 of stiffness 1e4
/// N/m: `surface` adds keys to that table, `extra` whole sections.
fn on_the_surface(surface: &str, extra: &str) -> Plant {
    let table = format!("normal = [0.0, 1.0]\noffset = -0.5\nstiffness = 1e4{surface}");
    Plant::new(&scenario(common::on_surface(), &table, extra))
}

fn bits(s: &PlantSample) -> Vec<u64> {
    let mut v = vec![
        s.tick,
        s.t.to_bits(),
        s.f_n.to_bits(),
        s.penetration.to_bits(),
        u64::from(s.force_clipped),
    ];
    for x in [s.q, s.dq, s.ee, s.ee_vel, s.force] {
        v.push(x.x.to_bits());
        v.push(x.y.to_bits());
    }
    v
}

#[test]
fn same_seed_gives_identical_history_bit_for_bit() {
    let s = noisy(7);
    let a = history(&s);
    let b = history(&s);
    assert_eq!(a.len(), 1000);
    assert_eq!(a, b);
    // The run really was in contact (so the comparison covers the contact path).
    let mut plant = Plant::new(&s);
    let mut touched = 0;
    for _ in 0..1000 {
        common::press(&mut plant, Vector2::new(0.0, -8.0));
        touched += usize::from(plant.sample().penetration > 0.0);
    }
    assert!(touched > 900, "in contact for only {touched} ticks");
}

#[test]
fn different_seed_gives_different_noise() {
    let (a, b) = (Plant::new(&noisy(7)), Plant::new(&noisy(8)));
    // Same true state at tick 0, different readings.
    assert_eq!(a.sample().q, b.sample().q);
    assert_ne!(a.sample().force, b.sample().force);
    assert_ne!(history(&noisy(7)), history(&noisy(8)));
}

#[test]
fn noise_is_drawn_once_per_sample_and_has_the_configured_spread() {
    // Free arm, no contact: the reading is pure noise. 20 000 draws per axis.
    let s = scenario(
        [0.3, 0.5],
        common::NO_SURFACE,
        "[sensor]\nnoise_std = 0.5\nseed = 3",
    );
    let mut plant = Plant::new(&s);
    let arm = plant.dynamics().arm;
    let (mut sum, mut sq) = (Vector2::zeros(), Vector2::zeros());
    let n = 20_000;
    for _ in 0..n {
        let f = plant.sample().force;
        sum += f;
        sq += f.component_mul(&f);
        plant.step(arm.gravity(&plant.state().q));
    }
    let mean = sum / f64::from(n);
    let std = (sq / f64::from(n) - mean.component_mul(&mean)).map(f64::sqrt);
    assert!(mean.abs().max() < 0.02, "mean {mean:?}");
    assert!(
        (std - Vector2::new(0.5, 0.5)).abs().max() < 0.02,
        "std {std:?}"
    );
    // A fresh plant with the same seed repeats the first reading exactly.
    assert_eq!(Plant::new(&s).sample().force, Plant::new(&s).sample().force);
}

#[test]
fn noiseless_reading_equals_true_contact_force() {
    let mut plant = on_the_surface("", "");
    for _ in 0..200 {
        common::press(&mut plant, Vector2::new(0.0, -5.0));
        let smp = plant.sample();
        let truth = plant.dynamics().contact(&plant.state());
        assert_eq!(smp.force, truth.force);
        assert_eq!(smp.f_n, truth.force.y);
    }
}

#[test]
fn reading_is_clipped_to_the_sensor_range() {
    let mut plant = on_the_surface("\ndamping = 30.0", "[sensor]\nrange = 5.0");
    common::press_for(&mut plant, Vector2::new(0.0, -8.0), 3000);
    let smp = plant.sample();
    assert!(smp.force_clipped);
    assert_eq!(smp.f_n, 5.0);
    assert!((plant.dynamics().contact(&plant.state()).normal - 8.0).abs() < 1e-3);
}
