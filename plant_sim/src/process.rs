//! The plant process's device: the pure [`Plant`] behind [`device::Device`].
//! The loops, the command guard, the handshake and the applied-command
//! report are the `device` crate's, as for every device.

use device::{BoxError, Device, Mode};
use nalgebra::Vector2;
use plant_sim::Plant;
use shared::msg::PlantState;
use shared::safety::Applied;

/// The plant's two loops (`--mode`). There is no triggered loop: in a
/// triggered run the device owns the clock, which is what the realtime loop
/// does ([`Mode::plant_sim_mode`], by which the launcher starts it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantLoop {
    /// State `k` out, command `k` in, step: simulated time.
    Lockstep,
    /// A fixed-rate loop on `CLOCK_MONOTONIC`.
    Realtime,
}

impl PlantLoop {
    /// `--mode`: `lockstep` or `realtime`; `triggered` is refused with what
    /// to run instead.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s.parse::<Mode>()? {
            Mode::Lockstep => Ok(Self::Lockstep),
            Mode::Realtime => Ok(Self::Realtime),
            Mode::Triggered => Err(format!(
                "`{s}`: plant_sim has no triggered mode (run `realtime`: a triggered controller follows it)"
            )),
        }
    }

    /// The device loop that serves it.
    pub fn mode(self) -> Mode {
        match self {
            Self::Lockstep => Mode::Lockstep,
            Self::Realtime => Mode::Realtime,
        }
    }
}

/// The simulated arm as a device: a read is the plant's sample, a write
/// integrates one period ([`Plant::step_command`], which carries the
/// command's tick through the device's command delay and reports it).
pub struct SimulatedArm(pub Plant);

impl Device for SimulatedArm {
    fn read(&mut self) -> Result<PlantState, BoxError> {
        // The loop stamps it and sets its own flags.
        Ok(self.0.sample().to_state(0, 0))
    }

    fn write(&mut self, out: &Applied) -> Result<(), BoxError> {
        let tau = Vector2::new(out.tau[0], out.tau[1]);
        self.0.step_command(tau, out.command_tick);
        Ok(())
    }

    fn applied_command(&mut self, _written: Option<u64>) -> Option<u64> {
        self.0.sample().applied_tick
    }
}
