//! The realtime plant of a run with faults: the commands on their way to it
//! ([`InFlight`]) and the plant behind its command guard ([`RealtimePlant`]).

use nalgebra::Vector2;
use plant_sim::{Plant, PlantSample};
use shared::msg::{command_flags as cf, JointCommand};
use shared::safety::CommandGuard;
use shared::Scenario;

/// A command on its way to the plant.
#[derive(Debug, Clone, Copy)]
pub(super) struct InFlight {
    /// The release that sent it.
    pub(super) release: u64,
    /// The tick of the state it answers, as its `JointCommand::tick` would
    /// be in a process run (a held or safe command repeats the last one's).
    pub(super) answers: u64,
    pub(super) tau: Vector2<f64>,
    pub(super) flags: u32,
    /// The period it reaches the plant.
    pub(super) arrives: u64,
}

/// The flags of the controller's last command, its safe stop.
pub(super) const STOP_FLAGS: u32 = cf::SAFE_STOP | cf::SAFE | cf::FINAL;

impl InFlight {
    /// The controller's safe stop ([`STOP_FLAGS`]) sent at `release` with
    /// the safe output `tau`, reaching the plant at `arrives`.
    pub(super) fn safe_stop(release: u64, answers: u64, tau: Vector2<f64>, arrives: u64) -> Self {
        Self {
            release,
            answers,
            tau,
            flags: STOP_FLAGS,
            arrives,
        }
    }
}

/// The realtime plant around [`Plant`]: each period it offers the commands
/// that arrived to the plant's [`CommandGuard`] (as
/// `plant_sim::process::run_realtime` does) and applies the guard's torque.
pub(super) struct RealtimePlant {
    plant: Plant,
    /// The samples produced, by tick.
    pub(super) samples: Vec<PlantSample>,
    /// The release each sample becomes visible to the controller at.
    pub(super) visible_from: Vec<u64>,
    /// The torque applied from sample k to k+1.
    pub(super) applied: Vec<Vector2<f64>>,
    guard: CommandGuard,
    /// Commands arriving up to this period were offered.
    delivered: u64,
    /// Plant steps in the plant's own safe behaviour.
    pub(super) plant_safe: u64,
}

impl RealtimePlant {
    /// The plant of `scenario` with its first sample, visible from release
    /// `visible_from`; room for `cap` samples.
    pub(super) fn new(scenario: &Scenario, cap: usize, visible_from: u64) -> Self {
        let first = Plant::new(scenario);
        let mut plant = RealtimePlant {
            samples: Vec::with_capacity(cap),
            visible_from: Vec::with_capacity(cap),
            applied: Vec::with_capacity(cap),
            guard: CommandGuard::for_scenario(scenario),
            delivered: 0,
            plant_safe: 0,
            plant: first,
        };
        plant.samples.push(plant.plant.sample());
        plant.visible_from.push(visible_from);
        plant
    }

    /// Steps until sample `upto` exists; every sample produced now is
    /// published at period `now` (visible `late` releases later).
    pub(super) fn catch_up(
        &mut self,
        upto: u64,
        now: u64,
        cmds: &[InFlight],
        late: impl Fn(u64) -> u64,
    ) {
        while (self.samples.len() as u64) <= upto {
            let k = self.samples.len() as u64;
            // The commands that arrived since the last step, in release
            // order. A command carries its release as tick, and has no stamps:
            // the guard refuses one older than the one applied, as the
            // realtime plant refuses out-of-order commands.
            for c in cmds
                .iter()
                .filter(|c| c.arrives > self.delivered && c.arrives <= now)
            {
                let cmd = JointCommand {
                    tick: c.release,
                    tau: [c.tau.x, c.tau.y],
                    flags: c.flags,
                    ..JointCommand::default()
                };
                let _ = self.guard.offer(&cmd, u64::MAX, 0, k);
            }
            self.delivered = self.delivered.max(now);
            let last = self.plant.sample();
            let a = self.guard.torque(k, [last.dq.x, last.dq.y], last.f_n);
            if a.safe {
                self.plant_safe += 1;
            }
            // The guard knows the command by its release; the state reports
            // the tick that command answers.
            let answers = a.command_tick.and_then(|r| {
                cmds.binary_search_by_key(&r, |c| c.release)
                    .ok()
                    .map(|i| cmds[i].answers)
            });
            let applied = Vector2::new(a.tau[0], a.tau[1]);
            self.applied.push(applied);
            self.plant.step_command(applied, answers);
            self.samples.push(self.plant.sample());
            self.visible_from.push(now.saturating_add(late(k)));
        }
    }
}
