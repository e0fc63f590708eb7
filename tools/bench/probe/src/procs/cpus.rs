//! Where the bench and its children run: the bench moved off the loop's CPU
//! ([`keep_off`]), its children started on every CPU it could use
//! ([`child_cpus`]).

/// The CPUs every child starts on, once the bench has moved itself off the
/// controller's CPU ([`keep_off`]); unset, a child inherits the bench's.
pub(super) static CHILD_CPUS: std::sync::OnceLock<Vec<usize>> = std::sync::OnceLock::new();

/// Moves the bench (the calling thread, and every thread it starts after)
/// off `cpu`, the controller's and cyclictest's, as `fnnpid run` moves
/// itself off a pinned controller: its `/proc` sampling and its own work
/// then never run where the loop or cyclictest wakes. Every child still
/// starts on all of `usable` (what the bench could use before), so what the
/// stages run is placed as it would be without the bench. Does nothing on
/// one CPU, or when `cpu` is not one of `usable`; the error names the CPUs.
/// The calling thread gets `usable` back when the returned [`OffCpu`] drops.
pub fn keep_off(cpu: usize, usable: &[usize]) -> Result<Option<OffCpu>, String> {
    let others: Vec<usize> = usable.iter().copied().filter(|&c| c != cpu).collect();
    if others.is_empty() || others.len() == usable.len() {
        return Ok(None);
    }
    let _ = CHILD_CPUS.set(usable.to_vec());
    shared::affinity::pin_to(&others).map_err(|e| {
        format!(
            "cannot pin the bench to CPU {}: {e}",
            shared::affinity::cpu_list(&others)
        )
    })?;
    Ok(Some(OffCpu {
        others,
        before: usable.to_vec(),
    }))
}

/// The bench moved off the loop's CPU ([`keep_off`]); dropping it pins the
/// calling thread back to the CPUs it had.
#[derive(Debug, PartialEq, Eq)]
pub struct OffCpu {
    /// The CPUs the bench runs on now.
    pub others: Vec<usize>,
    before: Vec<usize>,
}

impl Drop for OffCpu {
    fn drop(&mut self) {
        let _ = shared::affinity::pin_to(&self.before);
    }
}

/// The CPUs a child of the bench starts on: what `fnnpid run` places its
/// processes on (the bench's own set, until [`keep_off`] moved it).
pub fn child_cpus() -> Vec<usize> {
    CHILD_CPUS
        .get()
        .cloned()
        .unwrap_or_else(shared::affinity::usable_cpus)
}

#[cfg(test)]
mod tests {
    use std::process::Command;

    use super::*;

    #[test]
    fn the_bench_moves_off_the_loops_cpu_and_its_children_start_on_every_cpu() {
        // In a thread of its own: the pin is the calling thread's.
        std::thread::spawn(|| {
            let usable = shared::affinity::usable_cpus();
            let last = *usable.last().expect("some CPU is usable");
            assert_eq!(keep_off(last, &[last]), Ok(None), "one CPU: nothing moves");
            assert_eq!(keep_off(usize::MAX, &usable), Ok(None), "not a usable CPU");
            if !test_support::prerequisite(
                usable.len() >= 2,
                "two usable CPUs, to move the bench off one",
            ) {
                return;
            }
            let off = keep_off(last, &usable).unwrap().unwrap();
            let others = off.others.clone();
            assert!(!others.contains(&last));
            assert_eq!(shared::affinity::usable_cpus(), others);
            assert_eq!(
                child_cpus(),
                usable,
                "what the children get, not the bench's own"
            );
            let mut cmd = Command::new("sleep");
            cmd.arg("30");
            let g = crate::procs::Guard::spawn("sleep", &mut cmd, None).unwrap();
            assert_eq!(test_support::cpus_allowed(g.pid()), Some(usable.clone()));
            drop(g);
            drop(off);
            assert_eq!(
                shared::affinity::usable_cpus(),
                usable,
                "the CPUs given back"
            );
        })
        .join()
        .unwrap();
    }
}
