//! Fixed-length arrays of the scenario file, read strictly.
//!
//! serde reads a `[T; N]` by taking N elements and leaves it to the format to
//! refuse any further one; the `toml` crate does not (toml_edit 0.22's
//! `ArrayDeserializer` hands the array to the visitor and drops what is left),
//! so `q = [1.0, 2.0, 3.0]` would run as `[1.0, 2.0]`. Every fixed-length array
//! of the scenario is read through [`exact`] instead
//! (`#[serde(deserialize_with = "super::fixed::exact")]`): too few and too many
//! elements are refused alike, with serde's ``invalid length 3, expected an
//! array of length 2``, and [`super::locate`] adds the key to the message.

use std::fmt;
use std::marker::PhantomData;

use serde::de::{self, DeserializeSeed, Deserializer, IgnoredAny, SeqAccess, Visitor};
use serde::Deserialize;

/// A value read with the exact length of every array in it.
pub(super) trait Strict<'de>: Sized {
    /// Reads `Self`, refusing an array of any other length.
    fn strict<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error>;
}

impl<'de> Strict<'de> for f64 {
    fn strict<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        f64::deserialize(d)
    }
}

impl<'de, T: Strict<'de>, const N: usize> Strict<'de> for [T; N] {
    fn strict<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_tuple(N, ArrayVisitor::<T, N>(PhantomData))
    }
}

impl<'de, T: Strict<'de>> Strict<'de> for Option<T> {
    fn strict<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_option(OptionVisitor::<T>(PhantomData))
    }
}

/// `deserialize_with` of every fixed-length array of the scenario (also
/// nested, `[[f64; 3]; 6]`, and optional, `Option<[f64; 2]>`).
pub(super) fn exact<'de, D: Deserializer<'de>, T: Strict<'de>>(d: D) -> Result<T, D::Error> {
    T::strict(d)
}

/// An element read through [`Strict`].
struct Seed<T>(PhantomData<T>);

impl<'de, T: Strict<'de>> DeserializeSeed<'de> for Seed<T> {
    type Value = T;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<T, D::Error> {
        T::strict(d)
    }
}

struct ArrayVisitor<T, const N: usize>(PhantomData<T>);

impl<'de, T: Strict<'de>, const N: usize> Visitor<'de> for ArrayVisitor<T, N> {
    type Value = [T; N];

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "an array of length {N}")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[T; N], A::Error> {
        let mut items = Vec::with_capacity(N);
        while items.len() < N {
            match seq.next_element_seed(Seed::<T>(PhantomData))? {
                Some(x) => items.push(x),
                None => break,
            }
        }
        // Count what is left, so the message gives the length written.
        let mut len = items.len();
        while seq.next_element::<IgnoredAny>()?.is_some() {
            len += 1;
        }
        if len != N {
            return Err(de::Error::invalid_length(len, &self));
        }
        items
            .try_into()
            .map_err(|_| de::Error::invalid_length(len, &self))
    }
}

struct OptionVisitor<T>(PhantomData<T>);

impl<'de, T: Strict<'de>> Visitor<'de> for OptionVisitor<T> {
    type Value = Option<T>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("an optional array")
    }

    fn visit_none<E: de::Error>(self) -> Result<Option<T>, E> {
        Ok(None)
    }

    fn visit_unit<E: de::Error>(self) -> Result<Option<T>, E> {
        Ok(None)
    }

    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Option<T>, D::Error> {
        T::strict(d).map(Some)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize, PartialEq)]
    struct T {
        #[serde(deserialize_with = "exact")]
        a: [f64; 2],
        #[serde(default, deserialize_with = "exact")]
        m: [[f64; 2]; 2],
        #[serde(default, deserialize_with = "exact")]
        o: Option<[f64; 2]>,
    }

    fn read(text: &str) -> Result<T, String> {
        toml::from_str::<T>(text).map_err(|e| e.to_string())
    }

    #[test]
    fn exact_length_reads_too_few_and_too_many_fail() {
        let t = read("a = [1.0, 2.0]\nm = [[1.0, 2.0], [3.0, 4.0]]\no = [5.0, 6.0]").unwrap();
        assert_eq!(t.a, [1.0, 2.0]);
        assert_eq!(t.m, [[1.0, 2.0], [3.0, 4.0]]);
        assert_eq!(t.o, Some([5.0, 6.0]));
        assert_eq!(read("a = [1.0, 2.0]").unwrap().o, None);
        for (text, len) in [
            ("a = [1.0]", 1),
            ("a = [1.0, 2.0, 3.0]", 3),
            ("a = []", 0),
            (
                "a = [1.0, 2.0]\nm = [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]",
                3,
            ),
            ("a = [1.0, 2.0]\nm = [[1.0, 2.0], [3.0, 4.0, 5.0]]", 3),
            ("a = [1.0, 2.0]\no = [1.0, 2.0, 3.0, 4.0]", 4),
        ] {
            let e = read(text).expect_err(text);
            assert!(
                e.contains(&format!(
                    "invalid length {len}, expected an array of length 2"
                )),
                "{text}: {e}"
            );
        }
    }
}
