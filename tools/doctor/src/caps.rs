//! Capabilities: the sets of this process (`/proc/self/status`) and the
//! file capabilities of a binary (`security.capability`, what `setcap`
//! writes).

use std::path::Path;

/// `CAP_IPC_LOCK`: `mlockall` beyond `RLIMIT_MEMLOCK`.
pub const CAP_IPC_LOCK: u32 = 14;
/// `CAP_SYS_NICE`: SCHED_FIFO beyond `RLIMIT_RTPRIO`.
pub const CAP_SYS_NICE: u32 = 23;

/// The capability sets of this process (`/proc/self/status`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Caps {
    /// `CapEff`.
    pub effective: u64,
    /// `CapBnd`: what an exec may gain.
    pub bounding: u64,
    /// `CapAmb`: what an exec keeps.
    pub ambient: u64,
}

impl Caps {
    /// Parses the `Cap*` lines of a `/proc/<pid>/status` text.
    pub fn parse(status: &str) -> Self {
        let set = |key: &str| {
            status
                .lines()
                .find_map(|l| l.strip_prefix(key))
                .and_then(|v| u64::from_str_radix(v.trim(), 16).ok())
                .unwrap_or(0)
        };
        Self {
            effective: set("CapEff:"),
            bounding: set("CapBnd:"),
            ambient: set("CapAmb:"),
        }
    }

    /// Whether `cap` is in `set`.
    pub fn has(set: u64, cap: u32) -> bool {
        set >> cap & 1 == 1
    }
}

/// The file capabilities of a binary (`security.capability`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FileCaps {
    /// Permitted set (capabilities 0–63).
    pub permitted: u64,
    /// The effective bit: the permitted set is effective at exec.
    pub effective: bool,
}

impl FileCaps {
    /// Parses a `security.capability` value (revision 2 or 3, little-endian).
    pub fn parse(v: &[u8]) -> Option<Self> {
        let word = |i: usize| {
            v.get(i * 4..i * 4 + 4)
                .and_then(|b| b.try_into().ok())
                .map(u32::from_le_bytes)
        };
        let magic = word(0)?;
        if !matches!(magic & 0xFF00_0000, 0x0200_0000 | 0x0300_0000) {
            return None;
        }
        let (lo, hi) = (word(1)?, word(3)?);
        Some(Self {
            permitted: u64::from(lo) | u64::from(hi) << 32,
            effective: magic & 1 == 1,
        })
    }

    /// The file capabilities of `path` (`None`: none, or unreadable).
    pub fn of(path: &Path) -> Option<Self> {
        use std::os::unix::ffi::OsStrExt;
        let p = std::ffi::CString::new(path.as_os_str().as_bytes()).ok()?;
        let mut buf = [0u8; 32];
        // SAFETY: both names are NUL-terminated; `buf` has room for `len` bytes.
        let n = unsafe {
            libc::getxattr(
                p.as_ptr(),
                c"security.capability".as_ptr(),
                buf.as_mut_ptr().cast(),
                buf.len(),
            )
        };
        Self::parse(buf.get(..usize::try_from(n).ok()?)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capability_sets_parse_from_proc_status() {
        let c = Caps::parse("Name:\tx\nCapEff:\t0000000000800000\nCapBnd:\t000001ffffffffff\nCapAmb:\t0000000000000000\n");
        assert!(Caps::has(c.effective, CAP_SYS_NICE));
        assert!(!Caps::has(c.effective, CAP_IPC_LOCK));
        assert!(Caps::has(c.bounding, CAP_IPC_LOCK));
    }

    #[test]
    fn file_capabilities_parse_as_setcap_writes_them() {
        // `setcap cap_sys_nice,cap_ipc_lock+ep`: revision 2, effective bit.
        let mut v = 0x0200_0001u32.to_le_bytes().to_vec();
        for w in [1u32 << CAP_SYS_NICE | 1 << CAP_IPC_LOCK, 0, 0, 0] {
            v.extend(w.to_le_bytes());
        }
        let f = FileCaps::parse(&v).unwrap();
        assert!(f.effective && Caps::has(f.permitted, CAP_SYS_NICE));
        assert_eq!(FileCaps::parse(&[1, 2, 3]), None);
    }
}
