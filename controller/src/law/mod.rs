//! The control laws (INTERFACE STUB from the `tools` branch; the controller work
//! owns and replaces this module).

pub mod fuzzy;
