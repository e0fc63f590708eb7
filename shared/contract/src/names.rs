//! The names of the contract's unit enums ([`crate::Mode`], the scenario's
//! `ControllerKind`): one rule for printing and parsing
//! them, so that the list of names an error gives cannot fall behind the enum.

/// `Display` and `FromStr` of a unit enum from its `ALL` list and its name
/// method: `by_name!(Mode, "mode", as_str)`. An unknown name is refused with
/// every known one ([`unknown`]).
#[macro_export]
#[doc(hidden)]
macro_rules! by_name {
    ($t:ty, $what:literal, $name:ident) => {
        impl std::fmt::Display for $t {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.$name())
            }
        }

        impl std::str::FromStr for $t {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                Self::ALL
                    .into_iter()
                    .find(|v| v.$name() == s)
                    .ok_or_else(|| $crate::names::unknown($what, s, &Self::ALL.map(Self::$name)))
            }
        }
    };
}

/// "unknown `what` `given` (expected a, b or c)".
pub fn unknown(what: &str, given: &str, names: &[&str]) -> String {
    let expected = match names {
        [] => String::new(),
        [one] => (*one).to_string(),
        [init @ .., last] => format!("{} or {last}", init.join(", ")),
    };
    format!("unknown {what} `{given}` (expected {expected})")
}

#[cfg(test)]
mod tests {
    use super::unknown;

    #[test]
    fn lists_every_name() {
        assert_eq!(
            unknown("mode", "x", &["a"]),
            "unknown mode `x` (expected a)"
        );
        assert_eq!(
            unknown("controller", "x", &["a", "b", "c"]),
            "unknown controller `x` (expected a, b or c)"
        );
    }
}
