//! The arm model against independent computations: symmetry and positive
//! definiteness of M, M as the Hessian of a separately written kinetic energy,
//! the Jacobian and J̇q̇ as derivatives of forward kinematics, G as the gradient
//! of the potential energy, and the Lagrange equations themselves.

use arm::Arm;
use nalgebra::{Matrix2, Vector2};
use scenario::ArmParams;

fn arm() -> Arm {
    Arm::new(&ArmParams::default())
}

/// Grid of configurations covering every quadrant of both joints.
fn grid() -> Vec<Vector2<f64>> {
    let mut v = Vec::new();
    for i in 0..13 {
        for j in 0..13 {
            let q1 = -3.1 + 6.2 * f64::from(i) / 12.0;
            let q2 = -3.1 + 6.2 * f64::from(j) / 12.0;
            v.push(Vector2::new(q1, q2));
        }
    }
    v
}

/// The gradient of `f` at `x` by central differences of step `h`.
fn gradient(f: impl Fn([f64; 2]) -> f64, x: [f64; 2], h: f64) -> Vector2<f64> {
    Vector2::from([0, 1].map(|c| {
        let (mut xp, mut xm) = (x, x);
        xp[c] += h;
        xm[c] -= h;
        (f(xp) - f(xm)) / (2.0 * h)
    }))
}

/// Kinetic energy written from scratch: centre-of-mass velocities by hand
/// (θ1 from +x, θ2 relative), translational plus rotational terms.
fn kinetic_energy_independent(p: &ArmParams, q: [f64; 2], dq: [f64; 2]) -> f64 {
    let (t1, t2) = (q[0], q[0] + q[1]);
    let (w1, w2) = (dq[0], dq[0] + dq[1]);
    // Centre of mass 1 at p1·(cos t1, sin t1).
    let v1 = [-p.p1 * t1.sin() * w1, p.p1 * t1.cos() * w1];
    // Centre of mass 2 at l1·(cos t1, sin t1) + p2·(cos t2, sin t2).
    let v2 = [
        -p.l1 * t1.sin() * w1 - p.p2 * t2.sin() * w2,
        p.l1 * t1.cos() * w1 + p.p2 * t2.cos() * w2,
    ];
    0.5 * p.m1 * (v1[0] * v1[0] + v1[1] * v1[1])
        + 0.5 * p.m2 * (v2[0] * v2[0] + v2[1] * v2[1])
        + 0.5 * p.i1 * w1 * w1
        + 0.5 * p.i2 * w2 * w2
}

fn potential_energy_independent(p: &ArmParams, q: [f64; 2]) -> f64 {
    let y1 = p.p1 * q[0].sin();
    let y2 = p.l1 * q[0].sin() + p.p2 * (q[0] + q[1]).sin();
    p.g * (p.m1 * y1 + p.m2 * y2)
}

#[test]
fn mass_matrix_is_symmetric_positive_definite_on_grid() {
    let a = arm();
    for q in grid() {
        let m = a.mass(&q);
        assert_eq!(m.m12, m.m21, "M not symmetric at {q:?}");
        assert!(
            m.m11 > 0.0 && m.determinant() > 0.0,
            "M not positive definite at {q:?}: {m}"
        );
        let eig = m.symmetric_eigenvalues();
        assert!(
            eig.min() > 1e-4,
            "smallest eigenvalue {} at {q:?}",
            eig.min()
        );
    }
}

#[test]
fn mass_matrix_equals_hessian_of_independent_kinetic_energy() {
    let p = ArmParams::default();
    let a = arm();
    // The energy is quadratic in q̇, so a central second difference is exact up
    // to rounding; h = 1e-2 keeps rounding ~1e-12.
    let h = 1e-2;
    for q in grid() {
        let qq = [q.x, q.y];
        let ke = |d: [f64; 2]| kinetic_energy_independent(&p, qq, d);
        // Row i: the gradient of ∂T/∂q̇_i (at q̇ = 0; any q̇ would do).
        let row = |i: usize| gradient(|d| gradient(ke, d, h)[i], [0.0; 2], h);
        let (r0, r1) = (row(0), row(1));
        let hess = Matrix2::new(r0[0], r0[1], r1[0], r1[1]);
        let err = (hess - a.mass(&q)).abs().max();
        assert!(err < 1e-9, "Hessian differs from M by {err:e} at {q:?}");
        // And the energies themselves agree.
        let dq = Vector2::new(0.7, -1.3);
        let d = (a.kinetic_energy(&q, &dq) - ke([0.7, -1.3])).abs();
        assert!(d < 1e-12, "kinetic energy differs by {d:e} at {q:?}");
    }
}

#[test]
fn jacobian_equals_finite_differences_of_fk() {
    let a = arm();
    let h = 1e-6;
    for q in grid() {
        let j = a.jacobian(&q);
        for c in 0..2 {
            let mut e = Vector2::zeros();
            e[c] = h;
            let col = (a.fk(&(q + e)) - a.fk(&(q - e))) / (2.0 * h);
            let err = (col - j.column(c)).abs().max();
            assert!(err < 1e-8, "J column {c} off by {err:e} at {q:?}");
        }
    }
}

#[test]
fn jdot_qdot_equals_time_derivative_of_ee_velocity() {
    let a = arm();
    let dq = Vector2::new(1.1, -0.6);
    let h = 1e-6;
    for q in grid() {
        // Along q(t) = q + t·dq (q̈ = 0): d/dt (J q̇) = J̇ q̇.
        let num =
            (a.ee_velocity(&(q + dq * h), &dq) - a.ee_velocity(&(q - dq * h), &dq)) / (2.0 * h);
        let err = (num - a.jdot_qdot(&q, &dq)).abs().max();
        assert!(err < 1e-7, "J̇q̇ off by {err:e} at {q:?}");
    }
}

#[test]
fn fk_matches_scenario_tip() {
    let p = ArmParams::default();
    let a = arm();
    for q in grid() {
        let t = p.tip([q.x, q.y]);
        assert!((a.fk(&q) - Vector2::from(t)).abs().max() < 1e-15);
    }
}

#[test]
fn gravity_is_gradient_of_independent_potential_energy() {
    let p = ArmParams::default();
    let a = arm();
    let h = 1e-6;
    for q in grid() {
        let g = gradient(|q| potential_energy_independent(&p, q), [q.x, q.y], h);
        for c in 0..2 {
            assert!((g[c] - a.gravity(&q)[c]).abs() < 1e-8, "G[{c}] at {q:?}");
        }
        let d = a.potential_energy(&q) - potential_energy_independent(&p, [q.x, q.y]);
        assert!(d.abs() < 1e-14);
    }
}

/// The Lagrange equations d/dt ∂L/∂q̇ − ∂L/∂q = τ checked numerically along a
/// trajectory q(t) = q0 + q̇0·t + ½ q̈0·t²: this pins C(q, q̇) independently of
/// the closed form in the model (errata 3 and 4 of the paper).
#[test]
fn coriolis_satisfies_lagrange_equations() {
    let p = ArmParams::default();
    let a = arm();
    let lag = |q: [f64; 2], dq: [f64; 2]| {
        kinetic_energy_independent(&p, q, dq) - potential_energy_independent(&p, q)
    };
    let h = 1e-5;
    let dq0 = Vector2::new(0.9, -1.7);
    let ddq0 = Vector2::new(-0.4, 2.2);
    for q0 in grid() {
        let at = |t: f64| (q0 + dq0 * t + ddq0 * (0.5 * t * t), dq0 + ddq0 * t);
        // ∂L/∂q̇ by central differences, at time t.
        let dl_ddq = |t: f64| {
            let (q, dq) = at(t);
            gradient(|dq| lag([q.x, q.y], dq), [dq.x, dq.y], h)
        };
        let ddt = (dl_ddq(h) - dl_ddq(-h)) / (2.0 * h);
        // ∂L/∂q at t = 0.
        let dl_dq = gradient(|q| lag(q, [dq0.x, dq0.y]), [q0.x, q0.y], h);
        let tau_lagrange = ddt - dl_dq;
        let tau_model = a.mass(&q0) * ddq0 + a.coriolis(&q0, &dq0) + a.gravity(&q0);
        let err = (tau_lagrange - tau_model).abs().max();
        assert!(err < 1e-4, "Lagrange residual {err:e} at {q0:?}");
    }
}

#[test]
fn forward_dynamics_inverts_inverse_dynamics() {
    let a = Arm::new(&ArmParams {
        joint_damping: [0.05, 0.02],
        ..ArmParams::default()
    });
    let dq = Vector2::new(0.3, -2.0);
    let ddq = Vector2::new(1.5, -0.5);
    for q in grid() {
        let tau = a.mass(&q) * ddq + a.coriolis(&q, &dq) + a.gravity(&q) + a.damping(&dq);
        let back = a.forward_dynamics(&q, &dq, &tau);
        assert!((back - ddq).abs().max() < 1e-10, "at {q:?}: {back:?}");
    }
}
