//! The CPU-latency request (Linux PM QoS) that every process on a clock holds
//! while its loop runs.
//!
//! An idle CPU may enter an idle state whose exit costs wake-up latency: on a
//! VM whose cpuidle driver is `haltpoll`, a halted vCPU costs tens to hundreds
//! of microseconds to wake. Writing a latency bound (µs) to
//! `/dev/cpu_dma_latency` and keeping the file open asks the kernel to keep
//! every CPU in idle states that exit within the bound; `0` keeps them polling.
//! The request lasts as long as the file is open, and ends when it is closed
//! (also when the process dies), so a [`CpuLatencyRequest`] is a guard: hold it
//! for the loop's lifetime. cyclictest does the same unless run with
//! `--laptop`.
//!
//! **Cost:** with `0`, idle CPUs spin instead of halting: they burn power and,
//! on a VM, host CPU time, for as long as the request is held. A laptop or a
//! shared host may prefer `cpu_latency_us = "off"` or a bound of a few tens
//! of µs.
//!
//! The request is system-wide: the effective value is the smallest request
//! held by any process, which [`effective_us`] reads back.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// The kernel's PM QoS CPU-latency device.
pub const CPU_DMA_LATENCY: &str = "/dev/cpu_dma_latency";

pub use contract::MAX_CPU_LATENCY_US;

/// Why a request could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PmQosError {
    /// The device could not be opened for writing.
    #[error("cannot open {path} for writing: {source} (run as root or give this user write access to {path})")]
    Open {
        /// The device path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The value could not be written.
    #[error("cannot write {value} µs to {path}: {source}")]
    Write {
        /// The device path.
        path: PathBuf,
        /// The value asked.
        value: u32,
        /// The OS error.
        source: std::io::Error,
    },
    /// The value is beyond what the kernel accepts.
    #[error(
        "CPU latency {value} µs is out of range: must be between 0 and {MAX_CPU_LATENCY_US} µs"
    )]
    Range {
        /// The value asked.
        value: u32,
    },
}

/// A held CPU-latency request: the kernel honours it until this is dropped.
#[derive(Debug)]
pub struct CpuLatencyRequest {
    file: File,
    asked_us: u32,
    path: PathBuf,
}

impl CpuLatencyRequest {
    /// Asks for `us` on the system device [`CPU_DMA_LATENCY`].
    pub fn new(us: u32) -> Result<Self, PmQosError> {
        Self::on(Path::new(CPU_DMA_LATENCY), us)
    }

    /// Asks for `us` on the device at `path` (the system one is
    /// [`CPU_DMA_LATENCY`]; another path serves tests).
    pub fn on(path: &Path, us: u32) -> Result<Self, PmQosError> {
        if us > MAX_CPU_LATENCY_US {
            return Err(PmQosError::Range { value: us });
        }
        let mut file = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|source| PmQosError::Open {
                path: path.to_path_buf(),
                source,
            })?;
        // The device takes a binary s32 in native byte order.
        let v = us as i32;
        file.write_all(&v.to_ne_bytes())
            .map_err(|source| PmQosError::Write {
                path: path.to_path_buf(),
                value: us,
                source,
            })?;
        Ok(Self {
            file,
            asked_us: us,
            path: path.to_path_buf(),
        })
    }

    /// The bound this request asked for (µs).
    pub fn asked_us(&self) -> u32 {
        self.asked_us
    }

    /// The system's effective bound while this request is held (µs): the
    /// smallest of all held requests, at most [`Self::asked_us`]. `None` when
    /// it cannot be read back (another device than the system's).
    pub fn effective_us(&self) -> Option<u32> {
        if self.path == Path::new(CPU_DMA_LATENCY) {
            effective_us()
        } else {
            Some(self.asked_us)
        }
    }

    /// Ends the request now (dropping it does the same).
    pub fn release(self) {
        drop(self.file);
    }
}

/// The system's effective CPU-latency bound (µs), read from
/// [`CPU_DMA_LATENCY`]; `None` when it cannot be read (no permission).
pub fn effective_us() -> Option<u32> {
    let mut f = File::open(CPU_DMA_LATENCY).ok()?;
    let mut b = [0u8; 4];
    f.read_exact(&mut b).ok()?;
    u32::try_from(i32::from_ne_bytes(b)).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refusal_names_the_device_and_how_to_grant_it() {
        let e = CpuLatencyRequest::on(Path::new("/nonexistent/cpu_dma_latency"), 0).unwrap_err();
        let m = e.to_string();
        assert!(m.contains("/nonexistent/cpu_dma_latency"), "{m}");
        assert!(m.contains("write access"), "{m}");
    }

    #[test]
    fn a_value_beyond_the_kernels_range_is_refused_before_opening() {
        let e =
            CpuLatencyRequest::on(Path::new("/nonexistent"), MAX_CPU_LATENCY_US + 1).unwrap_err();
        assert!(matches!(e, PmQosError::Range { .. }), "{e}");
        assert!(e.to_string().contains("between 0 and 2000000000"), "{e}");
    }

    #[test]
    fn the_request_writes_a_native_s32() {
        let dir = std::env::temp_dir().join(format!("pmqos-{}", std::process::id()));
        std::fs::write(&dir, b"").unwrap();
        let held = || {
            std::fs::read_dir("/proc/self/fd")
                .unwrap()
                .flatten()
                .any(|fd| std::fs::read_link(fd.path()).is_ok_and(|t| t == dir))
        };
        let r = CpuLatencyRequest::on(&dir, 7).unwrap();
        assert_eq!(r.asked_us(), 7);
        assert_eq!(r.effective_us(), Some(7));
        assert!(held(), "the request holds its file open");
        r.release();
        assert!(!held(), "released: the file is closed");
        assert_eq!(std::fs::read(&dir).unwrap(), 7i32.to_ne_bytes());
        let _ = std::fs::remove_file(&dir);
    }
}
