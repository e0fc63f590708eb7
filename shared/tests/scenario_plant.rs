//! Validation of the plant's scenario sections (arm, initial, surface, sensor,
//! disturbance, timing): every bad value is refused before anything runs, with
//! an error that names the key, the value and the rule.

use shared::scenario::{ArmParams, FieldError, ScenarioSpec, DEFAULT_SUBSTEPS};
use shared::{Scenario, ScenarioError};

/// A valid scenario: tip of the Table 1 arm at rest on the surface y = −0.5
/// (the fixture every test scenario builds on; `shared` cannot depend on
/// `test_support`, so it reads the file itself).
const BASE: &str = include_str!("../../tests/support/fixtures/at-rest-on-surface.toml");

/// BASE with `key = value` replaced or added in `[table]`.
fn with(table: &str, key: &str, value: &str) -> String {
    let mut out = String::new();
    let mut in_table = false;
    let mut done = false;
    for line in BASE.lines() {
        if line.starts_with('[') {
            if in_table && !done {
                out.push_str(&format!("{key} = {value}\n"));
                done = true;
            }
            in_table = line == format!("[{table}]");
        }
        if in_table && line.split('=').next().map(str::trim) == Some(key) {
            out.push_str(&format!("{key} = {value}\n"));
            done = true;
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    if !done {
        if !in_table {
            out.push_str(&format!("[{table}]\n"));
        }
        out.push_str(&format!("{key} = {value}\n"));
    }
    out
}

fn errors(text: &str) -> Vec<FieldError> {
    match Scenario::parse(text, "<test>") {
        Err(ScenarioError::Invalid { errors, .. }) => errors,
        Err(e) => panic!("expected invalid values, got: {e}"),
        Ok(_) => panic!("expected invalid values, the scenario was accepted:\n{text}"),
    }
}

/// The message of the parse error (a key unknown or missing) `text` gives;
/// `what` names the case on failure.
fn parse_error(text: &str, what: &str) -> String {
    match Scenario::parse(text, "<test>") {
        Err(ScenarioError::Parse { message, .. }) => message,
        other => panic!("expected a parse error for {what}, got {other:?}"),
    }
}

/// Exactly one broken rule, on `key`, showing `value`, whose rule mentions `rule`.
fn assert_one(text: &str, key: &str, value: &str, rule: &str) {
    let e = errors(text);
    assert_eq!(e.len(), 1, "expected one error, got {e:?}");
    let e = &e[0];
    assert_eq!(e.key, key, "{e}");
    assert!(
        e.value.contains(value),
        "{key}: value `{}` should show `{value}`",
        e.value
    );
    assert!(
        e.rule.contains(rule),
        "{key}: rule `{}` should say `{rule}`",
        e.rule
    );
    let shown = e.to_string();
    assert!(
        shown.contains(key) && shown.contains(&e.value) && shown.contains(&e.rule),
        "{shown}"
    );
}

#[test]
fn base_scenario_is_valid_and_defaults_are_table_1() {
    let s = match Scenario::parse(BASE, "<base>") {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    assert_eq!(s.arm, ArmParams::default());
    let a = &s.arm;
    assert_eq!((a.m1, a.m2, a.l1, a.l2), (0.1, 0.1, 0.8, 0.4));
    assert_eq!((a.p1, a.p2, a.i1, a.i2), (0.4, 0.2, 0.064, 0.016));
    assert_eq!(s.timing.substeps, DEFAULT_SUBSTEPS);
    assert!(s.surface.enabled);
    assert_eq!(s.surface.friction_smoothing, 1e-2);
    assert!(s.disturbances.is_empty());
}

#[test]
fn passive_scenario_file_loads() {
    let path = format!("{}/../scenarios/passive.toml", env!("CARGO_MANIFEST_DIR"));
    let s = match Scenario::load(&path) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    assert!(!s.surface.enabled);
    assert_eq!(s.initial.q, [0.3, 0.5]);
    assert_eq!(s.initial.dq, [0.0, 0.0]);
    assert_eq!(s.ticks(), 10_000);
    // And it round-trips through its own TOML.
    match Scenario::parse(&s.to_toml(), "<round trip>") {
        Ok(back) => assert_eq!(back, s),
        Err(e) => panic!("{e}"),
    }
}

/// One bad `[table] key = value` each: refused with exactly one error,
/// on `table.key`, showing the value and saying the rule.
#[test]
fn a_bad_value_is_refused_alone_naming_the_key_the_value_and_the_rule() {
    for (table, key, value, shown, rule) in [
        ("arm", "m1", "-0.1", "-0.1", "must be > 0 kg"),
        ("arm", "p2", "0.5", "0.5", "must be <= arm.l2"),
        ("arm", "g", "inf", "inf", "finite"),
        ("surface", "stiffness", "nan", "NaN", "finite"),
        ("surface", "normal", "[0.0, 0.0]", "[0.0, 0.0]", "non-zero"),
        (
            "timing",
            "period_s",
            "0.0",
            "0",
            "must be between 0.000001 and 1 s",
        ),
        ("timing", "substeps", "0", "0", "between 1 and 10000"),
        ("sensor", "noise_std", "-1.0", "-1", "between 0 and 100"),
        ("sensor", "range", "0.0", "0", "between 0.001 and 100000"),
    ] {
        assert_one(
            &with(table, key, value),
            &format!("{table}.{key}"),
            shown,
            rule,
        );
    }
}

#[test]
fn nan_in_an_array_names_the_element() {
    assert_one(
        &with("initial", "dq", "[0.0, nan]"),
        "initial.dq[1]",
        "NaN",
        "finite",
    );
}

#[test]
fn unreachable_surface_is_refused() {
    // Lines at distance 1.2 m = l1 + l2 or more cannot be touched (below) or
    // would hold the whole workspace inside the material (above).
    let text = with("surface", "offset", "-1.25");
    let e = errors(&text);
    assert_eq!(e[0].key, "surface.offset");
    assert_eq!(e[0].value, "-1.25");
    assert!(
        e[0].rule.contains("cannot reach") && e[0].rule.contains("1.2 m"),
        "{}",
        e[0]
    );
    let e = errors(&with("surface", "offset", "1.3"));
    assert!(e.iter().any(|e| e.key == "surface.offset"), "{e:?}");
}

#[test]
fn initial_state_too_deep_in_the_surface_is_refused() {
    // Tip 1 cm below the surface y = −0.5 (offset −0.49), allowed 5 mm.
    let text = with("surface", "offset", "-0.49");
    assert_one(
        &text,
        "initial.q",
        "0.0100 m inside",
        "surface.max_initial_penetration = 0.005 m",
    );
    // Allowed once the limit is raised.
    assert!(Scenario::parse(
        &with("surface", "max_initial_penetration", "0.02")
            .replace("offset = -0.5", "offset = -0.49"),
        "<t>"
    )
    .is_ok());
}

#[test]
fn unknown_key_is_refused_naming_the_key() {
    for (table, key) in [
        ("surface", "stifness"),
        ("arm", "mass1"),
        ("timing", "substep"),
        ("sensor", "sigma"),
    ] {
        let message = parse_error(&with(table, key, "1.0"), &format!("`{table}.{key}`"));
        assert!(
            message.contains(&format!("unknown field `{key}`")),
            "{message}"
        );
        assert!(message.contains("expected one of"), "{message}");
    }
    let message = parse_error(&format!("{BASE}\n[surfaces]\nx = 1\n"), "[surfaces]");
    assert!(message.contains("surfaces"), "{message}");
}

#[test]
fn missing_required_key_is_refused_naming_it() {
    let message = parse_error(&BASE.replace("stiffness = 1e4\n", ""), "no stiffness");
    assert!(message.contains("stiffness"), "{message}");
}

#[test]
fn singular_inertia_matrix_is_refused() {
    let text = with("arm", "i2", "0.0").replace("[arm]\n", "[arm]\np2 = 0.0\n");
    assert_one(&text, "arm.i2", "0", "arm.i2 + arm.m2·arm.p2² must be > 0");
    // Point masses with link 1's at the joint: a·b = c², singular at θ2 = 0.
    let text = with("arm", "i1", "0.0").replace("[arm]\n", "[arm]\ni2 = 0.0\np1 = 0.0\n");
    assert_one(&text, "arm.i1", "0", "positive definite");
}

#[test]
fn too_few_substeps_for_a_stiff_surface_are_refused_with_the_number_needed() {
    // k = 1e6 N/m, smallest tip mass 0.1025 kg: ω ≈ 3123 rad/s. One substep of
    // 1 ms gives ω·dt ≈ 3.1 > 2.5; 2 substeps would do.
    let text = with("surface", "stiffness", "1e6")
        .replace("duration_s = 10.0", "duration_s = 10.0\nsubsteps = 1");
    assert_one(&text, "timing.substeps", "1", "use timing.substeps >= 2");
    // A strongly damped contact is stiff too: d/m ≈ 9.8e4 1/s.
    let text = with("surface", "damping", "1e4");
    assert_one(&text, "timing.substeps", "10", "use timing.substeps >= 40");
    // The default substeps hold for the whole stiffness range up to 1e6 N/m.
    assert!(Scenario::parse(&with("surface", "stiffness", "1e6"), "<t>").is_ok());
}

#[test]
fn disturbance_rules() {
    let d = |body: &str| format!("{BASE}\n[[disturbance]]\n{body}\n");
    assert_one(
        &d("kind = \"ee-force\"\nvalue = [1.0, 0.0]\nstart_s = 5.0\nend_s = 4.0"),
        "disturbance[0].end_s",
        "4",
        "must be > start_s",
    );
    assert_one(
        &d("kind = \"joint-torque\"\nvalue = [1.0, 0.0]\nstart_s = -1.0"),
        "disturbance[0].start_s",
        "-1",
        "must be >= 0",
    );
    assert_one(
        &d("kind = \"ee-force\"\nvalue = [1.0, 0.0]\nstart_s = 11.0"),
        "disturbance[0].start_s",
        "11",
        "timing.duration_s",
    );
    let message = parse_error(
        &d("kind = \"push\"\nvalue = [1.0, 0.0]\nstart_s = 1.0"),
        "kind push",
    );
    assert!(message.contains("push"), "{message}");
}

#[test]
fn every_broken_rule_is_reported_at_once() {
    let text = with("arm", "m2", "-1.0").replace("period_s = 0.001", "period_s = 0.0");
    let text = text.replace("stiffness = 1e4", "stiffness = -5.0");
    let keys: Vec<String> = errors(&text).into_iter().map(|e| e.key).collect();
    for k in ["arm.m2", "timing.period_s", "surface.stiffness"] {
        assert!(keys.iter().any(|x| x == k), "{k} missing from {keys:?}");
    }
}

#[test]
fn spec_validation_matches_parse() {
    let spec: ScenarioSpec = match toml::from_str(BASE) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    assert!(spec.validate().is_ok());
    let mut bad = spec.clone();
    bad.timing.substeps = 0;
    assert!(Scenario::from_spec(bad, "<spec>").is_err());
}
