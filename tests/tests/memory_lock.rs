//! `runtime.lock_memory` (`shared::process::lock_memory`): on a clock every
//! mapping made after the lock is populated at once, so the loop takes no
//! page fault later; in lockstep (`MCL_ONFAULT`) a page is locked when first
//! touched, so a large logger buffer (every iceoryx2 data segment grows with
//! it) costs no start-up.
//!
//! Each case runs in a forked child (`mlockall` would otherwise lock the
//! whole test harness), which maps 64 MiB after the lock, touches none of it,
//! and counts the mapping's resident pages (`mincore`). Behaviour only: pages
//! resident or not.

use tests::prerequisite;

/// The anonymous mapping the child makes after locking (bytes).
const MAPPED: usize = 64 << 20;

/// Pages of [`MAPPED`].
const PAGES: usize = MAPPED / 4096;

/// How many pages of a [`MAPPED`]-byte anonymous mapping, made after the
/// lock and never touched, are resident in a child that locked its memory
/// (`on_fault` as `lock_memory` takes it); `None` when `mlockall` was
/// refused or the mapping failed.
fn resident_after_lock(on_fault: bool) -> Option<usize> {
    let mut fds = [0i32; 2];
    // SAFETY: `fds` has room for the two descriptors.
    assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0, "pipe");
    // Made before the fork, so the child allocates nothing for them.
    let mut degraded = Vec::with_capacity(4);
    let mut residency = vec![0u8; PAGES];
    // SAFETY: after the fork the child calls mlockall (through
    // lock_memory), mmap, mincore, write and _exit. lock_memory allocates
    // only when mlockall is refused (the `degraded` line): the child then
    // reports a refusal, and an allocator lock held by another thread of
    // the harness at the fork could only hang that case, never pass it.
    let pid = unsafe { libc::fork() };
    assert!(pid >= 0, "fork failed");
    if pid == 0 {
        let resident: i64 = unsafe {
            let locked = shared::process::lock_memory(on_fault, &mut degraded);
            let p = libc::mmap(
                std::ptr::null_mut(),
                MAPPED,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
                -1,
                0,
            );
            if !locked
                || p == libc::MAP_FAILED
                || libc::mincore(p, MAPPED, residency.as_mut_ptr()) != 0
            {
                -1
            } else {
                residency.iter().filter(|&&b| b & 1 == 1).count() as i64
            }
        };
        // SAFETY: `resident` is 8 readable bytes; the child ends here.
        unsafe {
            libc::write(fds[1], (&resident as *const i64).cast(), 8);
            libc::_exit(0);
        }
    }
    let mut resident = -1i64;
    // SAFETY: the parent's end of the pipe, and the child's pid.
    unsafe {
        libc::close(fds[1]);
        let n = libc::read(fds[0], (&mut resident as *mut i64).cast(), 8);
        libc::close(fds[0]);
        let mut status = 0;
        libc::waitpid(pid, &mut status, 0);
        assert_eq!(n, 8, "the child reported nothing");
    }
    usize::try_from(resident).ok()
}

#[test]
fn on_a_clock_a_mapping_is_populated_and_in_lockstep_only_what_is_touched() {
    let (Some(populated), Some(on_fault)) = (resident_after_lock(false), resident_after_lock(true))
    else {
        prerequisite(
            false,
            "mlockall refused (run as root, or raise `ulimit -l` above 64 MiB)",
        );
        return;
    };
    assert_eq!(
        populated, PAGES,
        "MCL_CURRENT | MCL_FUTURE populates a later mapping: {populated} of {PAGES} pages resident"
    );
    assert_eq!(
        on_fault, 0,
        "MCL_ONFAULT leaves an untouched mapping out of memory: {on_fault} of {PAGES} pages resident"
    );
}
