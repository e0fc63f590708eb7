//! Where `fnnpid run` places its children on the CPUs.
//!
//! In lockstep the plant and the controller hand each tick over by polling
//! with `sched_yield`, and the logger formats every row as fast as they
//! produce them: three busy processes. On fewer than four CPUs they cannot
//! each have one, and the logger preempting either half of the pair is what
//! made the mean lockstep cycle several times the median (measured: about
//! 64 k ticks/s unpinned against 119 k with the pair on one CPU and the
//! logger on the other, docs/BENCHMARKS.md). So, in lockstep on fewer than
//! four CPUs, the pair shares one CPU (`runtime.cpu`, else the last one) and
//! the logger and the launcher get the others.
//!
//! The CPU sets themselves are `shared::affinity`'s (what the launcher may
//! use, the set a child is started on, pinning the launcher).
//!
//! On a clock the plant and the controller are not pinned by the launcher:
//! each sleeps most of a period, and pinning them (together, or the
//! controller alone) measured worse than leaving them to the scheduler. But
//! when the controller pins itself (`runtime.cpu`), the logger and the
//! launcher go to the other CPUs: a FIFO wake-up on a CPU where the logger
//! is inside a system call (its file writes) waits for that call to reach a
//! preemption point. Measured at 10 kHz (docs/BENCHMARKS.md): lateness p99
//! 12–17 µs against 16–19 µs, misses 64–113 against 63–254 per 100 000.

use crate::Mode;
use shared::affinity::cpu_list;

/// CPUs for the loop's pair and for everything else; `None`: not pinned.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Placement {
    /// The plant's and the controller's CPUs.
    pub pair: Option<Vec<usize>>,
    /// The logger's and the launcher's CPUs.
    pub others: Option<Vec<usize>>,
}

/// Below this many usable CPUs lockstep pins the pair to one of them.
pub const PAIR_BELOW_CPUS: usize = 4;

impl Placement {
    /// No pinning.
    pub fn none() -> Self {
        Self {
            pair: None,
            others: None,
        }
    }

    /// The placement for `mode` on the usable CPUs `cpus` (ascending), with
    /// the controller's `runtime.cpu` when set.
    pub fn choose(mode: Mode, cpus: &[usize], controller_cpu: Option<usize>) -> Self {
        let others_than =
            |c: usize| -> Vec<usize> { cpus.iter().copied().filter(|&x| x != c).collect() };
        if mode != Mode::Lockstep {
            return match controller_cpu {
                Some(c) if cpus.contains(&c) && cpus.len() >= 2 => Self {
                    pair: None,
                    others: Some(others_than(c)),
                },
                _ => Self::none(),
            };
        }
        if cpus.len() < 2 || cpus.len() >= PAIR_BELOW_CPUS {
            return Self::none();
        }
        let loop_cpu = match controller_cpu {
            Some(c) if cpus.contains(&c) => c,
            Some(_) => return Self::none(),
            None => cpus[cpus.len() - 1],
        };
        Self {
            pair: Some(vec![loop_cpu]),
            others: Some(others_than(loop_cpu)),
        }
    }

    /// One line for the launcher's output, when anything is pinned.
    pub fn describe(&self) -> Option<String> {
        let others = self.others.as_ref()?;
        let Some(pair) = self.pair.as_ref() else {
            return Some(format!(
                "placement: logger and launcher on CPU {}, off the controller's `runtime.cpu`",
                cpu_list(others)
            ));
        };
        Some(format!(
            "lockstep placement: plant and controller on CPU {}, logger and launcher on CPU {} \
             (fewer than {PAIR_BELOW_CPUS} CPUs: the three busy processes cannot each have one)",
            cpu_list(pair),
            cpu_list(others)
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lockstep_on_two_cpus_pairs_the_loop_on_the_last() {
        let p = Placement::choose(Mode::Lockstep, &[0, 1], None);
        assert_eq!(p.pair, Some(vec![1]));
        assert_eq!(p.others, Some(vec![0]));
        assert!(p.describe().unwrap().contains("CPU 1"));
    }

    #[test]
    fn the_controllers_cpu_is_the_pairs() {
        let p = Placement::choose(Mode::Lockstep, &[0, 1, 2], Some(0));
        assert_eq!(p.pair, Some(vec![0]));
        assert_eq!(p.others, Some(vec![1, 2]));
        // A CPU this process may not use: nothing is pinned by the launcher.
        assert_eq!(
            Placement::choose(Mode::Lockstep, &[0, 1], Some(7)),
            Placement::none()
        );
    }

    #[test]
    fn on_a_clock_only_the_logger_moves_off_a_pinned_controller() {
        for mode in [Mode::Realtime, Mode::Triggered] {
            let p = Placement::choose(mode, &[0, 1, 2], Some(1));
            assert_eq!(p.pair, None);
            assert_eq!(p.others, Some(vec![0, 2]));
            let line = p.describe().unwrap();
            assert!(line.contains("CPU 0,2, off the controller's"), "{line}");
            assert_eq!(Placement::choose(mode, &[1], Some(1)), Placement::none());
            assert_eq!(Placement::choose(mode, &[0, 1], Some(7)), Placement::none());
        }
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
