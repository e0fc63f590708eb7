//! The zero-copy messages exchanged over iceoryx2 (their `ZeroCopySend`
//! derive with the feature `iceoryx2`).
//!
//! Every type is `#[repr(C)]`, holds only fixed-size fields, and carries a fixed
//! `#[type_name]` that includes the contract version, so a peer built against
//! another version (or another layout) is refused when it opens the service.
//! Sizes and offsets are asserted in `shared/tests/msg_layout.rs` and documented
//! in `docs/CONTRACT.md`; change one and the other must follow (and
//! [`CONTRACT_VERSION`] must go up). Their exact bytes, for a transport
//! other than iceoryx2, are `as_bytes` / `from_bytes` (`msg/bytes.rs`). The
//! `Pod` derive proves at compile time that a type has no padding and only
//! plain-number fields, so those bytes need no `unsafe`.
//!
//! Conventions: SI units, world frame (x right, y up, joint 1 at the origin),
//! angles counter-clockwise positive, timestamps are `CLOCK_MONOTONIC`
//! nanoseconds of the machine, `tick` counts control periods from 0.

use bytemuck::{Pod, Zeroable};
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

mod bytes;
pub use bytes::DecodeError;

/// Version of the contract; part of every type name.
pub const CONTRACT_VERSION: u32 = 2;

/// What contract v2 changed from v1, for the refusal an old peer meets
/// (`services::version_fix`) and docs/CONTRACT.md.
pub const CHANGES_SINCE_V1: &str = "a state reports the command the device applied over the \
     period that produced it (`PlantState.reserved` became `applied_age`, valid with state flag \
     APPLIED_REPORTED = 1 << 2); `Telemetry` grew from 192 to 200 bytes (`delay_measured`, \
     `delay_used`, telemetry flag DELAY_DECLARED = 1 << 9)";

/// Plant (or hardware) state at the start of one tick. Published by `plant_sim`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("fnnpid.PlantState.v2")
)]
#[repr(C)]
pub struct PlantState {
    /// Tick number (0 at t = 0), +1 per control period.
    pub tick: u64,
    /// CLOCK_MONOTONIC when the sample was taken (ns).
    pub stamp_ns: u64,
    /// Sample time in the plant's time base (s): tick · period in simulation.
    pub t: f64,
    /// Joint angles (rad): θ1 from +x, θ2 relative to link 1.
    pub q: [f64; 2],
    /// Joint velocities (rad/s).
    pub dq: [f64; 2],
    /// End-effector position (m), world frame.
    pub ee: [f64; 2],
    /// End-effector velocity (m/s), world frame.
    pub ee_vel: [f64; 2],
    /// Measured contact force on the end-effector (N), world frame.
    pub force: [f64; 2],
    /// Measured normal contact force (N).
    pub f_n: f64,
    /// True penetration (m); NaN-free, 0 where unknown (hardware).
    pub penetration: f64,
    /// Bit flags, see `state_flags`.
    pub flags: u32,
    /// Periods from the command the device applied over the period that
    /// produced this state to this state: `tick` minus that command's `tick`.
    /// Meaningful only with `state_flags::APPLIED_REPORTED`; 0 without it
    /// (no command was applied over that period: before the first one, or
    /// the device's safe torque).
    pub applied_age: u32,
}

/// Joint torque command answering one state. Published by `controller`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("fnnpid.JointCommand.v2")
)]
#[repr(C)]
pub struct JointCommand {
    /// Tick of the state this command answers.
    pub tick: u64,
    /// CLOCK_MONOTONIC when the command was published (ns).
    pub stamp_ns: u64,
    /// Joint torques (N·m).
    pub tau: [f64; 2],
    /// `stamp_ns` of the state this command answers (0 if none).
    pub state_stamp_ns: u64,
    /// Bit flags, see `command_flags`.
    pub flags: u32,
    /// Padding, always 0.
    pub reserved: u32,
}

/// Per-tick controller telemetry. Published by `controller`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("fnnpid.Telemetry.v2")
)]
#[repr(C)]
pub struct Telemetry {
    /// Controller tick number.
    pub tick: u64,
    /// Tick of the state used this tick.
    pub state_tick: u64,
    /// Sample time of that state (s).
    pub t: f64,
    /// Nominal end-effector reference (m).
    pub x_ref: [f64; 2],
    /// Force-adjusted reference tracked (m).
    pub x_cmd: [f64; 2],
    /// Force set-point (N).
    pub f_ref: f64,
    /// Position-channel gains [kp, ki, kd].
    pub gains_position: [f64; 3],
    /// Force-channel gains [kp, ki, kd].
    pub gains_force: [f64; 3],
    /// Joint torques commanded this tick (N·m).
    pub tau: [f64; 2],
    /// Release lateness (ns): actual wake-up minus planned release (realtime,
    /// triggered); state publish to pick-up (lockstep).
    pub lateness_ns: i64,
    /// Compute time of the control step (ns).
    pub compute_ns: u64,
    /// Time since the previous release (ns).
    pub cycle_ns: u64,
    /// Sample timestamp to command publish (ns).
    pub state_age_ns: u64,
    /// Running total of deadline misses.
    pub misses: u64,
    /// Running total of stale ticks (no new state).
    pub stale: u64,
    /// Running total of rejected samples.
    pub rejected: u64,
    /// Current run of consecutive misses.
    pub consecutive_misses: u32,
    /// Bit flags, see `telemetry_flags`.
    pub flags: u32,
    /// The last loop delay measured (periods): the `applied_age` of the
    /// first state that carried a command; 0 before the first measurement.
    pub delay_measured: u32,
    /// The loop delay the law scheduled its gains on this tick (periods).
    pub delay_used: u32,
}

/// Bits of [`PlantState::flags`].
pub mod state_flags {
    /// The force reading was clipped to the sensor range.
    pub const FORCE_CLIPPED: u32 = 1 << 0;
    /// The plant is applying its safe behaviour (command timed out, safe
    /// stop, device force limit).
    pub const SAFE_MODE: u32 = 1 << 1;
    /// `applied_age` is set: the device applied a command over the period
    /// that produced this state, and says which.
    pub const APPLIED_REPORTED: u32 = 1 << 2;
}

/// Bits of [`JointCommand::flags`].
pub mod command_flags {
    /// Safe stop: the controller gave up; torque is the safe command.
    pub const SAFE_STOP: u32 = 1 << 0;
    /// Torque was saturated.
    pub const SATURATED: u32 = 1 << 1;
    /// This command is the controller's safe output (stale or rejected state),
    /// not a control law output.
    pub const SAFE: u32 = 1 << 2;
    /// The last command of the run: the controller stops after it.
    pub const FINAL: u32 = 1 << 3;
}

/// Bits of [`Telemetry::flags`].
pub mod telemetry_flags {
    /// This tick missed its deadline.
    pub const MISS: u32 = 1 << 0;
    /// No new state arrived for this tick.
    pub const STALE: u32 = 1 << 1;
    /// The state of this tick was rejected.
    pub const REJECTED: u32 = 1 << 2;
    /// The controller is in safe stop.
    pub const SAFE_STOP: u32 = 1 << 3;
    /// Torque was saturated.
    pub const SATURATED: u32 = 1 << 4;
    /// The previous command was repeated (no new state, below the stale limit).
    pub const HOLD: u32 = 1 << 5;
    /// The safe output was commanded this tick.
    pub const SAFE: u32 = 1 << 6;
    /// The last tick of the run.
    pub const FINAL: u32 = 1 << 7;
    /// This release was skipped after an overrun: no command was computed.
    pub const SKIPPED: u32 = 1 << 8;
    /// `delay_used` is the declared delay (`controller.delay.declared_periods`):
    /// the device has not reported the command it applied.
    pub const DELAY_DECLARED: u32 = 1 << 9;
}

impl PlantState {
    /// The age of the command applied over the period that produced this
    /// state (`applied_age`), when the state reports one
    /// (`APPLIED_REPORTED`).
    pub fn applied(&self) -> Option<u32> {
        (self.flags & state_flags::APPLIED_REPORTED != 0).then_some(self.applied_age)
    }

    /// Every floating-point field is finite.
    pub fn is_finite(&self) -> bool {
        let arrays = [self.q, self.dq, self.ee, self.ee_vel, self.force];
        self.t.is_finite()
            && self.f_n.is_finite()
            && self.penetration.is_finite()
            && arrays.iter().flatten().all(|x| x.is_finite())
    }
}

impl JointCommand {
    /// Every floating-point field is finite.
    pub fn is_finite(&self) -> bool {
        self.tau.iter().all(|x| x.is_finite())
    }

    /// The plant's checks of a command, in order: finite torque; a tick no
    /// older than the last command applied (`last_applied`); a tick not beyond
    /// the newest state published (`newest_state`: a command answers a state);
    /// a stamp no more than [`FUTURE_TOLERANCE_NS`] ahead of `now_ns` (both on
    /// `CLOCK_MONOTONIC`).
    pub fn check(
        &self,
        last_applied: Option<u64>,
        newest_state: u64,
        now_ns: u64,
    ) -> Result<(), CommandReject> {
        if !self.is_finite() {
            return Err(CommandReject::NonFinite);
        }
        if let Some(last) = last_applied {
            if self.tick < last {
                return Err(CommandReject::Backwards {
                    tick: self.tick,
                    last,
                });
            }
        }
        if self.tick > newest_state {
            return Err(CommandReject::AheadOfState {
                tick: self.tick,
                newest_state,
            });
        }
        if self.stamp_ns > now_ns.saturating_add(FUTURE_TOLERANCE_NS) {
            return Err(CommandReject::FromTheFuture {
                ahead_ns: self.stamp_ns - now_ns,
            });
        }
        Ok(())
    }
}

/// A sample stamped further ahead of the receiver's clock than this (ns) is
/// "from the future" and rejected (both stamps are `CLOCK_MONOTONIC`).
pub const FUTURE_TOLERANCE_NS: u64 = 100_000;

/// Why the plant rejected a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CommandReject {
    /// A torque is NaN or infinite.
    #[error("non-finite torque")]
    NonFinite,
    /// Older than the last command applied.
    #[error("tick {tick} older than the last applied command's {last}")]
    Backwards {
        /// The command's tick.
        tick: u64,
        /// The last applied command's tick.
        last: u64,
    },
    /// Answers a state that was never published.
    #[error("tick {tick} beyond the newest state published ({newest_state})")]
    AheadOfState {
        /// The command's tick.
        tick: u64,
        /// The newest state tick published.
        newest_state: u64,
    },
    /// Stamped ahead of the plant's clock.
    #[error("stamp {ahead_ns} ns in the future")]
    FromTheFuture {
        /// How far ahead (ns).
        ahead_ns: u64,
    },
}

#[cfg(test)]
mod command_check_tests {
    use super::*;

    fn cmd(tick: u64, stamp_ns: u64, tau: [f64; 2]) -> JointCommand {
        JointCommand {
            tick,
            stamp_ns,
            tau,
            ..JointCommand::default()
        }
    }

    #[test]
    fn a_command_answering_a_published_state_in_order_passes() {
        assert_eq!(cmd(5, 1_000, [1.0, -1.0]).check(Some(4), 5, 1_000), Ok(()));
        assert_eq!(cmd(5, 1_000, [1.0, -1.0]).check(Some(5), 9, 2_000), Ok(()));
        assert_eq!(cmd(0, 0, [0.0; 2]).check(None, 0, 0), Ok(()));
    }

    #[test]
    fn each_bad_command_is_rejected_naming_why() {
        assert_eq!(
            cmd(5, 0, [f64::NAN, 0.0]).check(None, 5, 0),
            Err(CommandReject::NonFinite)
        );
        assert_eq!(
            cmd(3, 0, [0.0; 2]).check(Some(4), 5, 0),
            Err(CommandReject::Backwards { tick: 3, last: 4 })
        );
        assert_eq!(
            cmd(7, 0, [0.0; 2]).check(Some(4), 5, 0),
            Err(CommandReject::AheadOfState {
                tick: 7,
                newest_state: 5
            })
        );
        let now = 1_000_000;
        assert_eq!(
            cmd(5, now + FUTURE_TOLERANCE_NS + 1, [0.0; 2]).check(None, 5, now),
            Err(CommandReject::FromTheFuture {
                ahead_ns: FUTURE_TOLERANCE_NS + 1
            })
        );
        assert_eq!(
            cmd(5, now + FUTURE_TOLERANCE_NS, [0.0; 2]).check(None, 5, now),
            Ok(())
        );
        let msg = CommandReject::AheadOfState {
            tick: 7,
            newest_state: 5,
        }
        .to_string();
        assert!(msg.contains("beyond the newest state"), "{msg}");
    }
}
