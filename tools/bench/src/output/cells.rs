//! The cells of `bench.md`'s tables: numbers in three significant figures,
//! ratios ("invalid" when not finite), and one row of percentiles or ratios.

use serde::Serialize;
use std::fmt::{self, Write as _};

use crate::stats::{Percentiles, Ratios};

/// "yes" or "no".
pub(super) fn yes(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

/// A value as JSON on one line ("–" for none, "none" for an empty list;
/// `|` kept out of the table).
pub(super) fn compact<T: Serialize>(v: &Option<T>) -> String {
    let Some(v) = v else {
        return "–".into();
    };
    match serde_json::to_string(v) {
        Ok(s) if s == "[]" => "none".into(),
        Ok(s) => s.replace('|', "/"),
        Err(_) => "–".into(),
    }
}

/// A number to about three significant figures ("–" when not finite).
pub(super) fn num(v: f64) -> String {
    if !v.is_finite() {
        "–".into()
    } else if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// A ratio: "invalid" when it is not finite (an operand was 0 or not finite).
pub(super) fn ratio_text(v: f64) -> String {
    if v.is_finite() {
        num(v)
    } else {
        "invalid".into()
    }
}

/// Table rows of ratios, one per (label, ratios): p50, p99, p99.9, max.
pub(super) fn rows_ratio(m: &mut String, rows: &[(&str, &Ratios)]) -> fmt::Result {
    for (name, r) in rows {
        writeln!(
            m,
            "| {name} | {} | {} | {} | {} |",
            ratio_text(r.p50),
            ratio_text(r.p99),
            ratio_text(r.p999),
            ratio_text(r.max)
        )?;
    }
    Ok(())
}

/// A small ratio in scientific notation ("0" for zero).
pub(super) fn sci(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.1e}")
    }
}

/// Table rows of percentiles given in ns, one per (label, percentiles),
/// shown in µs: p50, p99, p99.9, max.
pub(super) fn rows_us(m: &mut String, rows: &[(&str, &Percentiles)]) -> fmt::Result {
    for (name, p) in rows {
        writeln!(
            m,
            "| {name} | {} | {} | {} | {} |",
            num(p.p50 / 1e3),
            num(p.p99 / 1e3),
            num(p.p999 / 1e3),
            num(p.max / 1e3)
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short() {
        let cases = [
            (1234.5, "1234"),
            (12.34, "12.3"),
            (1.234, "1.23"),
            (f64::NAN, "–"),
        ];
        for (x, want) in cases {
            assert_eq!(num(x), want, "num({x})");
        }
    }
}
