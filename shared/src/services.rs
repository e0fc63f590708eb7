//! Service names and settings (filled in by the runtime work).
