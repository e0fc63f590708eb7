//! The keys for real surfaces: stiffness segments, the controller's own
//! model, the delayed-command device and the stiffness estimator. Each bad
//! value is refused with the key, the value and the rule, and the run does not
//! start; the shipped scenario files load.

use std::path::Path;

use shared::{Scenario, ScenarioError};

fn paper() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml"))
        .expect("paper.toml")
}

fn errors(extra_surface: &str, extra: &str) -> String {
    let text = paper().replacen(
        "friction_viscous = 0.0\n",
        &format!("friction_viscous = 0.0\n{extra_surface}"),
        1,
    ) + extra;
    match Scenario::parse(&text, "test") {
        Ok(_) => String::new(),
        Err(ScenarioError::Invalid { errors, .. }) => errors
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join("\n"),
        Err(e) => format!("{e}"),
    }
}

/// The errors of [`errors`] name each of `wanted`.
fn assert_refused(extra_surface: &str, extra: &str, wanted: &[&str]) {
    let e = errors(extra_surface, extra);
    for w in wanted {
        assert!(e.contains(w), "{e}");
    }
}

#[test]
fn shipped_scenarios_load() {
    for f in [
        "foam-plate",
        "tilted",
        "stiff-noisy",
        "hard-10khz",
        "delayed",
    ] {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../scenarios/{f}.toml"));
        let s = Scenario::load(&p).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!(s.name, f);
    }
}

#[test]
fn good_segments_model_and_delay_are_accepted() {
    let e = errors(
        "[[surface.segment]]\nfrom = -0.75\nstiffness = 5e4\n[[surface.segment]]\nfrom = -0.7\nstiffness = 1e3\ndamping = 2.0\n",
        "\n[device]\ncommand_delay_periods = 2\n[controller.model]\nsurface_normal = [0.0, 2.0]\n",
    );
    assert_eq!(e, "");
}

#[test]
fn segments_out_of_order_or_out_of_range_are_named() {
    assert_refused(
        "[[surface.segment]]\nfrom = -0.7\nstiffness = 5e4\n[[surface.segment]]\nfrom = -0.75\nstiffness = 2e6\ndamping = -1.0\n",
        "",
        &[
            "`surface.segment[1].from`: -0.75",
            "must be > surface.segment[0].from",
            "`surface.segment[1].stiffness`: 2000000",
            "`surface.segment[1].damping`: -1",
        ],
    );
    let many = "[[surface.segment]]\nfrom = 0.0\nstiffness = 1e4\n".repeat(9);
    assert_refused(
        &many,
        "",
        &["`surface.segment`: 9 entries (at most 8 segments)"],
    );
}

#[test]
fn a_stiff_segment_needs_its_substeps() {
    // 1e6 N/m is fine with 10 substeps at 1 kHz, but not with 1.
    let text = paper()
        .replacen("substeps = 10", "substeps = 1", 1)
        .replacen(
            "friction_viscous = 0.0\n",
            "friction_viscous = 0.0\n[[surface.segment]]\nfrom = -0.8\nstiffness = 1e6\n",
            1,
        );
    let e = Scenario::parse(&text, "test")
        .expect_err("refused")
        .to_string();
    assert!(e.contains("timing.substeps"), "{e}");
}

#[test]
fn device_delay_beyond_the_limit_is_named() {
    assert_refused(
        "",
        "\n[device]\ncommand_delay_periods = 17\n",
        &["`device.command_delay_periods`: 17 (must be between 0 and 16 periods)"],
    );
}

#[test]
fn a_bad_controller_model_is_named() {
    assert_refused(
        "",
        "\n[controller.model]\nsurface_normal = [0.0, 0.0]\n[controller.model.arm]\nm1 = -0.2\n",
        &[
            "`controller.model.surface_normal`",
            "`controller.model.arm.m1`: -0.2",
        ],
    );
}

#[test]
fn a_believed_surface_offset_is_an_unknown_key() {
    // The controller uses no surface offset, so the key does not exist: a
    // file that sets one is told so by name rather than silently ignored.
    assert_refused(
        "",
        "\n[controller.model]\nsurface_offset = 0.4\n",
        &["unknown field `surface_offset`", "surface_normal"],
    );
}

#[test]
fn a_time_constant_shorter_than_the_period_is_valid() {
    // The estimator clamps it to one period; a long-period scenario with the
    // default 0.1 s must stay valid.
    assert_eq!(
        errors("", "\n[controller.stiffness]\ntime_constant_s = 1e-5\n"),
        ""
    );
}

#[test]
fn bad_stiffness_estimator_keys_are_named() {
    assert_refused(
        "",
        "\n[controller.stiffness]\nmin = 1e5\nmax = 1e3\nreference_high = 10.0\ntime_constant_s = -1.0\n",
        &[
            "`controller.stiffness.max`: 1000 (must be >= controller.stiffness.min = 100000)",
            "`controller.stiffness.reference_high`: 10 (must be >= controller.stiffness.reference",
            "`controller.stiffness.time_constant_s`: -1",
        ],
    );
}
