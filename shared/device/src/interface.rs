//! [`Device`]: what a device implements, in the manner of ros2_control's
//! `SystemInterface` (`read`, `write`, lifecycle hooks).

use shared::clock::{now_ns, sleep_until};
use shared::msg::PlantState;
use shared::safety::Applied;
use shared::Scenario;

use crate::{BoxError, LoopError};

/// A device behind the contract. The loop calls, per cycle: [`wait_cycle`]
/// (realtime and triggered), [`read`], [`applied_command`], then [`write`];
/// around the loop: [`configure`] before the ports open, [`activate`] after
/// the handshake, [`write`] of the safe torque and [`deactivate`] once it
/// ends (and [`on_error`] before them when it fails).
///
/// [`wait_cycle`]: Device::wait_cycle
/// [`read`]: Device::read
/// [`applied_command`]: Device::applied_command
/// [`write`]: Device::write
/// [`configure`]: Device::configure
/// [`activate`]: Device::activate
/// [`deactivate`]: Device::deactivate
/// [`on_error`]: Device::on_error
pub trait Device {
    /// Reads the sensors once, at the start of a cycle, into the contract's
    /// state message, in its units and frame (docs/CONTRACT.md,
    /// `PlantState`): `q`, `dq`, `ee`, `ee_vel`, `force`, `f_n`,
    /// `penetration` (0 where it is not measured) and
    /// `state_flags::FORCE_CLIPPED` in `flags` when the force reading hit
    /// the sensor's range. The loop sets the rest (`tick`, `stamp_ns`, `t`,
    /// its own flags, `applied_age`). Keep it short and non-allocating; an
    /// error ends the run (the loop then writes the safe torque).
    fn read(&mut self) -> Result<PlantState, BoxError>;

    /// Writes joint torques (N·m, counter-clockwise positive) for the
    /// period from the last reading on, already validated and clamped to
    /// `controller.torque_limit`: `out.tau`; `out.safe` for the safe torque
    /// (command timeout, safe stop, force limit, shutdown); `out.command_tick`
    /// the tick of the command it is (`None` for the safe torque and before
    /// the first command). Called once per cycle, and once more with the
    /// safe torque when the loop ends.
    fn write(&mut self, out: &Applied) -> Result<(), BoxError>;

    /// The command applied over the period that produced the reading just
    /// taken, by the tick it answers: the state reports it (`applied_age`,
    /// `APPLIED_REPORTED`), which is how the controller measures the loop
    /// delay. `written` is the command written for that period. The default,
    /// `written`, is right for a device that applies what it is written at
    /// once; a device that applies a command later returns the one it
    /// applied; `None` when it cannot tell.
    fn applied_command(&mut self, written: Option<u64>) -> Option<u64> {
        written
    }

    /// Waits for the next cycle and returns `CLOCK_MONOTONIC` then. The
    /// default sleeps until `deadline_ns`; a device with its own cycle
    /// blocks on it instead (the deadline is then the fallback).
    fn wait_cycle(&mut self, deadline_ns: u64) -> u64 {
        sleep_until(deadline_ns);
        now_ns()
    }

    /// Before the ports open: set the device up for `scenario`.
    fn configure(&mut self, scenario: &Scenario) -> Result<(), BoxError> {
        let _ = scenario;
        Ok(())
    }

    /// After the handshake, right before the first cycle (enable drives).
    fn activate(&mut self) -> Result<(), BoxError> {
        Ok(())
    }

    /// After the loop and its last safe write (disable drives).
    fn deactivate(&mut self) -> Result<(), BoxError> {
        Ok(())
    }

    /// The loop failed with `error`; called before the safe write.
    fn on_error(&mut self, error: &LoopError) {
        let _ = error;
    }
}
