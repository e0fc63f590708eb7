//! The `[safety]` table: its defaults, the values it refuses (each error
//! names the key, the value and the rule) and the ones it accepts, so that a
//! bad envelope is refused before anything starts.

use std::path::Path;

use shared::scenario::SafetySpec;
use shared::{Scenario, ScenarioError};

fn paper() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
    std::fs::read_to_string(path).expect("paper.toml")
}

/// paper.toml with `table` appended as its `[safety]`.
fn with_safety(table: &str) -> Result<Scenario, ScenarioError> {
    Scenario::parse(&format!("{}\n[safety]\n{table}\n", paper()), "test.toml")
}

#[test]
fn the_defaults_are_on_and_paper_toml_spells_them_out() {
    let d = SafetySpec::default();
    assert!(d.enabled);
    for x in [
        d.force_error_max_n,
        d.force_max_n,
        d.tracking_error_max_m,
        d.joint_speed_max_rad_s,
        d.saturation_max_s,
        d.hold_s,
    ] {
        assert!(x > 0.0, "{d:?}");
    }
    // paper.toml's [safety] table is commented out: the defaults, as written
    // there.
    let text = paper();
    let s = Scenario::parse(&text, "paper").expect("valid");
    assert_eq!(s.safety, d);
    let table: String = text
        .lines()
        .skip_while(|l| *l != "# [safety]")
        .take_while(|l| l.starts_with('#'))
        .filter_map(|l| l.strip_prefix("# "))
        .filter(|l| !l.starts_with(' ') && (l.starts_with('[') || l.contains(" = ")))
        .map(|l| format!("{}\n", l.split(" #").next().unwrap_or(l)))
        .collect();
    assert!(
        table.starts_with("[safety]\n"),
        "paper.toml has no commented [safety]:\n{table}"
    );
    let spelled: toml::Table = toml::from_str(&table).expect("the commented table parses");
    let spelled: SafetySpec = spelled["safety"]
        .clone()
        .try_into()
        .expect("a [safety] table");
    assert_eq!(
        spelled, d,
        "paper.toml's commented [safety] is not the defaults"
    );
    // Written out in full by `to_toml` (a run folder's scenario.toml).
    let again = Scenario::parse(&s.to_toml(), "again").expect("valid");
    assert_eq!(again.safety, d);
    assert!(s.to_toml().contains("[safety]"));
}

#[test]
fn every_bad_safety_value_is_refused_naming_the_key_and_the_rule() {
    let cases = [
        (
            "force_error_max_n = -1.0",
            "safety.force_error_max_n",
            "between 0 and",
        ),
        (
            "force_error_max_n = nan",
            "safety.force_error_max_n",
            "finite",
        ),
        ("force_max_n = 1e300", "safety.force_max_n", "between 0 and"),
        (
            "force_max_n = 5.0",
            "safety.force_max_n",
            "above controller.force_setpoint = 10 N",
        ),
        (
            "tracking_error_max_m = inf",
            "safety.tracking_error_max_m",
            "finite",
        ),
        (
            "tracking_error_max_m = 11.0",
            "safety.tracking_error_max_m",
            "between 0 and 10 m",
        ),
        (
            "joint_speed_max_rad_s = -0.5",
            "safety.joint_speed_max_rad_s",
            "between 0 and",
        ),
        (
            "saturation_max_s = -inf",
            "safety.saturation_max_s",
            "finite",
        ),
        (
            "saturation_max_s = 4000.0",
            "safety.saturation_max_s",
            "between 0 and 3600 s",
        ),
        (
            "force_error_growth_max = 1.0",
            "safety.force_error_growth_max",
            "0 (off) or above 1",
        ),
        (
            "force_error_growth_max = 2000.0",
            "safety.force_error_growth_max",
            "between 0 and 1000",
        ),
        (
            "force_error_rms_sustained_n = -1.0",
            "safety.force_error_rms_sustained_n",
            "between 0 and",
        ),
        (
            "force_error_rms_hold_s = 4000.0",
            "safety.force_error_rms_hold_s",
            "between 0 and 3600 s",
        ),
        (
            "force_error_growth_floor_n = 0.0",
            "safety.force_error_growth_floor_n",
            "above 0",
        ),
        (
            "force_error_growth_floor_n = nan",
            "safety.force_error_growth_floor_n",
            "finite",
        ),
        ("hold_s = -0.001", "safety.hold_s", "between 0 and 10 s"),
        ("hold_s = 11.0", "safety.hold_s", "between 0 and 10 s"),
        (
            "device_force_limit_n = -3.0",
            "safety.device_force_limit_n",
            "between 0 and",
        ),
        ("enabled = 1", "enabled", "bool"),
        (
            "force_error_max_n = \"30\"",
            "safety.force_error_max_n",
            "expected a number",
        ),
        ("hold = 0.01", "hold", "unknown field"),
    ];
    for (line, key, rule) in cases {
        let err = with_safety(line).expect_err(line).to_string();
        assert!(
            err.contains(key),
            "`{line}`: the error must name `{key}`:\n{err}"
        );
        assert!(
            err.contains(rule),
            "`{line}`: the error must say `{rule}`:\n{err}"
        );
    }
    // Every broken rule at once.
    let err = with_safety("hold_s = -1.0\nforce_max_n = -1.0\njoint_speed_max_rad_s = nan")
        .expect_err("three bad keys")
        .to_string();
    for key in [
        "safety.hold_s",
        "safety.force_max_n",
        "safety.joint_speed_max_rad_s",
    ] {
        assert!(err.contains(key), "{err}");
    }
}

#[test]
fn zero_turns_a_limit_off_and_any_envelope_within_the_ranges_is_accepted() {
    let off = "force_error_max_n = 0.0\nforce_max_n = 0.0\ntracking_error_max_m = 0.0\n\
               joint_speed_max_rad_s = 0.0\nsaturation_max_s = 0.0\nhold_s = 0.0\n\
               device_force_limit_n = 0.0";
    let s = with_safety(off).expect("every limit off is valid");
    assert_eq!(s.safety.force_max_n, 0.0);
    let s = with_safety("enabled = false").expect("valid");
    assert!(!s.safety.enabled);
    let s =
        with_safety("force_max_n = 10.5\nhold_s = 10.0\nsaturation_max_s = 3600.0").expect("valid");
    assert_eq!(s.safety.hold_s, 10.0);
}
