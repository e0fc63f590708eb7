//! Where `fnnpid run` places its children on the CPUs.
//!
//! In lockstep the plant and the controller hand each tick over by polling
//! (`runtime.poll_spin_ns` of busy-polling, then `sched_yield`), and the
//! logger formats every row as fast as they produce them: three busy
//! processes. On fewer than four CPUs the launcher places them:
//!
//! * the plant and the controller each on a CPU of its own (the controller on
//!   `runtime.cpu` when set, else the last one; the plant on the first other
//!   one), so each hand-over is a busy-polled read of shared memory instead of
//!   a context switch;
//! * the logger and the launcher on the CPUs left, or, on two CPUs, wherever
//!   the scheduler finds room: the logger sleeps between its batches and must
//!   keep up (its buffer is finite, and a lockstep log loses nothing).
//!
//! Measured on the 2-CPU VM (docs/BENCHMARKS.md, "Lockstep placement"): the
//! pair split with a 20 µs spin ran 81–94 k ticks/s with the logger
//! unpinned, against 49–79 k with the pair sharing one CPU (the placement
//! before, where every hand-over is a context switch).
//!
//! The CPU sets themselves are `shared::affinity`'s (what the launcher may
//! use, the set a child is started on, pinning the launcher).
//!
//! On a clock nothing is pinned: the plant and the controller each sleep most
//! of a period, and pinning them (together, or the controller alone) measured
//! worse than leaving them to the scheduler.

use crate::launch::Mode;

/// CPUs for each child and for the launcher; `None`: not pinned.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Placement {
    /// The plant's CPU.
    pub plant: Option<Vec<usize>>,
    /// The controller's CPU.
    pub controller: Option<Vec<usize>>,
    /// The logger's and the launcher's CPUs.
    pub others: Option<Vec<usize>>,
}

/// Below this many usable CPUs lockstep pins the pair.
pub const PLACE_BELOW_CPUS: usize = 4;

impl Placement {
    /// No pinning.
    pub fn none() -> Self {
        Self {
            plant: None,
            controller: None,
            others: None,
        }
    }

    /// The placement for `mode` on the usable CPUs `cpus` (ascending), with
    /// the controller's `runtime.cpu` when set.
    pub fn choose(mode: Mode, cpus: &[usize], controller_cpu: Option<usize>) -> Self {
        if mode != Mode::Lockstep || cpus.len() < 2 || cpus.len() >= PLACE_BELOW_CPUS {
            return Self::none();
        }
        let ctrl = match controller_cpu {
            Some(c) if cpus.contains(&c) => c,
            Some(_) => return Self::none(),
            None => cpus[cpus.len() - 1],
        };
        let mut rest = cpus.iter().copied().filter(|&c| c != ctrl);
        let plant = rest.next().map(|c| vec![c]);
        let others: Vec<usize> = rest.collect();
        Self {
            plant,
            controller: Some(vec![ctrl]),
            others: (!others.is_empty()).then_some(others),
        }
    }

    /// One line for the launcher's output, when anything is pinned.
    pub fn describe(&self) -> Option<String> {
        let (plant, ctrl) = (self.plant.as_ref()?, self.controller.as_ref()?);
        let others = match &self.others {
            Some(o) => format!("CPU {}", list(o)),
            None => "not pinned".to_string(),
        };
        Some(format!(
            "lockstep placement: plant on CPU {}, controller on CPU {}, logger and launcher {others} \
             (fewer than {PLACE_BELOW_CPUS} CPUs: the three busy processes cannot each have one)",
            list(plant),
            list(ctrl),
        ))
    }
}

fn list(c: &[usize]) -> String {
    c.iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lockstep_on_two_cpus_splits_the_pair_and_leaves_the_logger_free() {
        let p = Placement::choose(Mode::Lockstep, &[0, 1], None);
        assert_eq!(p.plant, Some(vec![0]));
        assert_eq!(p.controller, Some(vec![1]));
        assert_eq!(p.others, None);
        let line = p.describe().unwrap();
        assert!(
            line.contains("plant on CPU 0, controller on CPU 1"),
            "{line}"
        );
        assert!(line.contains("not pinned"), "{line}");
    }

    #[test]
    fn the_controllers_cpu_is_runtime_cpu_and_a_third_cpu_is_the_loggers() {
        let p = Placement::choose(Mode::Lockstep, &[0, 1, 2], Some(0));
        assert_eq!(p.controller, Some(vec![0]));
        assert_eq!(p.plant, Some(vec![1]));
        assert_eq!(p.others, Some(vec![2]));
        // A CPU this process may not use: nothing is pinned by the launcher.
        assert_eq!(
            Placement::choose(Mode::Lockstep, &[0, 1], Some(7)),
            Placement::none()
        );
    }

    #[test]
    fn nothing_is_pinned_on_a_clock_on_one_cpu_or_on_many() {
        for mode in [Mode::Realtime, Mode::Triggered] {
            assert_eq!(Placement::choose(mode, &[0, 1], None), Placement::none());
        }
        assert_eq!(
            Placement::choose(Mode::Lockstep, &[3], None),
            Placement::none()
        );
        assert_eq!(
            Placement::choose(Mode::Lockstep, &[0, 1, 2, 3], None),
            Placement::none()
        );
        assert!(Placement::none().describe().is_none());
    }
}
