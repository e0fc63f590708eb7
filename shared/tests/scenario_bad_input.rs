//! Bad scenario files are refused with an error that names the key and the
//! rule — for every field of the file — and the parser never panics.
//!
//! The sweeps start from `scenarios/paper.toml` with every optional field
//! written out (defaults filled in, one disturbance, `runtime.cpu`, …), walk
//! every leaf of that document and break it in turn: out of range (±1e300, a
//! negative or an overflowing integer), NaN and ±inf, the wrong type, removed,
//! next to an unknown key. Then whole files: empty, binary garbage, a huge
//! file. The property tests feed the parser arbitrary text, arbitrary byte
//! edits of a valid file and arbitrary numbers in arbitrary leaves.

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use shared::scenario::MAX_SCENARIO_BYTES;
use shared::{Scenario, ScenarioError};
use toml::Value;

fn paper_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml")
}

/// The paper scenario with every optional field present.
fn full_doc() -> toml::Table {
    let scenario = Scenario::load(paper_path()).expect("paper.toml is valid");
    let mut doc: toml::Table = toml::from_str(&scenario.to_toml()).expect("to_toml parses");
    let rt = doc
        .entry("runtime")
        .or_insert_with(|| Value::Table(toml::Table::new()))
        .as_table_mut()
        .expect("runtime is a table");
    rt.insert("cpu".into(), Value::Integer(0));
    rt.insert("release_offset_ns".into(), Value::Integer(200_000));
    rt.insert("deadline_ns".into(), Value::Integer(900_000));
    rt.insert("cpu_latency_us".into(), Value::Integer(0));
    let dist: toml::Table =
        toml::from_str("kind = \"ee-force\"\nvalue = [0.0, -2.0]\nstart_s = 5.0\nend_s = 6.0\n")
            .expect("disturbance");
    doc.insert("disturbance".into(), Value::Array(vec![Value::Table(dist)]));
    let text = toml::to_string(&doc).expect("serializes");
    Scenario::parse(&text, "full").expect("the full document is valid");
    doc
}

/// Asserts `msg` names no Rust type (`expected u8`): a user writes TOML.
fn says_no_rust_type(msg: &str, case: &str) {
    for t in [
        "u8", "u16", "u32", "u64", "usize", "i32", "i64", "f32", "f64",
    ] {
        let bare = format!("expected {t}");
        let at_end = msg.ends_with(&bare) || msg.contains(&format!("{bare}\n"));
        assert!(
            !at_end,
            "{case}: the error names the Rust type `{t}`:\n{msg}"
        );
    }
}

/// One step of a path into the document.
#[derive(Clone, Debug)]
enum Step {
    Key(String),
    Index(usize),
}

/// A leaf (number, string, bool) and its path.
#[derive(Clone, Debug)]
struct Leaf {
    path: Vec<Step>,
    value: Value,
}

impl Leaf {
    /// The key as the validator names it: `a.b[1]`, `disturbance[0].value[1]`.
    fn key(&self) -> String {
        let mut s = String::new();
        for step in &self.path {
            match step {
                Step::Key(k) if s.is_empty() => s.push_str(k),
                Step::Key(k) => {
                    s.push('.');
                    s.push_str(k);
                }
                Step::Index(i) => s.push_str(&format!("[{i}]")),
            }
        }
        s
    }

    /// The last table key on the path (what a parse error shows).
    fn field(&self) -> &str {
        self.path
            .iter()
            .rev()
            .find_map(|s| match s {
                Step::Key(k) => Some(k.as_str()),
                Step::Index(_) => None,
            })
            .unwrap_or("")
    }
}

fn leaves(v: &Value, path: &mut Vec<Step>, out: &mut Vec<Leaf>) {
    match v {
        Value::Table(t) => {
            for (k, x) in t {
                path.push(Step::Key(k.clone()));
                leaves(x, path, out);
                path.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(Step::Index(i));
                leaves(x, path, out);
                path.pop();
            }
        }
        other => out.push(Leaf {
            path: path.clone(),
            value: other.clone(),
        }),
    }
}

fn all_leaves(doc: &toml::Table) -> Vec<Leaf> {
    let mut out = Vec::new();
    leaves(&Value::Table(doc.clone()), &mut Vec::new(), &mut out);
    out
}

fn slot<'a>(doc: &'a mut toml::Table, path: &[Step]) -> &'a mut Value {
    let (first, rest) = path.split_first().expect("non-empty path");
    let Step::Key(k) = first else {
        panic!("paths start with a key")
    };
    let mut v = doc.get_mut(k).expect("key exists");
    for step in rest {
        v = match step {
            Step::Key(k) => v.get_mut(k.as_str()).expect("key exists"),
            Step::Index(i) => v.get_mut(*i).expect("index exists"),
        };
    }
    v
}

/// The document with the leaf at `path` set to `value`, as TOML text.
fn with(doc: &toml::Table, path: &[Step], value: Value) -> String {
    let mut d = doc.clone();
    *slot(&mut d, path) = value;
    toml::to_string(&d).expect("serializes")
}

/// The document with the entry at `path` removed from its table.
fn without(doc: &toml::Table, path: &[Step]) -> Option<String> {
    let (last, parent) = path.split_last()?;
    let Step::Key(k) = last else { return None };
    let mut d = doc.clone();
    let table = if parent.is_empty() {
        &mut d
    } else {
        slot(&mut d, parent).as_table_mut()?
    };
    table.remove(k);
    Some(toml::to_string(&d).expect("serializes"))
}

fn parse_err(text: &str) -> Option<ScenarioError> {
    Scenario::parse(text, "test.toml").err()
}

/// The error `text` must be refused with; `case` says what it is on failure.
fn refused(text: &str, case: std::fmt::Arguments) -> ScenarioError {
    parse_err(text).unwrap_or_else(|| panic!("{case} was accepted"))
}

/// Keys that accept any finite number (their meaning has no bound), with
/// the direction in which they are unbounded.
fn unbounded(key: &str, positive: bool) -> bool {
    let any = key.starts_with("controller.rbf.weights")
        || key.starts_with("controller.rbf.centres")
        || key.starts_with("surface.normal");
    let upward = key == "trajectory.t_end_s"
        || key.starts_with("disturbance[0].end_s")
        || key.starts_with("controller.rbf.widths");
    any || (positive && upward)
}

#[test]
fn every_float_field_refuses_nan_and_infinity_naming_the_key() {
    let doc = full_doc();
    let mut checked = 0;
    for leaf in all_leaves(&doc).iter().filter(|l| l.value.is_float()) {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let text = with(&doc, &leaf.path, Value::Float(bad));
            let err = refused(&text, format_args!("`{}` = {bad}", leaf.key()));
            let msg = err.to_string();
            assert!(
                matches!(err, ScenarioError::Invalid { .. }),
                "`{}` = {bad}: {msg}",
                leaf.key()
            );
            assert!(
                msg.contains(&format!("`{}`", leaf.key())) && msg.contains("finite"),
                "`{}` = {bad}: the error must name the key and the rule:\n{msg}",
                leaf.key()
            );
            checked += 1;
        }
    }
    assert!(checked > 150, "only {checked} cases: the sweep lost fields");
}

#[test]
fn every_float_field_refuses_out_of_range_values_naming_the_key() {
    let doc = full_doc();
    let mut refused = 0;
    let mut accepted = Vec::new();
    for leaf in all_leaves(&doc).iter().filter(|l| l.value.is_float()) {
        for bad in [1e300, -1e300] {
            let key = leaf.key();
            let text = with(&doc, &leaf.path, Value::Float(bad));
            match parse_err(&text) {
                None => {
                    if !unbounded(&key, bad > 0.0) {
                        accepted.push(format!("{key} = {bad:e}"));
                    }
                }
                Some(err) => {
                    let msg = err.to_string();
                    // The error names the key itself, or, for a value that
                    // breaks a rule between keys, the key of that rule.
                    let array = key.rsplit_once('[').map_or(key.as_str(), |(a, _)| a);
                    let named = msg.contains(&format!("`{key}`"))
                        || msg.contains(&format!("`{array}`"))
                        || msg.contains("`initial.q`")
                        || (key.starts_with("arm.") && msg.contains("invalid value for `"));
                    assert!(
                        named,
                        "`{key}` = {bad}: the error must name the key:\n{msg}"
                    );
                    assert!(
                        msg.contains("must"),
                        "`{key}` = {bad}: the error must state the rule:\n{msg}"
                    );
                    refused += 1;
                }
            }
        }
    }
    assert!(
        accepted.is_empty(),
        "out-of-range values accepted: {accepted:#?}"
    );
    assert!(refused > 100, "only {refused} refusals");
}

#[test]
fn every_integer_field_refuses_negative_and_overflowing_values_naming_the_key() {
    let doc = full_doc();
    for leaf in all_leaves(&doc).iter().filter(|l| l.value.is_integer()) {
        let key = leaf.key();
        let text = with(&doc, &leaf.path, Value::Integer(-1));
        let msg = refused(&text, format_args!("`{key}` = -1")).to_string();
        assert!(
            msg.contains(leaf.field()),
            "`{key}` = -1: the error must name the key:\n{msg}"
        );
        says_no_rust_type(&msg, &format!("`{key}` = -1"));
        let text = with(&doc, &leaf.path, Value::Integer(i64::MAX));
        match parse_err(&text) {
            None => assert_eq!(key, "sensor.seed", "`{key}` = i64::MAX was accepted"),
            Some(e) => {
                let msg = e.to_string();
                assert!(
                    msg.contains(leaf.field()),
                    "`{key}` = i64::MAX: the error must name the key:\n{msg}"
                );
                says_no_rust_type(&msg, &format!("`{key}` = i64::MAX"));
            }
        }
    }
}

#[test]
fn every_field_refuses_the_wrong_type_naming_the_key() {
    let doc = full_doc();
    for leaf in all_leaves(&doc) {
        let wrong = match leaf.value {
            Value::String(_) => Value::Integer(7),
            Value::Boolean(_) => Value::String("yes".into()),
            _ => Value::String("ten".into()),
        };
        let key = leaf.key();
        // `name` and `description` are free text: an integer is still wrong.
        let text = with(&doc, &leaf.path, wrong.clone());
        let err = refused(&text, format_args!("`{key}` = {wrong}"));
        let msg = err.to_string();
        assert!(matches!(err, ScenarioError::Parse { .. }), "`{key}`: {msg}");
        assert!(
            msg.contains(leaf.field())
                && (msg.contains("invalid") || msg.contains("wanted") || msg.contains("expected")),
            "`{key}` = {wrong}: the error must name the key and say what is wrong:\n{msg}"
        );
        says_no_rust_type(&msg, &format!("`{key}` = {wrong}"));
    }
}

#[test]
fn every_unknown_key_is_refused_by_name() {
    let doc = full_doc();
    let mut tables: Vec<Vec<Step>> = vec![Vec::new()];
    for leaf in all_leaves(&doc) {
        for n in 1..leaf.path.len() {
            let p = leaf.path[..n].to_vec();
            let is_table = {
                let mut d = doc.clone();
                slot(&mut d, &p).is_table()
            };
            if is_table
                && !tables.iter().any(|t| {
                    t.len() == p.len()
                        && t.iter()
                            .zip(&p)
                            .all(|(a, b)| format!("{a:?}") == format!("{b:?}"))
                })
            {
                tables.push(p);
            }
        }
    }
    assert!(tables.len() >= 10, "tables found: {}", tables.len());
    for t in &tables {
        let mut d = doc.clone();
        let table = if t.is_empty() {
            &mut d
        } else {
            slot(&mut d, t).as_table_mut().expect("table")
        };
        table.insert("stifness".into(), Value::Float(1.0));
        let text = toml::to_string(&d).expect("serializes");
        let msg = refused(&text, format_args!("an unknown key in {t:?}")).to_string();
        assert!(
            msg.contains("unknown field `stifness`"),
            "unknown key in {t:?}: the error must name it:\n{msg}"
        );
    }
}

#[test]
fn every_missing_field_is_refused_by_name_or_takes_its_documented_default() {
    let doc = full_doc();
    let mut required = Vec::new();
    let mut fields: Vec<Leaf> = Vec::new();
    for mut leaf in all_leaves(&doc) {
        // An array is removed as a whole.
        while matches!(leaf.path.last(), Some(Step::Index(_))) {
            leaf.path.pop();
        }
        if !leaf.path.is_empty() && !fields.iter().any(|f| f.key() == leaf.key()) {
            fields.push(leaf);
        }
    }
    for leaf in fields {
        let Some(text) = without(&doc, &leaf.path) else {
            continue;
        };
        match parse_err(&text) {
            None => {}
            Some(ScenarioError::Parse { message, .. }) => {
                assert!(
                    message.contains(&format!("missing field `{}`", leaf.field())),
                    "`{}` removed: the error must name it:\n{message}",
                    leaf.key()
                );
                required.push(leaf.key());
            }
            // A default that breaks a rule with the rest of the file is
            // reported like any invalid value.
            Some(e @ ScenarioError::Invalid { .. }) => {
                assert!(e.to_string().contains("invalid value for `"), "{e}");
            }
            Some(e) => panic!("`{}` removed: unexpected error {e}", leaf.key()),
        }
    }
    for key in [
        "initial.q",
        "surface.normal",
        "surface.offset",
        "surface.stiffness",
        "timing.period_s",
        "timing.duration_s",
        "trajectory.kind",
        "controller.kind",
        "controller.torque_limit",
    ] {
        assert!(
            required.iter().any(|k| k.starts_with(key)),
            "`{key}` must be required; required: {required:?}"
        );
    }
    // Whole sections.
    for section in ["initial", "surface", "timing", "trajectory", "controller"] {
        let mut d = doc.clone();
        d.remove(section);
        let text = toml::to_string(&d).unwrap();
        let msg = refused(&text, format_args!("[{section}] removed")).to_string();
        assert!(msg.contains(&format!("missing field `{section}`")), "{msg}");
    }
}

#[test]
fn several_broken_rules_are_all_reported_at_once() {
    let doc = full_doc();
    let mut d = doc.clone();
    d["arm"]["m1"] = Value::Float(-1.0);
    d["timing"]["substeps"] = Value::Integer(0);
    d["runtime"]["priority"] = Value::Integer(0);
    let text = toml::to_string(&d).unwrap();
    let msg = refused(&text, format_args!("three broken rules")).to_string();
    for key in ["`arm.m1`", "`timing.substeps`", "`runtime.priority`"] {
        assert!(msg.contains(key), "missing {key}:\n{msg}");
    }
    assert!(msg.contains("3 invalid value(s)"), "{msg}");
}

#[test]
fn empty_garbage_and_huge_files_are_refused_clearly() {
    let dir = tempfile_dir();
    let write = |name: &str, bytes: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };

    let empty = write("empty.toml", b"");
    let msg = Scenario::load(&empty).unwrap_err().to_string();
    assert!(
        msg.contains("empty.toml") && msg.contains("missing field"),
        "{msg}"
    );

    let blank = write("blank.toml", b"\n  \n# only a comment\n");
    let msg = Scenario::load(&blank).unwrap_err().to_string();
    assert!(msg.contains("missing field"), "{msg}");

    let mut garbage = Vec::new();
    let mut x = 0x1234_5678u32;
    for _ in 0..4096 {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        garbage.push((x >> 24) as u8);
    }
    let bin = write("garbage.bin", &garbage);
    let err = Scenario::load(&bin).unwrap_err();
    assert!(matches!(err, ScenarioError::NotText { .. }), "{err}");
    assert!(err.to_string().contains("not UTF-8"), "{err}");

    let text_garbage = write("garbage.toml", "ÿ€\u{0}[[[ = = 3\n\"\"\"".as_bytes());
    let err = Scenario::load(&text_garbage).unwrap_err();
    assert!(matches!(err, ScenarioError::Parse { .. }), "{err}");
    assert!(err.to_string().contains("garbage.toml"), "{err}");

    let mut huge = std::fs::read(paper_path()).unwrap();
    huge.resize(MAX_SCENARIO_BYTES as usize + 1, b'#');
    let big = write("huge.toml", &huge);
    let err = Scenario::load(&big).unwrap_err();
    assert!(matches!(err, ScenarioError::TooLarge { .. }), "{err}");
    assert!(err.to_string().contains("at most 1048576 bytes"), "{err}");

    let missing = dir.join("nope.toml");
    let err = Scenario::load(&missing).unwrap_err();
    assert!(matches!(err, ScenarioError::Io { .. }), "{err}");
    assert!(err.to_string().contains("nope.toml"), "{err}");

    let err = Scenario::load(&dir).unwrap_err();
    assert!(
        err.to_string().contains("cannot read"),
        "a directory: {err}"
    );

    let deep = write(
        "deep.toml",
        format!("x = {}1{}\n", "[".repeat(100_000), "]".repeat(100_000)).as_bytes(),
    );
    // Deep nesting must not overflow the stack.
    assert!(Scenario::load(&deep).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

fn tempfile_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("fnnpid-badinput-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A number for a leaf: finite, huge, tiny, negative, NaN or infinite.
fn any_number() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>(),
        -1e3..1e3f64,
        Just(0.0),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::MIN_POSITIVE),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,400}") {
        let _ = Scenario::parse(&text, "fuzz");
    }

    #[test]
    fn byte_edits_of_a_valid_file_never_panic(
        at in 0usize..6000,
        len in 0usize..40,
        insert in proptest::collection::vec(any::<u8>(), 0..40),
    ) {
        let mut bytes = std::fs::read(paper_path()).unwrap();
        let at = at.min(bytes.len());
        let end = (at + len).min(bytes.len());
        bytes.splice(at..end, insert);
        if let Ok(text) = String::from_utf8(bytes) {
            let _ = Scenario::parse(&text, "fuzz");
        }
    }

    #[test]
    fn arbitrary_numbers_in_arbitrary_fields_never_panic_and_stay_validated(
        picks in proptest::collection::vec((any::<prop::sample::Index>(), any_number()), 1..6),
        ints in proptest::collection::vec((any::<prop::sample::Index>(), any::<i64>()), 0..3),
    ) {
        let doc = full_doc();
        let all = all_leaves(&doc);
        let floats: Vec<&Leaf> = all.iter().filter(|l| l.value.is_float()).collect();
        let integers: Vec<&Leaf> = all.iter().filter(|l| l.value.is_integer()).collect();
        let mut d = doc.clone();
        for (i, x) in &picks {
            *slot(&mut d, &i.get(&floats).path) = Value::Float(*x);
        }
        for (i, n) in &ints {
            *slot(&mut d, &i.get(&integers).path) = Value::Integer(*n);
        }
        let text = toml::to_string(&d).unwrap();
        if let Ok(s) = Scenario::parse(&text, "fuzz") {
            // Whatever is accepted is finite where it matters.
            prop_assert!(s.timing.period_s.is_finite() && s.timing.period_s > 0.0);
            prop_assert!(s.arm.m1.is_finite() && s.arm.m1 > 0.0);
            prop_assert!(s.surface.stiffness.is_finite());
            prop_assert!(s.ticks() >= 1);
        }
    }
}

#[test]
fn a_value_that_does_not_fit_its_field_is_told_the_validators_rule() {
    let paper = std::fs::read_to_string(paper_path()).unwrap();
    let with_runtime = |line: &str| format!("{paper}\n[runtime]\n{line}\n");
    for (line, rule) in [
        ("priority = 300", "must be between 1 and 99"),
        ("priority = 1.5", "must be between 1 and 99"),
        ("priority = -4", "must be between 1 and 99"),
        ("logger_buffer = -1", "must be between 2 and"),
    ] {
        let msg = refused(&with_runtime(line), format_args!("{line}")).to_string();
        let key = format!("runtime.{}", line.split(' ').next().unwrap());
        assert!(
            msg.contains(&format!("the rule for `{key}`: {rule}")),
            "{line}: the message must give the rule:\n{msg}"
        );
    }
    // 0 is allowed there: the type's range alone is said.
    let msg = refused(&with_runtime("cpu = -3"), format_args!("cpu = -3")).to_string();
    assert!(msg.contains("expected a whole number from 0 to"), "{msg}");
    assert!(!msg.contains("the rule for"), "{msg}");
}
