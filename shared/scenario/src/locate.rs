//! The dotted key a TOML parse error points at.
//!
//! The `toml` crate tracks the keys of an error but shows only the line when
//! it has one: ``q = [1.0, 2.0, 3.0]`` under `[initial]` says neither
//! `initial` nor which `q`. [`key_at`] reads the text once more as a tree of
//! spans and names the innermost value holding the error's span, e.g.
//! `initial.q`, `controller.force.fuzzy_scale` or `disturbance[0].value`.
//!
//! The spans come from toml's `Spanned` protocol (a struct with the private
//! field names below, which `toml::Spanned` itself uses); a table without a
//! span of its own (an implicit one, `[a.b]` or `a.b = 1`) is read as a plain
//! table. Should the protocol ever change, [`key_at`] returns `None` and the
//! message keeps the line only (a test guards it).

use std::fmt;
use std::ops::Range;

use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;

const SPANNED: &str = "$__serde_spanned_private_Spanned";
const START: &str = "$__serde_spanned_private_start";
const END: &str = "$__serde_spanned_private_end";
const VALUE: &str = "$__serde_spanned_private_value";
const FIELDS: &[&str] = &[START, END, VALUE];

/// One step of a key path.
#[derive(Debug)]
enum Step {
    Key(String),
    Index(usize),
}

/// A value of the document with its span (when toml has one) and children.
#[derive(Debug, Default)]
struct Node {
    span: Option<Range<usize>>,
    kids: Vec<(Step, Node)>,
}

/// A value whose span is asked for.
struct WithSpan;
/// The value inside a span (asking again would loop).
struct Plain;

impl<'de> DeserializeSeed<'de> for WithSpan {
    type Value = Node;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Node, D::Error> {
        d.deserialize_struct(SPANNED, FIELDS, NodeVisitor)
    }
}

impl<'de> DeserializeSeed<'de> for Plain {
    type Value = Node;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Node, D::Error> {
        d.deserialize_any(NodeVisitor)
    }
}

impl<'de> Deserialize<'de> for Node {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Node, D::Error> {
        Plain.deserialize(d)
    }
}

struct NodeVisitor;

impl<'de> Visitor<'de> for NodeVisitor {
    type Value = Node;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any TOML value")
    }

    fn visit_bool<E: de::Error>(self, _: bool) -> Result<Node, E> {
        Ok(Node::default())
    }
    fn visit_i64<E: de::Error>(self, _: i64) -> Result<Node, E> {
        Ok(Node::default())
    }
    fn visit_u64<E: de::Error>(self, _: u64) -> Result<Node, E> {
        Ok(Node::default())
    }
    fn visit_f64<E: de::Error>(self, _: f64) -> Result<Node, E> {
        Ok(Node::default())
    }
    fn visit_str<E: de::Error>(self, _: &str) -> Result<Node, E> {
        Ok(Node::default())
    }
    fn visit_unit<E: de::Error>(self) -> Result<Node, E> {
        Ok(Node::default())
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Node, A::Error> {
        let mut node = Node::default();
        while let Some(kid) = seq.next_element_seed(WithSpan)? {
            node.kids.push((Step::Index(node.kids.len()), kid));
        }
        Ok(node)
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Node, A::Error> {
        let mut node = Node::default();
        let (mut start, mut end) = (None, None);
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                START => start = Some(map.next_value::<usize>()?),
                END => end = Some(map.next_value::<usize>()?),
                VALUE => {
                    let inner = map.next_value_seed(Plain)?;
                    node.kids = inner.kids;
                }
                _ => {
                    let kid = map.next_value_seed(WithSpan)?;
                    node.kids.push((Step::Key(key), kid));
                }
            }
        }
        if let (Some(s), Some(e)) = (start, end) {
            node.span = Some(s..e);
        }
        Ok(node)
    }
}

/// The innermost key of `text` whose value spans all of `span` (byte
/// offsets, as `toml::de::Error::span` gives them), dotted, with array
/// indices: `initial.q`, `controller.rbf.centres[2]`, `disturbance[0].value`.
pub(super) fn key_at(text: &str, span: Range<usize>) -> Option<String> {
    let root: Node = toml::from_str(text).ok()?;
    let mut best: Option<(usize, String)> = None;
    let mut path = Vec::new();
    walk(&root, &span, &mut path, &mut best);
    best.map(|(_, key)| key)
}

fn walk<'a>(
    node: &'a Node,
    span: &Range<usize>,
    path: &mut Vec<&'a Step>,
    best: &mut Option<(usize, String)>,
) {
    if let Some(s) = &node.span {
        let len = s.end - s.start;
        if !path.is_empty()
            && s.start <= span.start
            && span.end <= s.end
            && best.as_ref().is_none_or(|(l, _)| len <= *l)
        {
            *best = Some((len, dotted(path)));
        }
    }
    for (step, kid) in &node.kids {
        path.push(step);
        walk(kid, span, path, best);
        path.pop();
    }
}

fn dotted(path: &[&Step]) -> String {
    let mut out = String::new();
    for step in path {
        match step {
            Step::Key(k) if out.is_empty() => out.push_str(k),
            Step::Key(k) => {
                out.push('.');
                out.push_str(k);
            }
            Step::Index(i) => out.push_str(&format!("[{i}]")),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The span toml reports for the error of reading `text` as `T`.
    fn key_of_error<T: serde::de::DeserializeOwned + fmt::Debug>(text: &str) -> Option<String> {
        let e = toml::from_str::<T>(text).expect_err("must fail");
        key_at(text, e.span()?)
    }

    #[derive(Debug, Deserialize)]
    #[allow(dead_code)]
    struct Doc {
        a: Inner,
        #[serde(default)]
        b: Vec<Inner>,
    }

    #[derive(Debug, Deserialize)]
    #[allow(dead_code)]
    struct Inner {
        x: [f64; 2],
        #[serde(default)]
        c: Option<Box<Inner>>,
    }

    #[test]
    fn names_the_key_in_every_table_form() {
        for (text, key) in [
            ("[a]\nx = [1.0]\n", "a.x"),
            ("a = { x = [1.0] }\n", "a.x"),
            ("a.x = [1.0]\n", "a.x"),
            ("[a]\nx = [1.0, 2.0]\n[a.c]\nx = \"no\"\n", "a.c.x"),
            ("[a.c]\nx = [1.0, 2.0]\n[a]\nx = true\n", "a.x"),
            (
                "[a]\nx = [1.0, 2.0]\n[[b]]\nx = [1.0, 2.0]\n[[b]]\nx = [3]\n",
                "b[1].x",
            ),
        ] {
            assert_eq!(key_of_error::<Doc>(text).as_deref(), Some(key), "{text}");
        }
        assert_eq!(key_at("not = = toml", 0..1), None);
    }
}
