//! Scenario text for tests: one minimal valid scenario to build on
//! (`fixtures/at-rest-on-surface.toml`: the Table 1 arm with its tip at rest
//! on the surface y = −0.5, no law, no reference), so that a test writes only
//! the tables it is about.

/// The fixture's text, as written.
pub const AT_REST_ON_SURFACE: &str = include_str!("../fixtures/at-rest-on-surface.toml");

/// Joint angles of the fixture (`[initial] q`): the tip at (0.6, −0.5).
pub const ON_SURFACE_Q: [f64; 2] = [-1.2057477834621018, 1.8722147705570802];

/// A passive scenario's text: `[initial] q`, the body of `[surface]` as
/// written, the fixture's `[timing]`, `[trajectory]` (none) and
/// `[controller]` (none) tables, then `extra` (whole tables) as written.
pub fn passive(q: [f64; 2], surface: &str, extra: &str) -> String {
    let fixed = AT_REST_ON_SURFACE
        .find("[timing]")
        .map_or(AT_REST_ON_SURFACE, |i| &AT_REST_ON_SURFACE[i..]);
    format!(
        "[initial]\nq = [{}, {}]\n\n[surface]\n{surface}\n\n{fixed}\n{extra}\n",
        q[0], q[1]
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fixture_and_a_passive_scenario_on_it_are_valid() {
        let s = shared::Scenario::parse(AT_REST_ON_SURFACE, "<fixture>")
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.initial.q, ON_SURFACE_Q);
        let surface = "normal = [0.0, 1.0]\noffset = -0.5\nstiffness = 1e4";
        let text = passive(ON_SURFACE_Q, surface, "[sensor]\nnoise_std = 0.05\n");
        let p = shared::Scenario::parse(&text, "<passive>").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((p.initial.q, p.sensor.noise_std), (ON_SURFACE_Q, 0.05));
        assert_eq!(
            (p.timing.clone(), p.surface.clone()),
            (s.timing.clone(), s.surface.clone())
        );
    }
}
