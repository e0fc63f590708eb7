//! What the soak samples of a process: memory, open files and shared-memory
//! mappings, from `/proc/<pid>`, and what grew between two samples.

use serde::Serialize;

/// Allowed growth of resident memory between the two samples (kB).
pub const RSS_SLACK_KB: u64 = 2048;

/// Resources of one process at one moment, from `/proc/<pid>`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Resources {
    /// Resident memory (kB, `VmRSS`).
    pub rss_kb: u64,
    /// Resident shared memory (kB, `RssShmem`).
    pub rss_shmem_kb: u64,
    /// Open file descriptors.
    pub open_files: u64,
    /// Mappings of `/dev/shm` files.
    pub shm_mappings: u64,
    /// Total size of those mappings (kB).
    pub shm_mapped_kb: u64,
}

impl Resources {
    /// Samples process `pid`; None when it is gone.
    pub fn sample(pid: i32) -> Option<Self> {
        let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
        let field = |name: &str| {
            status
                .lines()
                .find_map(|l| l.strip_prefix(name))
                .and_then(|v| v.split_whitespace().next())
                .and_then(|v| v.parse().ok())
                .unwrap_or(0)
        };
        let open_files = std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.count() as u64;
        let maps = std::fs::read_to_string(format!("/proc/{pid}/maps")).ok()?;
        let (mut shm_mappings, mut shm_mapped_kb) = (0, 0);
        for l in maps.lines().filter(|l| l.contains("/dev/shm/")) {
            shm_mappings += 1;
            if let Some((a, b)) = l.split_whitespace().next().and_then(|r| r.split_once('-')) {
                if let (Ok(a), Ok(b)) = (u64::from_str_radix(a, 16), u64::from_str_radix(b, 16)) {
                    shm_mapped_kb += b.saturating_sub(a) / 1024;
                }
            }
        }
        Some(Self {
            rss_kb: field("VmRSS:"),
            rss_shmem_kb: field("RssShmem:"),
            open_files,
            shm_mappings,
            shm_mapped_kb,
        })
    }

    /// What grew from `self` to `end`, as messages (empty: nothing grew).
    pub fn growth(&self, end: &Self, who: &str) -> Vec<String> {
        let mut out = Vec::new();
        if end.rss_kb > self.rss_kb + RSS_SLACK_KB {
            out.push(format!(
                "{who}: resident memory grew from {} kB to {} kB",
                self.rss_kb, end.rss_kb
            ));
        }
        if end.open_files > self.open_files {
            out.push(format!(
                "{who}: open files grew from {} to {}",
                self.open_files, end.open_files
            ));
        }
        if end.shm_mappings > self.shm_mappings || end.shm_mapped_kb > self.shm_mapped_kb {
            out.push(format!(
                "{who}: shared-memory mappings grew from {} ({} kB) to {} ({} kB)",
                self.shm_mappings, self.shm_mapped_kb, end.shm_mappings, end.shm_mapped_kb
            ));
        }
        out
    }
}
