//! Scenario section the processes read: real-time and fault settings.
//!
//! (First cut; the runtime work owns and refines this file.)

use serde::{Deserialize, Serialize};

use super::{Timing, Validator};

/// Real-time and fault-handling settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RuntimeSpec {
    /// SCHED_FIFO priority asked for the control thread (1..=99).
    pub priority: u8,
    /// CPU the control thread is pinned to (none: not pinned).
    pub cpu: Option<usize>,
}

impl Default for RuntimeSpec {
    fn default() -> Self {
        Self {
            priority: 80,
            cpu: None,
        }
    }
}

impl RuntimeSpec {
    pub(super) fn validate(&self, v: &mut Validator, _timing: &Timing) {
        v.check(
            (1..=99).contains(&self.priority),
            "runtime.priority",
            self.priority,
            "must be between 1 and 99 (SCHED_FIFO)",
        );
    }
}
