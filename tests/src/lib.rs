//! The cross-process integration tests live in `tests/tests/`; their helpers
//! are the `test_support` crate (`tests/support`), which the plant's and the
//! controller's own process tests use too. This library only re-exports it, so
//! a test file may write `use tests::…` or `use test_support::…`.

pub use test_support::*;
