//! The plant's command guard: accept or refuse, clamp, hold, time out.
//!
//! Per cycle the plant (or device process) calls, in this order:
//! [`CommandGuard::published`] for each state it publishes (tick and stamp),
//! [`CommandGuard::offer`] (or [`check`](CommandGuard::check) then
//! [`accept`](CommandGuard::accept)) for each command received, then
//! [`CommandGuard::torque`] for the torque to apply in that cycle, with the
//! joint velocities and the measured normal force of the state the cycle
//! starts from. [`Applied::command_tick`] says which command's torque it is:
//! what the device reports as `applied_age` on the state this torque
//! produces.
//!
//! The rule, in one place:
//! * a command is refused when [`JointCommand::check`] refuses it (non-finite
//!   torque, tick older than the last accepted one, tick beyond the newest
//!   state published, stamp from the future), or when its `state_stamp_ns` is
//!   not 0 and is not the stamp published for its tick (a command of another
//!   run or another plant);
//! * an accepted command's torques beyond `torque_limit` are clamped to it;
//! * the last accepted torque is held until a newer command is accepted;
//! * more than `timeout` cycles after the last accepted command (the start of
//!   the run counts as cycle 0), or once a command flagged `SAFE_STOP` was
//!   accepted (it stays), the torque is the safe one, `−safe_damping · q̇`;
//! * the device force limit (`safety.device_force_limit_n`, 0: off): from the
//!   first cycle whose measured normal force is above it (or not a number),
//!   the torque is the safe one for the rest of the run, whatever is
//!   commanded ([`force_trip`](CommandGuard::force_trip) says when and why);
//! * a command flagged `FINAL` marks the end of the run ([`final_seen`](CommandGuard::final_seen)).

use contract::msg::{command_flags as cf, CommandReject, JointCommand};
use scenario::RuntimeSpec;
use scenario::Scenario;

/// Stamps of the last published states kept to match commands against (by
/// tick modulo this). A command answering an older state is not stamp-checked.
pub const STAMP_RING: usize = 64;

/// Why the guard refused a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// The contract's check ([`JointCommand::check`]).
    #[error(transparent)]
    Contract(#[from] CommandReject),
    /// `state_stamp_ns` is not the stamp published for that tick.
    #[error("state_stamp_ns {got} is not the stamp {published} published for tick {tick} (a command of another run)")]
    ForeignStamp {
        /// The command's tick.
        tick: u64,
        /// The stamp published for that tick.
        published: u64,
        /// The command's `state_stamp_ns`.
        got: u64,
    },
}

/// The torque of one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Applied {
    /// Joint torques to apply (N·m).
    pub tau: [f64; 2],
    /// This is the safe torque (timeout, safe stop or the device force
    /// limit): the state carries `SAFE_MODE`.
    pub safe: bool,
    /// The tick of the command whose torque this is; `None` for the safe
    /// torque and before the first command (zero torque). The state this
    /// cycle produces reports it (`applied_age`, `APPLIED_REPORTED`).
    pub command_tick: Option<u64>,
}

/// The device force limit was passed: the safe torque from that cycle on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceTrip {
    /// The cycle given to [`CommandGuard::torque`] when the force passed
    /// the limit.
    pub tick: u64,
    /// The measured normal force (N).
    pub f_n: f64,
    /// The limit (N).
    pub limit: f64,
}

impl std::fmt::Display for ForceTrip {
    /// `device force limit: f_n 163.2 N > 150 N at tick 1234, safe torque
    /// from here on` (a plant prints it after `plant: ` once).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "device force limit: f_n {:.1} N > {} N at tick {}, safe torque from here on",
            self.f_n, self.limit, self.tick
        )
    }
}

/// The plant's command guard. See the module documentation for the rule.
#[derive(Debug, Clone)]
pub struct CommandGuard {
    stamps: [(u64, u64); STAMP_RING],
    last_applied: Option<u64>,
    tau: [f64; 2],
    last_fresh: u64,
    timeout: u64,
    torque_limit: f64,
    safe_damping: f64,
    force_limit: f64,
    force_trip: Option<ForceTrip>,
    safe_stop: bool,
    final_seen: bool,
}

impl CommandGuard {
    /// A guard with the command timeout `timeout` (cycles), the clamp
    /// `torque_limit` (N·m) and the safe damping (N·m·s/rad); no force
    /// limit ([`with_force_limit`](Self::with_force_limit)).
    pub fn new(timeout: u64, torque_limit: f64, safe_damping: f64) -> Self {
        Self {
            stamps: [(u64::MAX, 0); STAMP_RING],
            last_applied: None,
            tau: [0.0; 2],
            last_fresh: 0,
            timeout,
            torque_limit,
            safe_damping,
            force_limit: 0.0,
            force_trip: None,
            safe_stop: false,
            final_seen: false,
        }
    }

    /// The same guard with the device force limit `limit_n` (N; 0 or less:
    /// off).
    pub fn with_force_limit(mut self, limit_n: f64) -> Self {
        self.force_limit = limit_n;
        self
    }

    /// The guard of a scenario: `runtime.command_timeout_ticks`,
    /// `controller.torque_limit`, `runtime.safe_damping`,
    /// `safety.device_force_limit_n`.
    pub fn for_scenario(scenario: &Scenario) -> Self {
        Self::for_runtime(&scenario.runtime, scenario.controller.torque_limit)
            .with_force_limit(scenario.safety.device_force_limit_n)
    }

    /// The guard of `runtime.command_timeout_ticks`, `torque_limit` and
    /// `runtime.safe_damping`, without a force limit.
    pub fn for_runtime(rt: &RuntimeSpec, torque_limit: f64) -> Self {
        Self::new(
            u64::from(rt.command_timeout_ticks),
            torque_limit,
            rt.safe_damping,
        )
    }

    /// Remembers that state `tick` was published with `stamp_ns`.
    pub fn published(&mut self, tick: u64, stamp_ns: u64) {
        self.stamps[(tick % STAMP_RING as u64) as usize] = (tick, stamp_ns);
    }

    /// Would `c` be accepted, with states up to `newest_state` published and
    /// the clock at `now_ns`? Changes nothing.
    pub fn check(&self, c: &JointCommand, newest_state: u64, now_ns: u64) -> Result<(), Refusal> {
        c.check(self.last_applied, newest_state, now_ns)?;
        let (t, stamp) = self.stamps[(c.tick % STAMP_RING as u64) as usize];
        if c.state_stamp_ns != 0 && t == c.tick && stamp != c.state_stamp_ns {
            return Err(Refusal::ForeignStamp {
                tick: c.tick,
                published: stamp,
                got: c.state_stamp_ns,
            });
        }
        Ok(())
    }

    /// Takes a command that passed [`check`](Self::check) at `cycle`; returns
    /// how many of its torques were clamped.
    pub fn accept(&mut self, c: &JointCommand, cycle: u64) -> u32 {
        let lim = self.torque_limit;
        let mut clamped = 0;
        let mut tau = c.tau;
        for x in &mut tau {
            if x.abs() > lim {
                *x = x.clamp(-lim, lim);
                clamped += 1;
            }
        }
        self.last_applied = Some(c.tick);
        self.tau = tau;
        self.last_fresh = cycle;
        self.safe_stop |= c.flags & cf::SAFE_STOP != 0;
        self.final_seen |= c.flags & cf::FINAL != 0;
        clamped
    }

    /// [`check`](Self::check), then [`accept`](Self::accept) when it passes.
    pub fn offer(
        &mut self,
        c: &JointCommand,
        newest_state: u64,
        now_ns: u64,
        cycle: u64,
    ) -> Result<u32, Refusal> {
        self.check(c, newest_state, now_ns)?;
        Ok(self.accept(c, cycle))
    }

    /// The torque for `cycle`, with the joint velocities `dq` (for the safe
    /// torque) and the measured normal force `f_n` (N, for the force limit)
    /// of the state the cycle starts from.
    pub fn torque(&mut self, cycle: u64, dq: [f64; 2], f_n: f64) -> Applied {
        // A force that is not a number is not within the limit either.
        let beyond = f_n > self.force_limit || f_n.is_nan();
        if self.force_limit > 0.0 && self.force_trip.is_none() && beyond {
            self.force_trip = Some(ForceTrip {
                tick: cycle,
                f_n,
                limit: self.force_limit,
            });
        }
        let timed_out = cycle.saturating_sub(self.last_fresh) > self.timeout;
        if self.safe_stop || self.force_trip.is_some() || timed_out {
            Applied {
                tau: self.safe_torque(dq),
                safe: true,
                command_tick: None,
            }
        } else {
            Applied {
                tau: self.tau,
                safe: false,
                command_tick: self.last_applied,
            }
        }
    }

    /// When and why the device force limit was passed, once it was (the
    /// torque is the safe one from then on).
    pub fn force_trip(&self) -> Option<ForceTrip> {
        self.force_trip
    }

    /// Zero torque plus joint damping: `−safe_damping · q̇`.
    pub fn safe_torque(&self, dq: [f64; 2]) -> [f64; 2] {
        [-dq[0] * self.safe_damping, -dq[1] * self.safe_damping]
    }

    /// A command flagged `SAFE_STOP` was accepted: the safe torque from now on.
    pub fn safe_stop(&self) -> bool {
        self.safe_stop
    }

    /// A command flagged `FINAL` was accepted: the run ends after this cycle.
    pub fn final_seen(&self) -> bool {
        self.final_seen
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(tick: u64, stamp: u64, tau: [f64; 2]) -> JointCommand {
        JointCommand {
            tick,
            state_stamp_ns: stamp,
            tau,
            ..JointCommand::default()
        }
    }

    #[test]
    fn refuses_bad_commands_naming_why() {
        let mut g = CommandGuard::new(20, 20.0, 2.0);
        g.published(3, 100);
        assert_eq!(
            g.check(&cmd(3, 100, [f64::NAN, 0.0]), 3, 0),
            Err(Refusal::Contract(CommandReject::NonFinite))
        );
        assert_eq!(
            g.check(&cmd(3, 999, [0.0, 0.0]), 3, 0),
            Err(Refusal::ForeignStamp {
                tick: 3,
                published: 100,
                got: 999
            })
        );
        assert_eq!(g.offer(&cmd(3, 100, [1.0, 2.0]), 3, 0, 3), Ok(0));
        assert_eq!(
            g.check(&cmd(2, 0, [0.0, 0.0]), 3, 0),
            Err(Refusal::Contract(CommandReject::Backwards {
                tick: 2,
                last: 3
            }))
        );
        // A tick whose stamp is no longer remembered is not stamp-checked.
        assert_eq!(g.check(&cmd(4, 7, [0.0, 0.0]), 4, 0), Ok(()));
    }

    #[test]
    fn clamps_holds_and_times_out_to_the_safe_torque() {
        let mut g = CommandGuard::new(3, 20.0, 2.0);
        let dq = [1.0, -2.0];
        assert_eq!(
            g.torque(0, dq, 0.0),
            Applied {
                tau: [0.0, 0.0],
                safe: false,
                command_tick: None
            },
            "zero torque before any command, and no command's"
        );
        assert_eq!(g.accept(&cmd(0, 0, [50.0, -1.0]), 0), 1);
        assert_eq!(
            g.torque(3, dq, 0.0),
            Applied {
                tau: [20.0, -1.0],
                safe: false,
                command_tick: Some(0)
            }
        );
        assert_eq!(
            g.torque(4, dq, 0.0),
            Applied {
                tau: [-2.0, 4.0],
                safe: true,
                command_tick: None
            }
        );
        g.accept(
            &JointCommand {
                flags: cf::SAFE_STOP,
                ..cmd(1, 0, [3.0, 3.0])
            },
            5,
        );
        g.accept(&cmd(2, 0, [3.0, 3.0]), 6);
        assert!(
            g.torque(6, dq, 0.0).safe,
            "safe stop stays, even after a newer command"
        );
    }

    #[test]
    fn past_the_device_force_limit_the_torque_is_the_safe_one_for_good() {
        let mut g = CommandGuard::new(20, 20.0, 2.0).with_force_limit(150.0);
        let dq = [1.0, -2.0];
        g.accept(&cmd(7, 0, [3.0, 3.0]), 7);
        assert_eq!(
            g.torque(7, dq, 150.0).command_tick,
            Some(7),
            "at the limit is within"
        );
        assert_eq!(g.force_trip(), None);
        let a = g.torque(8, dq, 163.25);
        assert_eq!((a.tau, a.safe, a.command_tick), ([-2.0, 4.0], true, None));
        let trip = g.force_trip().expect("tripped");
        assert_eq!(
            trip.to_string(),
            "device force limit: f_n 163.2 N > 150 N at tick 8, safe torque from here on"
        );
        g.accept(&cmd(8, 0, [3.0, 3.0]), 9);
        assert!(g.torque(9, dq, 0.0).safe, "latched, whatever comes next");
        assert_eq!(
            g.force_trip().map(|t| t.tick),
            Some(8),
            "the first trip is kept"
        );
        // A force that is not a number is not within the limit; 0 is off.
        let mut g = CommandGuard::new(20, 20.0, 2.0).with_force_limit(150.0);
        assert!(g.torque(0, dq, f64::NAN).safe);
        let mut off = CommandGuard::new(20, 20.0, 2.0);
        assert!(!off.torque(0, dq, 1e9).safe && off.force_trip().is_none());
    }
}
