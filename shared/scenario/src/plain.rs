//! Rust's type names in a parse error, said in the scenario file's words.
//!
//! serde reports a value of the wrong kind or size as ``invalid value:
//! integer `300`, expected u8``: the field's Rust type, which a user editing
//! TOML cannot know. [`plain_types`] replaces each `expected <type>` by what
//! the type holds, e.g. `expected a whole number from 0 to 255`. The rule
//! the validator applies to the key (`runtime.priority` 1..=99) is added by
//! `Scenario::parse` (`rule_of`).

/// Each Rust type serde names, and what it holds.
const TYPES: &[(&str, &str)] = &[
    ("u8", "a whole number from 0 to 255"),
    ("u16", "a whole number from 0 to 65535"),
    ("u32", "a whole number from 0 to 4294967295"),
    ("u64", "a whole number from 0 to 18446744073709551615"),
    ("usize", "a whole number from 0 to 18446744073709551615"),
    ("i8", "a whole number from -128 to 127"),
    ("i16", "a whole number from -32768 to 32767"),
    ("i32", "a whole number from -2147483648 to 2147483647"),
    (
        "i64",
        "a whole number from -9223372036854775808 to 9223372036854775807",
    ),
    ("f32", "a number"),
    ("f64", "a number"),
];

/// `message` with every `expected <rust type>` said in words.
pub(super) fn plain_types(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(at) = rest.find("expected ") {
        let after = at + "expected ".len();
        out.push_str(&rest[..after]);
        rest = &rest[after..];
        let word_end = rest
            .find(|c: char| !c.is_ascii_alphanumeric())
            .unwrap_or(rest.len());
        if let Some((_, words)) = TYPES.iter().find(|(t, _)| *t == &rest[..word_end]) {
            out.push_str(words);
            rest = &rest[word_end..];
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::plain_types;

    #[test]
    fn rust_type_names_are_said_in_words_and_nothing_else_changes() {
        assert_eq!(
            plain_types("invalid value: integer `300`, expected u8\nin `runtime.priority`"),
            "invalid value: integer `300`, expected a whole number from 0 to 255\nin `runtime.priority`"
        );
        assert_eq!(
            plain_types("invalid type: string \"ten\", expected f64"),
            "invalid type: string \"ten\", expected a number"
        );
        // Not a type name, or a longer word: left as it is.
        for m in [
            "expected a sequence",
            "expected u8x",
            "expected `=`",
            "expected ",
            "",
        ] {
            assert_eq!(plain_types(m), m);
        }
    }
}
