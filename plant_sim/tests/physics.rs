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
    println!(
        "passive swing: |E0| = {:.6} J, max |E - E0| = {worst:.3e} J = {rel:.3e} relative, max speed {max_speed:.2} rad/s",
        e0.abs()
    );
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
    let surface = format!(
        "normal = [0.0, 1.0]\noffset = -0.5\nstiffness = {k}\ndamping = 50.0\nfriction_viscous = 20.0"
    );
    let s = scenario(
        common::on_surface(),
        &surface,
        "[arm]\njoint_damping = [0.05, 0.05]",
    );
    let mut plant = Plant::new(&s);
    assert!(plant.sample().penetration.abs() < 1e-12);
    common::press_for(&mut plant, f, 10_000);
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
    // Gravity-compensated arm, a 2 N push along +x on the tip on [0.1 s, 0.2 s).
    let extra =
        "[[disturbance]]\nkind = \"ee-force\"\nvalue = [2.0, 0.0]\nstart_s = 0.1\nend_s = 0.2";
    let s = scenario([0.3, 0.5], NO_SURFACE, extra);
    let mut plant = Plant::new(&s);
    let arm = plant.dynamics().arm;
    let hold = |p: &mut Plant| {
        let g = arm.gravity(&p.state().q);
        p.step(g);
    };
    let x0 = plant.state();
    for _ in 0..100 {
        hold(&mut plant);
    }
    assert_eq!(plant.state(), x0, "moved before the start");
    let ee0 = plant.sample().ee;
    for _ in 0..20 {
        hold(&mut plant);
    }
    // After 20 ms the tip moved as a free mass with the arm's end-effector mobility
    // J M⁻¹ Jᵀ under the push: d ≈ ½·J M⁻¹ Jᵀ F·t² (to first order in motion).
    let d = plant.sample().ee - ee0;
    let (j, m) = (arm.jacobian(&x0.q), arm.mass(&x0.q));
    let mobility = j * m.try_inverse().unwrap_or_default() * j.transpose();
    let expected = mobility * Vector2::new(2.0, 0.0) * (0.5 * 0.02 * 0.02);
    assert!(
        (d - expected).norm() < 0.01 * expected.norm(),
        "tip moved by {d:?}, expected {expected:?}"
    );
    for _ in 20..100 {
        hold(&mut plant);
    }
    // From t = 0.2 s on the push is gone: the arm evolves exactly like an
    // undisturbed plant started from the same state.
    let mut free = Plant::new(&scenario([0.3, 0.5], NO_SURFACE, ""));
    free.set_state(plant.state());
    for _ in 0..100 {
        hold(&mut plant);
        hold(&mut free);
    }
    assert_eq!(plant.state(), free.state());
}

#[test]
fn disturbance_edge_inside_a_substep_snaps_to_the_nearest_substep_boundary() {
    // RK4 step 0.1 ms. A start at 0.10007 s lies in the substep [0.1000, 0.1001)
    // past its midpoint, so the step acts from 0.1001 s: exactly like a start at
    // 0.1001 s, and not at all during the period that ends at 0.1 s.
    let run = |start: Option<f64>| {
        let extra = start.map_or(String::new(), |t| {
            format!("[[disturbance]]\nkind = \"joint-torque\"\nvalue = [0.5, 0.0]\nstart_s = {t}")
        });
        let mut plant = Plant::new(&scenario([0.3, 0.5], NO_SURFACE, &extra));
        let arm = plant.dynamics().arm;
        let mut states = Vec::new();
        for _ in 0..101 {
            let g = arm.gravity(&plant.state().q);
            plant.step(g);
            states.push(plant.state());
        }
        states
    };
    let (a, b, none) = (run(Some(0.10007)), run(Some(0.1001)), run(None));
    assert_eq!(a, b);
    assert_eq!(a[99], none[99]);
    assert_ne!(a[100], none[100]);
}

#[test]
fn schedule_is_active_on_half_open_interval() {
    use plant_sim::disturbance::Schedule;
    use shared::scenario::{Disturbance, DisturbanceKind};
    let d = |kind, value, start_s, end_s| Disturbance {
        kind,
        value,
        start_s,
        end_s,
    };
    let sch = Schedule::new(&[
        d(DisturbanceKind::EeForce, [1.0, 2.0], 1.0, Some(2.0)),
        d(DisturbanceKind::EeForce, [0.5, 0.0], 1.5, None),
        d(DisturbanceKind::JointTorque, [3.0, 4.0], 0.0, Some(1.0)),
    ]);
    assert_eq!(sch.at(0.999).ee_force, Vector2::zeros());
    assert_eq!(sch.at(0.999).joint_torque, Vector2::new(3.0, 4.0));
    assert_eq!(sch.at(1.0).ee_force, Vector2::new(1.0, 2.0));
    assert_eq!(sch.at(1.0).joint_torque, Vector2::zeros());
    assert_eq!(sch.at(1.7).ee_force, Vector2::new(1.5, 2.0));
    assert_eq!(sch.at(2.0).ee_force, Vector2::new(0.5, 0.0));
    assert_eq!(sch.at(1e9).ee_force, Vector2::new(0.5, 0.0));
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

/// Stability of the default step on stiff contact: without gravity and without
/// any damping the arm is thrown at an undamped surface and bounces; the total
/// energy (kinetic + spring) stays bounded through every impact, at the design
/// point 1e5 N/m and up to 1e6 N/m (the largest stiffness a scenario may ask
/// for). The energy error comes from the kink of the force at δ = 0, which an
/// RK4 step straddling it resolves to low order only; it shrinks with the step.
#[test]
fn undamped_bounces_stay_stable_at_default_substeps() {
    let run = |k: f64, substeps: u32| {
        let q = common::ik(0.6, -0.45);
        let surface = format!("normal = [0.0, 1.0]\noffset = -0.5\nstiffness = {k}");
        let mut s = scenario(q, &surface, "[arm]\ng = 0.0").spec().clone();
        // Tip velocity (0.2, −0.5) m/s: dq = J⁻¹·v.
        let arm = plant_sim::model::Arm::new(&s.arm);
        let j = arm.jacobian(&Vector2::from(q));
        let dq = j.try_inverse().unwrap_or_default() * Vector2::new(0.2, -0.5);
        s.initial.dq = [dq.x, dq.y];
        s.timing.substeps = substeps;
        let s = match shared::Scenario::from_spec(s, "<bounce>") {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        };
        let mut plant = Plant::new(&s);
        let e0 = plant.energy();
        let (mut worst, mut contact_ticks, mut impacts, mut was_in) = (0.0_f64, 0, 0, false);
        for _ in 0..5000 {
            plant.step(Vector2::zeros());
            let inside = plant.sample().penetration > 0.0;
            contact_ticks += u32::from(inside);
            impacts += u32::from(inside && !was_in);
            was_in = inside;
            worst = worst.max((plant.energy() - e0).abs());
        }
        let rel = worst / e0;
        println!("k = {k:e} N/m, {substeps} substeps: {impacts} impacts, {contact_ticks} ticks in contact, energy error {rel:.3e} relative");
        assert!(impacts >= 1 && contact_ticks > 0, "k = {k}: never touched");
        rel
    };
    for k in [1e4, 1e5, 1e6] {
        let (coarse, fine) = (run(k, 10), run(k, 40));
        assert!(
            coarse < 1e-2,
            "k = {k}: energy error {coarse:e} relative at the default step"
        );
        assert!(
            fine < coarse / 4.0,
            "k = {k}: error {fine:e} at 4x substeps vs {coarse:e}"
        );
    }
}
