//! The contact law on its own: Kelvin–Voigt normal force that never pulls,
//! friction that opposes sliding, only in contact, for any surface direction.

use nalgebra::Vector2;
use plant_sim::contact::Surface;
use shared::scenario::SurfaceParams;

fn surface(normal: [f64; 2], offset: f64) -> Surface {
    Surface::new(&SurfaceParams {
        enabled: true,
        normal,
        offset,
        stiffness: 1e4,
        damping: 50.0,
        friction_coulomb: 0.4,
        friction_viscous: 2.0,
        friction_smoothing: 1e-2,
        max_initial_penetration: 0.005,
        segments: Vec::new(),
    })
}

#[test]
fn normal_force_is_kelvin_voigt_along_the_unit_normal() {
    // Unnormalised normal (3, 4) → n = (0.6, 0.8); surface 0.5 m from the origin.
    let s = surface([3.0, 4.0], 0.5);
    let n = Vector2::new(0.6, 0.8);
    let p = n * 0.498; // 2 mm inside
    let v = -n * 0.01; // moving further in at 1 cm/s
    let c = s.force(&p, &v);
    assert!((c.penetration - 0.002).abs() < 1e-15);
    let f_n = 1e4 * 0.002 + 50.0 * 0.01;
    assert!((c.normal - f_n).abs() < 1e-12, "{}", c.normal);
    assert!(
        (c.force - n * f_n).norm() < 1e-12,
        "no sliding, no friction: {:?}",
        c.force
    );
}

#[test]
fn normal_force_never_pulls() {
    let s = surface([0.0, 1.0], 0.0);
    // 1 mm inside but leaving at 1 m/s: k·δ + d·δ̇ = 10 − 50 < 0.
    let c = s.force(&Vector2::new(0.3, -0.001), &Vector2::new(0.0, 1.0));
    assert_eq!(c.normal, 0.0);
    assert_eq!(c.force, Vector2::zeros());
    assert!(c.penetration > 0.0);
}

#[test]
fn no_force_outside_or_without_surface() {
    let s = surface([0.0, 1.0], 0.0);
    let c = s.force(&Vector2::new(0.3, 0.001), &Vector2::new(1.0, -1.0));
    assert_eq!(c.force, Vector2::zeros());
    assert!((c.penetration + 0.001).abs() < 1e-15);
    let off = Surface {
        enabled: false,
        ..s
    };
    let c = off.force(&Vector2::new(0.3, -0.1), &Vector2::new(1.0, -1.0));
    assert_eq!((c.force, c.penetration), (Vector2::zeros(), 0.0));
}

#[test]
fn friction_opposes_sliding_and_is_bounded() {
    let s = surface([0.0, 1.0], 0.0);
    let p = Vector2::new(0.3, -0.001); // f_n = 10 N at rest along the normal
    for vx in [-1.0, -0.05, -0.001, 0.001, 0.05, 1.0] {
        let c = s.force(&p, &Vector2::new(vx, 0.0));
        assert!((c.normal - 10.0).abs() < 1e-12);
        // t = (−n_y, n_x) = (−1, 0): the tangential force is c.force.x.
        let ft = c.force.x;
        assert!(ft * vx < 0.0, "friction {ft} must oppose v = {vx}");
        let bound = 0.4 * 10.0 + 2.0 * vx.abs();
        assert!(ft.abs() <= bound + 1e-12, "{ft} > {bound}");
    }
    // Fast sliding: Coulomb saturated at μ·f_n, plus viscous.
    let c = s.force(&p, &Vector2::new(1.0, 0.0));
    assert!((c.force.x + (4.0 * (100.0_f64).tanh() + 2.0)).abs() < 1e-12);
    // At rest: no friction (no stiction in the smoothed law).
    assert_eq!(s.force(&p, &Vector2::zeros()).force.x, 0.0);
}

#[test]
fn spring_energy_is_half_k_delta_squared_inside_only() {
    let s = surface([0.0, 1.0], 0.0);
    assert!((s.spring_energy(&Vector2::new(0.0, -0.002)) - 0.5 * 1e4 * 4e-6).abs() < 1e-15);
    assert_eq!(s.spring_energy(&Vector2::new(0.0, 0.002)), 0.0);
}
