//! RIHS01 type hashes (REP-2011), as `rosidl_generator_type_description`
//! computes them and rmw_zenoh puts them in every key expression.
//!
//! The hash is `RIHS01_` and the lowercase hex SHA-256 of the type's
//! description as JSON: `{"type_description": T, "referenced_type_descriptions":
//! [R, ...]}`, each `T`/`R` being `{"type_name": "pkg/msg/Type", "fields":
//! [{"name": n, "type": {"type_id": i, "capacity": c, "string_capacity": s,
//! "nested_type_name": t}}, ...]}`: keys in that order, the referenced types
//! (every type used, directly or not) sorted by name, default values and
//! constants left out, and Python's `json.dumps` separators `", "` and
//! `": "` (a space after each comma and colon, no other whitespace).
//!
//! The description is built from the `.msg` texts of a [`Schema`]'s
//! `ros2msg` text, so the hash follows the very text a recording carries.

use sha2::{Digest, Sha256};

use crate::schema::{Schema, SEPARATOR};

/// A `.msg` text or schema the hash cannot be computed from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rihs01Error(pub String);

impl std::fmt::Display for Rihs01Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "type description: {}", self.0)
    }
}

impl std::error::Error for Rihs01Error {}

/// One field of a type description (`type_description_interfaces/msg/Field`
/// without its default value).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// The field's name.
    pub name: String,
    /// `FieldType.type_id`: the element type's id, +48 for a fixed array,
    /// +96 for a bounded sequence, +144 for an unbounded one.
    pub type_id: u8,
    /// Array size or sequence bound (0 otherwise).
    pub capacity: u64,
    /// Bound of a bounded string (0 otherwise).
    pub string_capacity: u64,
    /// `pkg/msg/Type` of a nested type ("" otherwise).
    pub nested_type_name: String,
}

/// One type's description: its name and fields.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Individual {
    /// `pkg/msg/Type`.
    pub type_name: String,
    /// The fields in order.
    pub fields: Vec<Field>,
}

/// `FieldType` ids of the primitive types (`type_description_interfaces`).
fn primitive(t: &str) -> Option<u8> {
    Some(match t {
        "int8" => 2,
        "uint8" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "char" => 13,
        "bool" => 15,
        "byte" => 16,
        "string" => 17,
        "wstring" => 18,
        _ => return None,
    })
}

const NESTED: u8 = 1;
const BOUNDED_STRING: u8 = 21;
const BOUNDED_WSTRING: u8 = 22;
const ARRAY: u8 = 48;
const BOUNDED_SEQUENCE: u8 = 96;
const UNBOUNDED_SEQUENCE: u8 = 144;

/// `pkg/Type` or `Type` (of package `pkg`) as `pkg/msg/Type`.
fn full_name(t: &str, pkg: &str) -> String {
    match t.split_once('/') {
        Some((p, name)) => format!("{p}/msg/{name}"),
        None => format!("{pkg}/msg/{t}"),
    }
}

fn number(text: &str, what: &str) -> Result<u64, Rihs01Error> {
    text.parse()
        .map_err(|_| Rihs01Error(format!("bad {what} `{text}`")))
}

/// The field type of a `.msg` type token (`float64[2]`, `string<=8[]`,
/// `std_msgs/Header`) in package `pkg`.
fn field_type(token: &str, pkg: &str) -> Result<(u8, u64, u64, String), Rihs01Error> {
    let (base, offset, capacity) = match token.split_once('[') {
        None => (token, 0, 0),
        Some((base, rest)) => {
            let inner = rest
                .strip_suffix(']')
                .ok_or_else(|| Rihs01Error(format!("bad array type `{token}`")))?;
            match inner.strip_prefix("<=") {
                Some(n) => (base, BOUNDED_SEQUENCE, number(n, "sequence bound")?),
                None if inner.is_empty() => (base, UNBOUNDED_SEQUENCE, 0),
                None => (base, ARRAY, number(inner, "array size")?),
            }
        }
    };
    let (id, string_capacity, nested) = match base.split_once("<=") {
        Some(("string", n)) => (BOUNDED_STRING, number(n, "string bound")?, String::new()),
        Some(("wstring", n)) => (BOUNDED_WSTRING, number(n, "string bound")?, String::new()),
        Some(_) => return Err(Rihs01Error(format!("bad bounded type `{token}`"))),
        None => match primitive(base) {
            Some(id) => (id, 0, String::new()),
            None => (NESTED, 0, full_name(base, pkg)),
        },
    };
    Ok((id + offset, capacity, string_capacity, nested))
}

/// The description of type `type_name` (`pkg/msg/Type`) from its `.msg`
/// text: its fields (constants, comments and default values dropped).
pub fn describe(type_name: &str, msg: &str) -> Result<Individual, Rihs01Error> {
    let pkg = type_name
        .split('/')
        .next()
        .filter(|p| !p.is_empty())
        .ok_or_else(|| Rihs01Error(format!("bad type name `{type_name}`")))?;
    let mut fields = Vec::new();
    for line in msg.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let (t, rest) = line
            .split_once(char::is_whitespace)
            .ok_or_else(|| Rihs01Error(format!("{type_name}: bad line `{line}`")))?;
        let rest = rest.trim_start();
        let end = rest
            .find(|c: char| c.is_whitespace() || c == '=')
            .unwrap_or(rest.len());
        let (name, after) = rest.split_at(end);
        if after.trim_start().starts_with('=') {
            continue; // a constant
        }
        let (type_id, capacity, string_capacity, nested_type_name) = field_type(t, pkg)?;
        fields.push(Field {
            name: name.to_string(),
            type_id,
            capacity,
            string_capacity,
            nested_type_name,
        });
    }
    Ok(Individual {
        type_name: type_name.to_string(),
        fields,
    })
}

/// Every type of a `ros2msg` schema text: the first section is `name`, each
/// following one starts with `MSG: pkg/Type`.
pub fn describe_schema(name: &str, schema: &str) -> Result<Vec<Individual>, Rihs01Error> {
    let mut out = Vec::new();
    for (i, section) in schema.split(SEPARATOR).enumerate() {
        if i == 0 {
            out.push(describe(name, section)?);
            continue;
        }
        let section = section.strip_prefix('\n').unwrap_or(section);
        let (head, text) = section.split_once('\n').unwrap_or((section, ""));
        let dep = head
            .strip_prefix("MSG: ")
            .ok_or_else(|| Rihs01Error(format!("{name}: a section without `MSG: `")))?;
        out.push(describe(&full_name(dep.trim(), ""), text)?);
    }
    Ok(out)
}

fn json_str(out: &mut String, s: &str) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 || !c.is_ascii() => {
                let mut buf = [0u16; 2];
                for u in c.encode_utf16(&mut buf) {
                    out.push_str(&format!("\\u{u:04x}"));
                }
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

fn json_individual(out: &mut String, t: &Individual) {
    out.push_str("{\"type_name\": ");
    json_str(out, &t.type_name);
    out.push_str(", \"fields\": [");
    for (i, f) in t.fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str("{\"name\": ");
        json_str(out, &f.name);
        out.push_str(&format!(
            ", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": ",
            f.type_id, f.capacity, f.string_capacity
        ));
        json_str(out, &f.nested_type_name);
        out.push_str("}}");
    }
    out.push_str("]}");
}

/// The hashed JSON of `types[0]` with the types it uses, found in `types`.
pub fn canonical_json(types: &[Individual]) -> Result<String, Rihs01Error> {
    let main = types.first().ok_or_else(|| Rihs01Error("no type".into()))?;
    let find = |name: &str| {
        types
            .iter()
            .find(|t| t.type_name == name)
            .ok_or_else(|| Rihs01Error(format!("{}: no description of `{name}`", main.type_name)))
    };
    // Every type used, directly or not, once, sorted by name.
    let mut used: Vec<&Individual> = Vec::new();
    let mut todo: Vec<&str> = vec![&main.type_name];
    while let Some(name) = todo.pop() {
        for f in &find(name)?.fields {
            let n = f.nested_type_name.as_str();
            if !n.is_empty() && !used.iter().any(|t| t.type_name == n) {
                used.push(find(n)?);
                todo.push(n);
            }
        }
    }
    used.sort_by(|a, b| a.type_name.cmp(&b.type_name));
    let mut out = String::from("{\"type_description\": ");
    json_individual(&mut out, main);
    out.push_str(", \"referenced_type_descriptions\": [");
    for (i, t) in used.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        json_individual(&mut out, t);
    }
    out.push_str("]}");
    Ok(out)
}

/// `RIHS01_<sha256 hex>` of [`canonical_json`]`(types)`.
pub fn hash_of(types: &[Individual]) -> Result<String, Rihs01Error> {
    let digest = Sha256::digest(canonical_json(types)?.as_bytes());
    let mut out = String::from("RIHS01_");
    for b in digest {
        out.push_str(&format!("{b:02x}"));
    }
    Ok(out)
}

/// The RIHS01 hash of a schema's type.
pub fn type_hash(s: &Schema) -> Result<String, Rihs01Error> {
    hash_of(&describe_schema(s.name, s.schema)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::{JOINT_COMMAND, JOINT_STATE, PLANT_STATE, TELEMETRY, WRENCH_STAMPED};

    /// `std_msgs/msg/String`'s hash, from rmw_zenoh's docs/design.md
    /// (its `chatter` key expression example).
    const STRING: &str = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
    /// `sensor_msgs/msg/JointState` on ROS 2 Jazzy, as in a key expression
    /// captured from a live rmw_zenoh `joint_states` publisher.
    const JOINT_STATE_JAZZY: &str =
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e";

    #[test]
    fn std_msgs_string_hashes_as_rmw_zenoh_shows_it() {
        let t = describe("std_msgs/msg/String", "string data\n").expect("describe");
        assert_eq!(
            canonical_json(std::slice::from_ref(&t)).expect("json"),
            "{\"type_description\": {\"type_name\": \"std_msgs/msg/String\", \"fields\": \
             [{\"name\": \"data\", \"type\": {\"type_id\": 17, \"capacity\": 0, \
             \"string_capacity\": 0, \"nested_type_name\": \"\"}}]}, \
             \"referenced_type_descriptions\": []}"
        );
        assert_eq!(hash_of(&[t]).expect("hash"), STRING);
    }

    #[test]
    fn joint_state_hashes_as_on_ros2_jazzy() {
        assert_eq!(type_hash(&JOINT_STATE).expect("hash"), JOINT_STATE_JAZZY);
    }

    #[test]
    fn field_types_constants_and_referenced_types() {
        let t = describe(
            "p/msg/T",
            "uint32 A=1\nuint32 B = 2\nfloat64[2] q # c\nstring<=8[<=3] s\nint8[] v 5\nOther o\n",
        )
        .expect("describe");
        let f: Vec<_> = t
            .fields
            .iter()
            .map(|f| (f.name.as_str(), f.type_id, f.capacity, f.string_capacity))
            .collect();
        assert_eq!(
            f,
            [
                ("q", 59, 2, 0),
                ("s", 117, 3, 8),
                ("v", 146, 0, 0),
                ("o", 1, 0, 0)
            ]
        );
        assert_eq!(t.fields[3].nested_type_name, "p/msg/Other");
        let all = describe_schema(WRENCH_STAMPED.name, WRENCH_STAMPED.schema).expect("schema");
        let json = canonical_json(&all).expect("json");
        let order: Vec<usize> = [
            "\"builtin_interfaces/msg/Time\"",
            "\"geometry_msgs/msg/Vector3\"",
            "\"geometry_msgs/msg/Wrench\"",
            "\"std_msgs/msg/Header\"",
        ]
        .iter()
        .map(|n| json.rfind(&format!("{{\"type_name\": {n}")).expect(n))
        .collect();
        assert!(order.windows(2).all(|w| w[0] < w[1]), "{json}");
        assert!(
            canonical_json(&all[..1]).is_err(),
            "a missing type is refused"
        );
        for s in [PLANT_STATE, JOINT_COMMAND, TELEMETRY, WRENCH_STAMPED] {
            let h = type_hash(&s).expect(s.name);
            assert!(h.starts_with("RIHS01_") && h.len() == 71, "{h}");
        }
    }
}
