//! Behaviour of the `Controller`: saturation, anti-windup, the `none` law,
//! the safe output, non-finite inputs, bit-exact determinism, and that the
//! three laws differ only in their gains.

use controller::{Controller, Observation};
use nalgebra::Vector2;
use plant_sim::Plant;
use shared::scenario::ControllerKind;
use shared::Scenario;

fn paper() -> Scenario {
    let path = format!("{}/../scenarios/paper.toml", env!("CARGO_MANIFEST_DIR"));
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn obs_of(p: &plant_sim::PlantSample) -> Observation {
    Observation {
        tick: p.tick,
        t: p.t,
        q: p.q,
        dq: p.dq,
        f_n: p.f_n,
        applied_age: None,
    }
}

/// An observation of the arm at rest in its initial pose, no contact force.
fn hovering(s: &Scenario, t: f64) -> Observation {
    Observation {
        tick: 0,
        t,
        q: Vector2::from(s.initial.q),
        dq: Vector2::zeros(),
        f_n: 0.0,
        applied_age: None,
    }
}

#[test]
fn torque_is_saturated_and_integrators_hold_while_saturated() {
    let mut spec = paper().spec().clone();
    spec.controller.torque_limit = 0.5; // less than gravity needs
    let s = Scenario::from_spec(spec, "weak").unwrap_or_else(|e| panic!("{e}"));
    for kind in [
        ControllerKind::Pid,
        ControllerKind::FuzzyPid,
        ControllerKind::FnnPid,
    ] {
        let mut c = Controller::new(&s, kind).unwrap_or_else(|e| panic!("{e}"));
        let o = c.step(&hovering(&s, 0.0));
        assert!(o.saturated, "{kind}");
        assert!(o.tau.iter().all(|t| t.abs() <= 0.5));
        // The same observation again: with no integration, the same torque.
        let d0 = c.force_shift();
        for k in 1..200 {
            let o2 = c.step(&Observation {
                tick: k,
                ..hovering(&s, 0.0)
            });
            assert!(o2.saturated);
            assert_eq!(o2.tau, o.tau, "{kind}: integrator wound up at tick {k}");
        }
        // δ's integral part did not grow either (only its P part is present).
        assert!((c.force_shift() - d0).abs() < 1e-3, "{kind}");
    }
}

#[test]
fn without_anti_windup_the_integrators_wind_up() {
    let mut spec = paper().spec().clone();
    spec.controller.torque_limit = 1e6;
    spec.controller.anti_windup = false;
    let s = Scenario::from_spec(spec, "free").unwrap_or_else(|e| panic!("{e}"));
    let mut c = Controller::new(&s, ControllerKind::Pid).unwrap_or_else(|e| panic!("{e}"));
    let a = c.step(&hovering(&s, 0.0)).tau;
    let mut b = a;
    for k in 1..100 {
        b = c
            .step(&Observation {
                tick: k,
                ..hovering(&s, 0.0)
            })
            .tau;
    }
    assert_ne!(a, b, "the force integral must move the reference");
}

#[test]
fn none_law_and_safe_output_give_zero_torque() {
    let s = paper();
    let mut c = Controller::new(&s, ControllerKind::None).unwrap_or_else(|e| panic!("{e}"));
    let o = c.step(&hovering(&s, 2.5));
    assert_eq!(o.tau, Vector2::zeros());
    assert_eq!(o.x_ref, c.trajectory().sample(2.5).p);
    let mut c = Controller::new(&s, ControllerKind::FnnPid).unwrap_or_else(|e| panic!("{e}"));
    let o = c.step(&hovering(&s, 0.0));
    assert_ne!(o.tau, Vector2::zeros());
    let safe = c.safe_output();
    assert_eq!(safe.tau, Vector2::zeros());
    assert_eq!(safe.x_cmd, o.x_cmd);
    assert_eq!(safe.gains, o.gains);
}

#[test]
fn non_finite_observation_gives_zero_torque_and_keeps_state() {
    let s = paper();
    let mut a = Controller::new(&s, ControllerKind::FnnPid).unwrap_or_else(|e| panic!("{e}"));
    let mut b = a.clone();
    let good = hovering(&s, 0.0);
    a.step(&good);
    b.step(&good);
    let bad = Observation {
        f_n: f64::NAN,
        ..good
    };
    assert_eq!(a.step(&bad).tau, Vector2::zeros());
    let bad = Observation {
        q: Vector2::new(f64::INFINITY, 0.0),
        ..good
    };
    assert_eq!(a.step(&bad).tau, Vector2::zeros());
    // The bad ticks changed nothing: both controllers answer alike.
    assert_eq!(a.step(&good), b.step(&good));
}

#[test]
fn closed_loop_is_bit_for_bit_deterministic() {
    let mut spec = paper().spec().clone();
    spec.sensor.noise_std = 0.02;
    spec.timing.duration_s = 1.5;
    let s = Scenario::from_spec(spec, "noisy").unwrap_or_else(|e| panic!("{e}"));
    let run = |kind| {
        let mut plant = Plant::new(&s);
        let mut c = Controller::new(&s, kind).unwrap_or_else(|e| panic!("{e}"));
        let mut taus = Vec::new();
        for _ in 0..s.ticks() {
            let o = c.step(&obs_of(&plant.sample()));
            taus.push([o.tau.x.to_bits(), o.tau.y.to_bits()]);
            plant.step(o.tau);
        }
        taus
    };
    for kind in [
        ControllerKind::Pid,
        ControllerKind::FuzzyPid,
        ControllerKind::FnnPid,
    ] {
        assert_eq!(run(kind), run(kind), "{kind}");
    }
}

#[test]
fn laws_differ_only_in_their_gains() {
    let s = paper();
    let obs = hovering(&s, 0.0);
    let mut pid = Controller::new(&s, ControllerKind::Pid).unwrap_or_else(|e| panic!("{e}"));
    let o = pid.step(&obs);
    let c = &s.controller;
    assert_eq!(o.gains.position, c.position.base());
    assert_eq!(o.gains.position_normal, c.position.base());
    assert_eq!(o.gains.force, c.force.base());
    for kind in [ControllerKind::FuzzyPid, ControllerKind::FnnPid] {
        let mut other = Controller::new(&s, kind).unwrap_or_else(|e| panic!("{e}"));
        let p = other.step(&obs);
        // Same references and same structure: x_cmd differs only through δ's
        // gains, along the normal.
        assert_eq!(p.x_ref, o.x_ref);
        assert_eq!(p.f_ref, o.f_ref);
        assert_eq!((p.x_cmd - o.x_cmd).x, 0.0);
        for g in 0..3 {
            assert!(
                p.gains.force[g] >= c.force.gain_min[g] && p.gains.force[g] <= c.force.gain_max[g]
            );
            assert!(
                p.gains.position[g] >= c.position.gain_min[g]
                    && p.gains.position[g] <= c.position.gain_max[g]
            );
        }
    }
}

#[test]
fn force_shift_never_exceeds_the_bound() {
    let mut spec = paper().spec().clone();
    spec.surface.stiffness = 100.0; // 10 N would need 100 mm
    let s = Scenario::from_spec(spec, "soft").unwrap_or_else(|e| panic!("{e}"));
    let mut plant = Plant::new(&s);
    let mut c = Controller::new(&s, ControllerKind::FnnPid).unwrap_or_else(|e| panic!("{e}"));
    for _ in 0..3000 {
        let o = c.step(&obs_of(&plant.sample()));
        assert!(c.force_shift().abs() <= s.controller.force_bound + 1e-15);
        assert!((o.x_ref - o.x_cmd).norm() <= s.controller.force_bound + 1e-12);
        plant.step(o.tau);
    }
    assert_eq!(c.force_shift(), s.controller.force_bound);
}
