//! `hwio_template`: a hardware I/O process for the fnnpid controller, complete
//! but for two functions — `read` and `write` of the [`Device`] below — which
//! talk to the device. Everything else (the contract's ports and start-up
//! handshake, the clock, command validation, the command timeout with its
//! safe torque, the stop on SIGTERM/SIGINT) is the `device` crate's loop, the
//! same `plant_sim` runs, and `cli.rs` around it; both work as they are: out of the box the two functions drive
//! a built-in loopback "device" (a small two-link arm pressing on a spring
//! surface, [`Loopback`]), so the real `controller` and `logger` close the
//! loop with it before a line is changed.
//!
//! ```text
//! hwio_template --scenario FILE --prefix PREFIX [--clock device|lockstep] [--wait-subscribers N]
//! hwio_template --scenario FILE --prefix PREFIX --mode lockstep|realtime|triggered [--wait-subscribers N]
//! ```
//!
//! `--mode` is what `fnnpid run --plant` passes: `lockstep` is `--clock
//! lockstep`, `realtime` and `triggered` are `--clock device`.
//!
//! * `--clock device` (default): the device owns the clock. One cycle per
//!   control period on absolute `CLOCK_MONOTONIC` deadlines (on real hardware:
//!   wait for the device's own cycle instead: `Device::wait_cycle`): read the
//!   sensors, publish the state, wait for the command answering it until
//!   `device::COMMAND_WINDOW` of the period has passed, write the actuators
//!   (the device loop's triggered mode). Run the
//!   controller with `--mode triggered` (it releases on each new state) or
//!   `--mode realtime` (it keeps its own clock).
//! * `--clock lockstep`: no clock; publish state `k`, wait for command `k`
//!   (up to `runtime.lockstep_timeout_ms`; a valid answer to another tick is
//!   rejected, a `SAFE_STOP` ends the run with exit 1), apply it. Controller
//!   `--mode lockstep`.
//!
//! Safety, in every mode (docs/SAFETY.md, docs/CONTRACT.md), is
//! [`shared::safety::CommandGuard`], the same guard `plant_sim` runs:
//! * a command is *rejected* (counted, never applied) when a torque is not
//!   finite, when it answers a tick this process has not published yet, when it
//!   is older than the last one applied, or when its `state_stamp_ns` is not the
//!   stamp this process published for that tick (a command of another run);
//! * torques beyond `controller.torque_limit` are clamped (counted);
//! * after `runtime.command_timeout_ticks` cycles without a fresh command, on
//!   a command flagged `SAFE_STOP`, or for good once the measured normal
//!   force passes `safety.device_force_limit_n`, the device gets the safe torque (zero plus joint damping
//!   `runtime.safe_damping`) and the state carries `SAFE_MODE`;
//! * every state says which command was applied over the period that
//!   produced it (`applied_age`, flag `APPLIED_REPORTED`), from
//!   `Device::applied_command`;
//! * a device force limit trip is printed when the loop ends;
//! * SIGTERM/SIGINT: the safe torque is written once more, the process says
//!   `hwio: stopping: …` and drops its ports (peers see the `state` publisher
//!   go); a command flagged `FINAL` ends the run the same way after it is applied.
//!
//! Ready announcement: ports are created `command` subscriber first, then the
//! `state` publisher; the process waits until a controller's `command` publisher
//! exists and `state` has `--wait-subscribers` subscribers, then prints
//! `hwio: ready: prefix …` and publishes state 0.
//!
//! Exit codes: 0 run ended (FINAL or all ticks), 1 run-time failure, 2 bad
//! arguments or scenario, 130/143 stopped by SIGINT/SIGTERM.

mod cli;

use std::process::ExitCode;

use device::{BoxError, Device};
use nalgebra::Vector2;
use shared::msg::PlantState;
use shared::safety::Applied;
use shared::Scenario;

fn main() -> ExitCode {
    cli::main(Loopback::new)
}

// ============================================================================
// EDIT HERE: the two functions that talk to your device.
// ============================================================================

impl Device for Loopback {
    /// EDIT ME (1 of 2): read the device's sensors once, at the start of a
    /// cycle, into the contract's state message ([`PlantState`], its units
    /// and frame): `q`, `dq`, `ee`, `ee_vel`, `force`, `f_n`, and
    /// `state_flags::FORCE_CLIPPED` in `flags` if the force sensor clipped.
    /// Leave the other fields at their defaults: the loop sets them.
    ///
    /// Called once per cycle, on the loop thread, right after `wait_cycle`.
    /// Keep it short and non-allocating. Return an error only for a failure
    /// the run cannot survive (the loop then writes the safe torque and stops).
    ///
    /// The template's version reads the loopback model, which advances by one
    /// control period of its own time on each read.
    fn read(&mut self) -> Result<PlantState, BoxError> {
        self.advance();
        Ok(self.sensors())
    }

    /// EDIT ME (2 of 2): write joint torques (N·m, counter-clockwise positive)
    /// to the device's actuators: `out.tau`. `out.safe` is true when this is
    /// the safe torque (command timeout, safe stop, shutdown) rather than a
    /// controller command: a real device may switch to its own brake or hold
    /// mode then.
    ///
    /// Called once per cycle and once more when the process stops; the torque
    /// was already validated and clamped to `controller.torque_limit`.
    fn write(&mut self, out: &Applied) -> Result<(), BoxError> {
        self.tau = Vector2::new(out.tau[0], out.tau[1]);
        Ok(())
    }

    // A device that applies a command later than the cycle it is written in
    // (a drive that takes it one or more cycles after the write) also
    // implements `fn applied_command(&mut self, written: Option<u64>) ->
    // Option<u64>`: the tick of the command it applied over the period the
    // last reading comes from. The default, `written`, is this loopback's
    // (it applies each torque at once); every state reports it
    // (`applied_age`), and the controller measures the loop delay from it.
    //
    // On real hardware with its own cycle (EtherCAT distributed clocks, a
    // robot streaming at 1 kHz), also implement `fn wait_cycle(&mut self,
    // deadline_ns: u64) -> u64`: block until the device's next cycle and
    // return `CLOCK_MONOTONIC` (`device::now_ns()`) at that instant; the
    // deadline is then only the fallback for a device that went silent. The
    // default sleeps until the deadline.
    //
    // The lifecycle hooks `configure`, `activate`, `deactivate` and
    // `on_error` (enable the drives, disable them, …) do nothing by default.
}

// ============================================================================
// The built-in loopback device: delete it with the two functions above.
// ============================================================================

/// A small model standing in for the device: the scenario's two-link arm,
/// integrated with semi-implicit Euler in 10 substeps per period, pressing on
/// the scenario's surface (linear spring-damper, never pulling). Deterministic,
/// and different enough from `plant_sim` to show that the controller does not
/// care who is behind the contract.
pub struct Loopback {
    arm: plant_sim::model::Arm,
    surface: plant_sim::contact::Surface,
    q: Vector2<f64>,
    dq: Vector2<f64>,
    /// Torque last written by `write`.
    pub tau: Vector2<f64>,
    dt: f64,
    substeps: u32,
    first: bool,
}

impl Loopback {
    /// The device in the scenario's initial state.
    pub fn new(scenario: &Scenario) -> Self {
        let substeps = 10;
        Self {
            arm: plant_sim::model::Arm::new(&scenario.arm),
            surface: plant_sim::contact::Surface::new(&scenario.surface),
            q: Vector2::from(scenario.initial.q),
            dq: Vector2::from(scenario.initial.dq),
            tau: Vector2::zeros(),
            dt: scenario.timing.period_s / f64::from(substeps),
            substeps,
            first: true,
        }
    }

    /// Moves the model one period ahead under the last torque (not on the
    /// first read: that one is the initial state).
    fn advance(&mut self) {
        if std::mem::take(&mut self.first) {
            return;
        }
        for _ in 0..self.substeps {
            let ee = self.arm.fk(&self.q);
            let v = self.arm.ee_velocity(&self.q, &self.dq);
            let contact = self.surface.force(&ee, &v);
            let jt = self.arm.jacobian(&self.q).transpose();
            let total = self.tau + jt * contact.force;
            let ddq = self.arm.forward_dynamics(&self.q, &self.dq, &total);
            self.dq += ddq * self.dt;
            self.q += self.dq * self.dt;
        }
    }

    fn sensors(&self) -> PlantState {
        let ee = self.arm.fk(&self.q);
        let v = self.arm.ee_velocity(&self.q, &self.dq);
        let c = self.surface.force(&ee, &v);
        PlantState {
            q: self.q.into(),
            dq: self.dq.into(),
            ee: ee.into(),
            ee_vel: v.into(),
            force: c.force.into(),
            f_n: c.normal,
            ..PlantState::default()
        }
    }
}
