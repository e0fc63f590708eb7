//! `runtime.lock_memory` (`shared::process::lock_memory`): on a clock every
//! mapping made after the lock is populated at once, so the loop takes no
//! page fault later; in lockstep (`MCL_ONFAULT`) a page is locked when first
//! touched, so a large logger buffer (every iceoryx2 data segment grows with
//! it) costs no start-up.
//!
//! Each case runs in a forked child (`mlockall` would otherwise lock the
//! whole test harness), which maps 64 MiB after the lock and reports how far
//! its peak resident set grew. Behaviour only: pages resident or not.

use tests::prerequisite;

/// The anonymous mapping the child makes after locking (bytes).
const MAPPED: usize = 64 << 20;

/// How far the peak resident set of a child grows (KiB) when it locks its
/// memory (`on_fault` as `lock_memory` takes it) and then maps [`MAPPED`]
/// bytes without touching them; `None` when `mlockall` was refused.
fn growth_after_lock_kib(on_fault: bool) -> Option<u64> {
    let mut fds = [0i32; 2];
    // SAFETY: `fds` has room for the two descriptors.
    assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0, "pipe");
    // Room for a refusal's line, so the child allocates nothing after fork.
    let mut degraded = Vec::with_capacity(4);
    // SAFETY: the child calls only mlockall (through lock_memory, which
    // allocates only on a refusal, into the room above), mmap, getrusage,
    // write and _exit: no lock another thread of the harness may hold.
    let pid = unsafe { libc::fork() };
    assert!(pid >= 0, "fork failed");
    if pid == 0 {
        let report: [i64; 2] = unsafe {
            let before = max_rss_kib();
            let locked = shared::process::lock_memory(on_fault, &mut degraded);
            let p = libc::mmap(
                std::ptr::null_mut(),
                MAPPED,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
                -1,
                0,
            );
            if !locked || p == libc::MAP_FAILED {
                [-1, -1]
            } else {
                [before, max_rss_kib()]
            }
        };
        // SAFETY: `report` is 16 readable bytes; the child ends here.
        unsafe {
            libc::write(fds[1], report.as_ptr().cast(), 16);
            libc::_exit(0);
        }
    }
    // SAFETY: the parent's end of the pipe, and the child's pid.
    let mut report = [0i64; 2];
    unsafe {
        libc::close(fds[1]);
        let n = libc::read(fds[0], report.as_mut_ptr().cast(), 16);
        libc::close(fds[0]);
        let mut status = 0;
        libc::waitpid(pid, &mut status, 0);
        assert_eq!(n, 16, "the child reported nothing");
    }
    (report[0] >= 0).then(|| (report[1] - report[0]).max(0) as u64)
}

/// The calling process's peak resident set (KiB), from `getrusage`.
fn max_rss_kib() -> i64 {
    // SAFETY: `u` is a valid rusage to fill.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    u.ru_maxrss
}

#[test]
fn on_a_clock_a_mapping_is_populated_and_in_lockstep_only_what_is_touched() {
    let populated = growth_after_lock_kib(false);
    let on_fault = growth_after_lock_kib(true);
    let (Some(populated), Some(on_fault)) = (populated, on_fault) else {
        prerequisite(
            false,
            "mlockall refused (run as root, or raise `ulimit -l` above 64 MiB)",
        );
        return;
    };
    let mapped_kib = (MAPPED >> 10) as u64;
    assert!(
        populated >= mapped_kib * 9 / 10,
        "MCL_CURRENT | MCL_FUTURE populates a later mapping: grew {populated} KiB of {mapped_kib}"
    );
    assert!(
        on_fault < mapped_kib / 10,
        "MCL_ONFAULT leaves an untouched mapping out of memory: grew {on_fault} KiB of {mapped_kib}"
    );
}
