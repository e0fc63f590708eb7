//! Scenario builders shared by the plant tests.
#![allow(dead_code)]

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
/// as written (each a full table body), everything else is fixed.
pub fn scenario(q: [f64; 2], surface: &str, extra: &str) -> Scenario {
    let text = format!(
        r#"
[initial]
q = [{}, {}]

[surface]
{surface}

[timing]
period_s = 0.001
duration_s = 10.0

[trajectory]
kind = "none"

[controller]
kind = "none"
torque_limit = 10.0

{extra}
"#,
        q[0], q[1]
    );
    match Scenario::parse(&text, "<test>") {
        Ok(s) => s,
        Err(e) => panic!("test scenario must be valid: {e}\n{text}"),
    }
}

/// A disabled surface.
pub const NO_SURFACE: &str = "enabled = false\nnormal = [0.0, 1.0]\noffset = -0.5\nstiffness = 1e4";
