//! bench.json writes a figure that is not a number (an invalid ratio, a
//! figure not measured) as `null`, as serde_json does; these read it back as
//! NaN, so the one type of bench.json (`bench::output::BenchReport`) reads
//! what it wrote (`#[serde(deserialize_with = "crate::nan::f64")]`).

use std::collections::BTreeMap;

use serde::{Deserialize, Deserializer};

fn or_nan(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

/// NaN: the default of a figure a bench.json of an earlier version lacks.
pub fn missing() -> f64 {
    f64::NAN
}

/// An `f64`, `null` read as NaN.
pub fn f64<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Option::<f64>::deserialize(d).map(or_nan)
}

/// A pair of `f64`.
pub fn pair<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    <[Option<f64>; 2]>::deserialize(d).map(|[a, b]| [or_nan(a), or_nan(b)])
}

/// A list of (percentile, value) points.
pub fn points<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<(f64, f64)>, D::Error> {
    Vec::<(Option<f64>, Option<f64>)>::deserialize(d)
        .map(|v| v.into_iter().map(|(a, b)| (or_nan(a), or_nan(b))).collect())
}

/// A map of `f64` by name.
pub fn map<'de, D: Deserializer<'de>>(d: D) -> Result<BTreeMap<String, f64>, D::Error> {
    BTreeMap::<String, Option<f64>>::deserialize(d)
        .map(|m| m.into_iter().map(|(k, v)| (k, or_nan(v))).collect())
}

/// Pairs by name by name, as [`map_pairs`] reads them.
pub type Pairs = BTreeMap<String, BTreeMap<String, [f64; 2]>>;

/// A map of maps of pairs by name (`compute.share_pct`).
pub fn map_pairs<'de, D: Deserializer<'de>>(d: D) -> Result<Pairs, D::Error> {
    type Raw = BTreeMap<String, BTreeMap<String, [Option<f64>; 2]>>;
    Raw::deserialize(d).map(|m| {
        m.into_iter()
            .map(|(k, inner)| {
                let inner = inner
                    .into_iter()
                    .map(|(r, [a, b])| (r, [or_nan(a), or_nan(b)]))
                    .collect();
                (k, inner)
            })
            .collect()
    })
}

#[cfg(test)]
mod tests {
    #[derive(serde::Deserialize)]
    struct T {
        #[serde(deserialize_with = "super::f64")]
        a: f64,
        #[serde(deserialize_with = "super::pair")]
        b: [f64; 2],
    }

    #[test]
    fn null_reads_as_nan_and_numbers_as_themselves() {
        let t: T = serde_json::from_str(r#"{"a": null, "b": [1.5, null]}"#).unwrap();
        assert!(t.a.is_nan() && t.b[1].is_nan());
        assert_eq!(t.b[0], 1.5);
        let t: T = serde_json::from_str(r#"{"a": 2, "b": [0, 1]}"#).unwrap();
        assert_eq!((t.a, t.b), (2.0, [0.0, 1.0]));
    }
}
