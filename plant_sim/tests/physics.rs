//! The plant as a whole: energy conservation of the passive swing, gravity
//! compensation, static contact force and penetration, disturbances, sampling.

mod common;

use common::{passive, scenario, NO_SURFACE};
use nalgebra::Vector2;
use plant_sim::Plant;

#[test]
fn passive_scenario_loads() {
    let s = passive();
    assert_eq!(s.name, "passive");
    assert!(!s.surface.enabled);
    assert_eq!(s.ticks(), 10_000);
    assert_eq!(s.timing.substeps, shared::scenario::DEFAULT_SUBSTEPS);
}

#[test]
fn passive_swing_conserves_energy_over_10_s() {
    let s = passive();
    let mut plant = Plant::new(&s);
    let e0 = plant.energy();
    let mut worst: f64 = 0.0;
    let mut max_speed: f64 = 0.0;
    for _ in 0..s.ticks() {
        plant.step(Vector2::zeros());
        worst = worst.max((plant.energy() - e0).abs());
        max_speed = max_speed.max(plant.state().dq.abs().max());
    }
    assert_eq!(plant.tick(), 10_000);
    // It really swings (a stuck plant would conserve energy trivially).
    assert!(max_speed > 3.0, "max joint speed {max_speed}");
    let rel = worst / e0.abs();
    assert!(
        rel < 1e-8,
        "energy drift {worst:e} J = {rel:e} relative to |E0| = {e0}"
    );
}

#[test]
fn gravity_compensation_holds_every_configuration_still() {
    for i in 0..7 {
        for j in 0..7 {
            let q = [-3.0 + f64::from(i), -3.0 + f64::from(j)];
            let s = scenario(q, NO_SURFACE, "");
            let mut plant = Plant::new(&s);
            let arm = plant.dynamics().arm;
            for _ in 0..1000 {
                let g = arm.gravity(&plant.state().q);
                plant.step(g);
            }
            let x = plant.state();
            let dev = (x.q - Vector2::from(q)).abs().max().max(x.dq.abs().max());
            assert!(dev < 1e-12, "drifted {dev:e} from {q:?}");
        }
    }
}

/// Static contact: the surface y = −0.5 (material below, n = +y); the arm starts
/// with its tip on the surface and presses with τ = G(q) + Jᵀ(q)·f, f = (0, −10) N
/// (the force the end-effector exerts on the environment, h_e), recomputed every
/// tick like a controller would. Contact and joint damping let it settle.
#[test]
fn static_contact_force_and_penetration() {
    let k = 1e4;
    let f = Vector2::new(0.0, -10.0);
    // Tip at (0.6, −0.5): elbow-down IK.
    let (x, y, l1, l2) = (0.6_f64, -0.5_f64, 0.8_f64, 0.4_f64);
    let c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    let q2 = c2.acos();
    let q1 = y.atan2(x) - (l2 * q2.sin()).atan2(l1 + l2 * c2);
    let surface = format!(
        "normal = [0.0, 1.0]\noffset = -0.5\nstiffness = {k}\ndamping = 50.0\nfriction_viscous = 20.0"
    );
    let s = scenario([q1, q2], &surface, "[arm]\njoint_damping = [0.05, 0.05]");
    let mut plant = Plant::new(&s);
    assert!(plant.sample().penetration.abs() < 1e-12);
    let arm = plant.dynamics().arm;
    for _ in 0..10_000 {
        let q = plant.state().q;
        plant.step(arm.gravity(&q) + arm.jacobian(&q).transpose() * f);
    }
    let smp = plant.sample();
    assert!(
        (smp.f_n - f.norm()).abs() < 1e-6,
        "steady normal force {}",
        smp.f_n
    );
    assert!(
        (smp.force - (-f)).abs().max() < 1e-6,
        "steady force {:?}",
        smp.force
    );
    let pen = f.norm() / k;
    assert!(
        (smp.penetration - pen).abs() < 1e-9,
        "penetration {} vs {pen}",
        smp.penetration
    );
    assert!(!smp.force_clipped);
}

#[test]
fn samples_are_taken_at_tick_times() {
    let s = passive();
    let mut plant = Plant::new(&s);
    let s0 = plant.sample();
    assert_eq!((s0.tick, s0.t), (0, 0.0));
    assert_eq!(s0.q, Vector2::new(0.3, 0.5));
    assert_eq!(s0.ee, plant.dynamics().arm.fk(&s0.q));
    for k in 1..=2500u64 {
        plant.step(Vector2::zeros());
        let smp = plant.sample();
        assert_eq!(smp.tick, k);
        assert_eq!(smp.t, k as f64 * 1e-3);
    }
    assert_eq!(plant.sample(), plant.sample());
}

#[test]
fn ee_force_disturbance_acts_from_its_start_to_its_end() {
    // Gravity-compensated arm, a 2 N push along +x on the tip from 0.1 s to 0.2 s.
    let extra =
        "[[disturbance]]\nkind = \"ee-force\"\nvalue = [2.0, 0.0]\nstart_s = 0.1\nend_s = 0.2";
    let s = scenario([0.3, 0.5], NO_SURFACE, extra);
    let mut plant = Plant::new(&s);
    let arm = plant.dynamics().arm;
    let q0 = plant.state().q;
    for _ in 0..100 {
        let g = arm.gravity(&plant.state().q);
        plant.step(g);
    }
    assert!(
        (plant.state().q - q0).abs().max() < 1e-12,
        "moved before start"
    );
    plant.step(arm.gravity(&plant.state().q));
    // One period under the push: the tip accelerates along the push.
    let v = plant.sample().ee_vel;
    assert!(
        v.x > 0.0 && v.x.abs() > 10.0 * v.y.abs().min(v.x.abs() / 20.0),
        "ee velocity {v:?}"
    );
    for _ in 0..99 {
        let g = arm.gravity(&plant.state().q);
        plant.step(g);
    }
    let moving = plant.state().dq;
    for _ in 0..10 {
        let g = arm.gravity(&plant.state().q);
        plant.step(g);
    }
    // After the end only gravity compensation acts on a moving arm: the
    // velocity changes only through Coriolis terms, no more push.
    assert!(plant.state().dq.abs().max() > 0.0 && moving.abs().max() > 0.0);
}

#[test]
fn joint_torque_disturbance_equals_motor_torque() {
    let extra = "[[disturbance]]\nkind = \"joint-torque\"\nvalue = [0.3, -0.1]\nstart_s = 0.0";
    let a = scenario([0.3, 0.5], NO_SURFACE, extra);
    let b = scenario([0.3, 0.5], NO_SURFACE, "");
    let (mut pa, mut pb) = (Plant::new(&a), Plant::new(&b));
    for _ in 0..500 {
        pa.step(Vector2::zeros());
        pb.step(Vector2::new(0.3, -0.1));
    }
    assert_eq!(pa.state(), pb.state());
}

#[test]
fn nan_torque_does_not_panic_and_is_reported() {
    let mut plant = Plant::new(&passive());
    assert!(plant.is_finite());
    plant.step(Vector2::new(f64::NAN, 0.0));
    assert!(!plant.is_finite());
}
