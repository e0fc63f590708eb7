//! Service names, the per-run prefix, and the settings of every service.
//!
//! A run is identified by a *prefix* (for example `fnnpid-1234-a1b2`): every
//! service name starts with it, so two runs, or two tests, never meet.
//! (First cut; the runtime work owns and refines this file.)

/// The services of one run, by role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Service {
    /// `PlantState`, published by the plant (or a hardware I/O process).
    State,
    /// `JointCommand`, published by the controller.
    Command,
    /// `Telemetry`, published by the controller.
    Telemetry,
}

impl Service {
    /// The last part of the service name.
    pub fn suffix(self) -> &'static str {
        match self {
            Service::State => "state",
            Service::Command => "command",
            Service::Telemetry => "telemetry",
        }
    }

    /// The full service name under `prefix`: `<prefix>/<suffix>`.
    pub fn name(self, prefix: &str) -> String {
        format!("{prefix}/{}", self.suffix())
    }
}

/// Rules for a prefix: 1 to 64 characters of `[A-Za-z0-9_-]`.
pub fn validate_prefix(prefix: &str) -> Result<(), String> {
    let ok_len = (1..=64).contains(&prefix.len());
    let ok_chars = prefix
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok_len && ok_chars {
        Ok(())
    } else {
        Err(format!(
            "invalid prefix `{prefix}`: must be 1 to 64 characters of A-Z, a-z, 0-9, `_` or `-`"
        ))
    }
}
