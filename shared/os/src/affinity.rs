//! CPU affinity of the calling thread: which CPUs it may use, and pinning it.
//! The controller pins its loop (`runtime.cpu`), the launcher places its
//! children (lockstep placement); both read and set affinity here.

/// The CPUs the calling thread may run on, ascending (empty if unreadable).
pub fn usable_cpus() -> Vec<usize> {
    // SAFETY: `set` is a plain bitmask the kernel fills; pid 0 is this thread.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

/// Checks that `cpu` is a CPU this process may use; the error names it and
/// the CPUs allowed (the caller adds which setting gave it). Scenario
/// validation cannot know the machine, so the launcher, the controller and
/// the bench ask this before anything starts.
pub fn check_cpu(cpu: usize) -> Result<(), String> {
    let usable = usable_cpus();
    if usable.is_empty() || usable.contains(&cpu) {
        return Ok(());
    }
    Err(format!(
        "CPU {cpu} is not one this process may use; allowed: {}",
        cpu_list(&usable)
    ))
}

/// `runtime.cpu`, when set, checked with [`check_cpu`]; the error names the
/// key. What the launcher and the controller ask before anything starts.
pub fn check_runtime_cpu(cpu: Option<usize>) -> Result<(), String> {
    match cpu {
        Some(c) => check_cpu(c).map_err(|e| format!("runtime.cpu = {c}: {e}")),
        None => Ok(()),
    }
}

/// CPUs as a list for a message: `0,1,3`.
pub fn cpu_list(cpus: &[usize]) -> String {
    cpus.iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

/// A CPU set of `cpus` (those at or beyond `CPU_SETSIZE` are left out).
pub fn cpu_set(cpus: &[usize]) -> libc::cpu_set_t {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET stays in bounds.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_ZERO(&mut set);
        for &c in cpus.iter().filter(|&&c| c < libc::CPU_SETSIZE as usize) {
            libc::CPU_SET(c, &mut set);
        }
        set
    }
}

/// Sets the calling thread's affinity to `set`. Async-signal-safe (one
/// system call, no allocation), so a `pre_exec` between fork and exec may
/// call it to start a child on `set`.
pub fn apply(set: &libc::cpu_set_t) -> std::io::Result<()> {
    // SAFETY: `set` is a valid cpu_set_t; pid 0 is this thread.
    if unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), set) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// Pins the calling thread to `cpus`; the error names the CPUs and the cause.
pub fn pin_to(cpus: &[usize]) -> Result<(), String> {
    if let Some(c) = cpus.iter().find(|&&c| c >= libc::CPU_SETSIZE as usize) {
        return Err(format!("CPU {c} is beyond CPU_SETSIZE"));
    }
    apply(&cpu_set(cpus)).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pinning_to_the_usable_cpus_keeps_them() {
        let cpus = usable_cpus();
        assert!(!cpus.is_empty());
        pin_to(&cpus).unwrap();
        assert_eq!(usable_cpus(), cpus);
        assert!(pin_to(&[libc::CPU_SETSIZE as usize])
            .unwrap_err()
            .contains("CPU_SETSIZE"));
    }

    #[test]
    fn a_cpu_outside_the_usable_set_is_named_with_the_allowed_ones() {
        let cpus = usable_cpus();
        assert!(check_cpu(cpus[0]).is_ok());
        let beyond = cpus[cpus.len() - 1] + 1;
        let e = check_cpu(beyond).unwrap_err();
        assert!(e.starts_with(&format!("CPU {beyond} is not")), "{e}");
        assert!(e.contains(&format!("allowed: {}", cpus[0])), "{e}");
        let e = check_runtime_cpu(Some(beyond)).unwrap_err();
        assert!(
            e.starts_with(&format!("runtime.cpu = {beyond}: CPU")),
            "{e}"
        );
        assert!(check_runtime_cpu(None).is_ok());
    }
}
