//! Collects broken rules with the key, the value and the rule.

use std::fmt;

/// One broken rule: which key, which value, what is allowed.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    /// Dotted key, e.g. `surface.stiffness` or `disturbance[0].start_s`.
    pub key: String,
    /// The offending value, as text.
    pub value: String,
    /// What is allowed.
    pub rule: String,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "invalid value for `{}`: {} ({})",
            self.key, self.value, self.rule
        )
    }
}

impl FieldError {
    /// One error a line, indented, for the `Invalid` message.
    pub fn list(errors: &[FieldError]) -> String {
        errors
            .iter()
            .map(|e| format!("  - {e}"))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

/// Accumulates [`FieldError`]s; the checks return whether they passed so a
/// caller can skip dependent checks.
#[derive(Debug, Default)]
pub struct Validator {
    errors: Vec<FieldError>,
}

impl Validator {
    /// Records a broken rule unconditionally.
    pub fn fail(&mut self, key: &str, value: impl fmt::Display, rule: &str) {
        self.errors.push(FieldError {
            key: key.to_string(),
            value: value.to_string(),
            rule: rule.to_string(),
        });
    }

    /// Records `rule` if `ok` is false.
    pub fn check(&mut self, ok: bool, key: &str, value: impl fmt::Display, rule: &str) -> bool {
        if !ok {
            self.fail(key, value, rule);
        }
        ok
    }

    /// A finite number.
    pub fn finite(&mut self, key: &str, x: f64) -> bool {
        self.check(x.is_finite(), key, x, "must be a finite number")
    }

    /// A finite number > 0; `unit` is shown in the rule.
    pub fn positive(&mut self, key: &str, x: f64, unit: &str) -> bool {
        self.finite(key, x) && self.check(x > 0.0, key, x, &format!("must be > 0 {unit}"))
    }

    /// A finite number >= 0.
    pub fn non_negative(&mut self, key: &str, x: f64, unit: &str) -> bool {
        self.finite(key, x) && self.check(x >= 0.0, key, x, &format!("must be >= 0 {unit}"))
    }

    /// A finite number in `[lo, hi]`.
    pub fn in_range(&mut self, key: &str, x: f64, lo: f64, hi: f64, unit: &str) -> bool {
        self.finite(key, x)
            && self.check(
                (lo..=hi).contains(&x),
                key,
                x,
                &format!("must be between {lo} and {hi} {unit}"),
            )
    }

    /// Every component finite.
    pub fn finite_all(&mut self, key: &str, xs: &[f64]) -> bool {
        let mut ok = true;
        for (i, &x) in xs.iter().enumerate() {
            ok &= self.finite(&format!("{key}[{i}]"), x);
        }
        ok
    }

    /// Done: all rules held, or the list of those that did not.
    pub fn finish(self) -> Result<(), Vec<FieldError>> {
        if self.errors.is_empty() {
            Ok(())
        } else {
            Err(self.errors)
        }
    }
}
