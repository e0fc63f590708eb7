//! The rules that keep the arm safe, as pure state machines: no IPC, no
//! clock (the caller passes the time), no allocation.
//!
//! * [`CommandGuard`]: the plant's side. Which command to take (the
//!   contract's [`JointCommand::check`](contract::msg::JointCommand::check) plus
//!   the `state_stamp_ns` match), the clamp to `controller.torque_limit`, the
//!   hold of the last command, the command timeout and `SAFE_STOP` that give
//!   the safe torque `−safe_damping · q̇`, and the device force limit that
//!   gives it for good. `plant_sim`, `hwio_template`, the in-process
//!   simulation and the fault simulation (`fnnpid sim`) all run this one.
//! * [`InputPolicy`]: the controller's side. What a tick does with what it
//!   received: step the law on a fresh state, hold the last command, command
//!   the safe output, or give up (plant lost). The controller's loop and the
//!   fault simulation both run this one.
//! * [`Envelope`]: the safety envelope (`[safety]`): the limits on force,
//!   force error, tracking error, joint speed and torque saturation that the
//!   controller checks on every tick that steps the law, and that end the
//!   run with the safe stop when one is broken for its hold. The
//!   controller's loop, the in-process simulation and the logger run this
//!   one.
//!
//! `shared/cases/safety.toml` is a table of cases both are tested against,
//! and the Python plant (`python/command_guard.py`) with them.
//!
//! A crate of its own (on the pure `contract` and `scenario`) so that the
//! rules build without iceoryx2; `shared::safety` re-exports it.
#![deny(missing_docs)]

pub mod command_guard;
pub mod envelope;
pub mod input_policy;

pub use command_guard::{Applied, CommandGuard, ForceTrip, Refusal, STAMP_RING};
pub use envelope::{Envelope, Limit, Peaks, Reading, Violation};
pub use input_policy::{Decision, Input, InputPolicy};
