//! Scenario builders shared by the plant tests.
#![allow(dead_code)]

use nalgebra::Vector2;
use plant_sim::Plant;
use shared::Scenario;

/// Path of a file in the repository's `scenarios/` folder.
pub fn scenario_path(name: &str) -> String {
    format!("{}/../scenarios/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// The shipped passive scenario.
pub fn passive() -> Scenario {
    match Scenario::load(scenario_path("passive.toml")) {
        Ok(s) => s,
        Err(e) => panic!("passive.toml must load: {e}"),
    }
}

/// A scenario from TOML sections: `initial`, `surface` and `extra` are inserted
/// as written (each a full table body), everything else is fixed
/// ([`test_support::scenario::passive`]).
pub fn scenario(q: [f64; 2], surface: &str, extra: &str) -> Scenario {
    let text = test_support::scenario::passive(q, surface, extra);
    match Scenario::parse(&text, "<test>") {
        Ok(s) => s,
        Err(e) => panic!("test scenario must be valid: {e}\n{text}"),
    }
}

/// A disabled surface.
pub const NO_SURFACE: &str = "enabled = false\nnormal = [0.0, 1.0]\noffset = -0.5\nstiffness = 1e4";

/// Joint angles (elbow-down solution) that put the tip of the Table 1 arm at
/// `(x, y)`.
pub fn ik(x: f64, y: f64) -> [f64; 2] {
    let (l1, l2) = (0.8_f64, 0.4_f64);
    let c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    let q2 = c2.acos();
    let q1 = y.atan2(x) - (l2 * q2.sin()).atan2(l1 + l2 * c2);
    [q1, q2]
}

/// On the surface y = −0.5 used by the contact tests (tip at (0.6, −0.5)).
pub fn on_surface() -> [f64; 2] {
    ik(0.6, -0.5)
}

/// One period with gravity compensated and the tip pushing with force `f`
/// (N, world frame): `τ = G(q) + Jᵀ(q)·f` at the period's start.
pub fn press(plant: &mut Plant, f: Vector2<f64>) {
    let arm = plant.dynamics().arm;
    let q = plant.state().q;
    plant.step(arm.gravity(&q) + arm.jacobian(&q).transpose() * f);
}

/// [`press`] for `periods` periods in a row.
pub fn press_for(plant: &mut Plant, f: Vector2<f64>, periods: u32) {
    for _ in 0..periods {
        press(plant, f);
    }
}
