//! Every fixed-length array of the scenario file refuses one element too many
//! (it used to be cut to its length silently: `initial.q = [1.0, 2.0, 3.0]`
//! ran as `[1.0, 2.0]`) and one too few, with an error that names the key and
//! the length allowed. The table of keys is checked against the document: an
//! array added to the scenario without a row here fails the test.

use std::path::Path;

use shared::{Scenario, ScenarioError};
use toml::Value;

/// Every fixed-length array of the scenario and its length.
const ARRAYS: &[(&str, usize)] = &[
    ("arm.joint_damping", 2),
    ("initial.q", 2),
    ("initial.dq", 2),
    ("surface.normal", 2),
    ("disturbance[0].value", 2),
    ("trajectory.start", 2),
    ("trajectory.end", 2),
    ("controller.position.fuzzy_scale", 3),
    ("controller.position.nn_rate", 3),
    ("controller.position.nn_scale", 2),
    ("controller.position.gain_min", 3),
    ("controller.position.gain_max", 3),
    ("controller.force.fuzzy_scale", 3),
    ("controller.force.nn_rate", 3),
    ("controller.force.nn_scale", 2),
    ("controller.force.gain_min", 3),
    ("controller.force.gain_max", 3),
    ("controller.rbf.weights", 6),
    ("controller.rbf.widths", 6),
    ("controller.rbf.centres", 6),
    ("controller.model.arm.joint_damping", 2),
    ("controller.model.surface_normal", 2),
];

/// The paper scenario with every optional array present: a disturbance and
/// the controller's own model (arm and surface normal).
fn full_doc() -> toml::Table {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
    let scenario = Scenario::load(path).expect("paper.toml is valid");
    let mut doc: toml::Table = toml::from_str(&scenario.to_toml()).expect("to_toml parses");
    let extra: toml::Table = toml::from_str(
        "[[disturbance]]\nkind = \"ee-force\"\nvalue = [0.0, -2.0]\nstart_s = 5.0\n\
         [model]\nsurface_normal = [0.0, 1.0]\n[model.arm]\njoint_damping = [0.0, 0.0]\n",
    )
    .expect("extra");
    doc.insert("disturbance".into(), extra["disturbance"].clone());
    let controller = doc["controller"].as_table_mut().expect("controller");
    controller.insert("model".into(), extra["model"].clone());
    let text = toml::to_string(&doc).expect("serializes");
    Scenario::parse(&text, "full").expect("the full document is valid");
    doc
}

/// The value at a key of [`ARRAYS`] (`a.b`, `disturbance[0].value`).
fn at<'a>(doc: &'a mut toml::Table, key: &str) -> &'a mut Value {
    let mut parts = key.split('.');
    let first = parts.next().expect("key");
    let mut v = match first.split_once('[') {
        Some((name, i)) => {
            let i: usize = i.trim_end_matches(']').parse().expect("index");
            &mut doc.get_mut(name).expect(name).as_array_mut().expect(name)[i]
        }
        None => doc.get_mut(first).expect(first),
    };
    for p in parts {
        v = v.as_table_mut().expect(p).get_mut(p).expect(p);
    }
    v
}

/// Every array of numbers (or of arrays of numbers) in `v`, with its key.
fn arrays_in(prefix: &str, v: &Value, out: &mut Vec<String>) {
    match v {
        Value::Table(t) => {
            for (k, x) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                arrays_in(&key, x, out);
            }
        }
        // An array of tables (`[[disturbance]]`): look inside each.
        Value::Array(a) if a.iter().all(Value::is_table) && !a.is_empty() => {
            for (i, x) in a.iter().enumerate() {
                arrays_in(&format!("{prefix}[{i}]"), x, out);
            }
        }
        Value::Array(_) => out.push(prefix.to_string()),
        _ => {}
    }
}

/// The parse error of `doc`, or why there is none.
fn error_of(doc: &toml::Table) -> String {
    let text = toml::to_string(doc).expect("serializes");
    match Scenario::parse(&text, "test") {
        Ok(_) => "accepted (no error)".to_string(),
        Err(ScenarioError::Parse { message, .. }) => message,
        Err(e) => format!("not a parse error: {e}"),
    }
}

#[test]
fn the_table_lists_every_fixed_length_array_of_the_scenario() {
    let mut found = Vec::new();
    arrays_in("", &Value::Table(full_doc()), &mut found);
    let listed: Vec<&str> = ARRAYS.iter().map(|(k, _)| *k).collect();
    for key in &found {
        assert!(
            listed.contains(&key.as_str()),
            "`{key}` is an array of the scenario but not in ARRAYS"
        );
    }
    for key in listed {
        assert!(
            found.iter().any(|f| f == key),
            "`{key}` is in ARRAYS but not in the document"
        );
    }
}

#[test]
fn one_element_too_many_is_refused_and_names_the_key() {
    for &(key, len) in ARRAYS {
        let mut doc = full_doc();
        let arr = at(&mut doc, key).as_array_mut().expect(key);
        assert_eq!(arr.len(), len, "`{key}` in the document");
        let last = arr[len - 1].clone();
        arr.push(last);
        let e = error_of(&doc);
        assert!(
            e.contains(&format!(
                "invalid length {}, expected an array of length {len}",
                len + 1
            )) && e.contains(&format!("in `{key}`")),
            "`{key}` with {} elements: the error must name the key and the length {len}:\n{e}",
            len + 1
        );
    }
}

#[test]
fn one_element_too_few_is_refused_and_names_the_key() {
    for &(key, len) in ARRAYS {
        let mut doc = full_doc();
        at(&mut doc, key).as_array_mut().expect(key).pop();
        let e = error_of(&doc);
        assert!(
            e.contains(&format!(
                "invalid length {}, expected an array of length {len}",
                len - 1
            )) && e.contains(&format!("in `{key}`")),
            "`{key}` with {} elements:\n{e}",
            len - 1
        );
    }
}

#[test]
fn a_row_of_the_rbf_centres_has_exactly_three_inputs() {
    for row in [0, 5] {
        for extra in [true, false] {
            let mut doc = full_doc();
            let rows = at(&mut doc, "controller.rbf.centres")
                .as_array_mut()
                .expect("centres");
            let r = rows[row].as_array_mut().expect("row");
            let got = if extra {
                r.push(Value::Float(0.0));
                4
            } else {
                r.pop();
                2
            };
            let e = error_of(&doc);
            assert!(
                e.contains(&format!(
                    "invalid length {got}, expected an array of length 3"
                )) && e.contains("in `controller.rbf.centres"),
                "row {row} with {got} inputs:\n{e}"
            );
        }
    }
}

#[test]
fn the_shipped_scenarios_still_load() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut n = 0;
    for f in std::fs::read_dir(&dir).expect("scenarios/").flatten() {
        if f.path().extension().is_some_and(|x| x == "toml") {
            Scenario::load(f.path()).unwrap_or_else(|e| panic!("{}: {e}", f.path().display()));
            n += 1;
        }
    }
    assert!(n > 0);
}
