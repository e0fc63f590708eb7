//! The control laws, pure and unit-tested, with no I/O and no clock:
//!
//! * [`pid`]: the positional PID with conditional integration (anti-windup)
//!   and a filtered derivative;
//! * [`fuzzy`]: the Table 2 fuzzy tuner (Mamdani, exact centre of gravity);
//! * [`rbf`]: the RBF identifier network of eqs. (17)-(22);
//! * [`fnn_pid`]: how each channel's gains are set — fixed, fuzzy, or fuzzy
//!   refined online by the network — the only place where the three
//!   controllers differ;
//! * [`stiffness`]: the online stiffness estimate by which the adaptive laws
//!   scale their force gains;
//! * [`delay`]: the loop delay, measured online, and the schedule of the
//!   trajectory channel's gains on it;
//! * [`recovery`]: the window after a gap, a tick jump or the device's safe
//!   torque in which the laws come back without a bump.
//!
//! A crate of its own, on the pure `arm` and `scenario` crates and nalgebra,
//! so the laws build and test without iceoryx2; `controller::law`
//! re-exports it.
#![deny(missing_docs)]
// Numerical code over parallel fixed-size arrays reads best with indices.
#![allow(clippy::needless_range_loop)]

pub mod delay;
pub mod fnn_pid;
pub mod fuzzy;
pub mod pid;
pub mod rbf;
pub mod recovery;
pub mod stiffness;
