//! The real-time rights a run's loops ask for: SCHED_FIFO, `mlockall` and
//! the CPU-latency request (`shared::process`, `shared::pm_qos`), each tried
//! in this process and then undone, and who else grants them to the loop
//! processes (`controller`, `plant_sim`): an inherited limit, root, an
//! ambient capability, or file capabilities set on those binaries.

use std::path::Path;

use super::caps::{Caps, FileCaps, CAP_IPC_LOCK, CAP_SYS_NICE};
use super::{names, Check, DoctorError};

/// The binaries whose loops ask for SCHED_FIFO and `mlockall`.
const LOOPS: [&str; 2] = ["controller", "plant_sim"];

/// The realtime group with its `limits.conf` line `line`, or `setcap`.
fn rights_fix(line: &str) -> String {
    format!(
        "a realtime group (`groupadd -r realtime; usermod -aG realtime $USER`, log in again) \
         with `{line}` in /etc/security/limits.d/99-realtime.conf; or `setcap \
         cap_sys_nice,cap_ipc_lock+ep` on controller, plant_sim and fnnpid (after each build)"
    )
}

/// The fix of the SCHED_FIFO lines.
fn rtprio_fix() -> String {
    rights_fix("@realtime - rtprio 98")
}

/// The fix of the `mlockall` lines.
fn memlock_fix() -> String {
    rights_fix("@realtime - memlock unlimited")
}

/// A udev rule giving the realtime group the CPU-latency device.
const LATENCY_FIX: &str = "give the realtime group the device: `KERNEL==\"cpu_dma_latency\", \
     GROUP=\"realtime\", MODE=\"0660\"` in /etc/udev/rules.d/99-cpu-dma-latency.rules, then \
     `udevadm trigger`; or run as root";

/// Who this process is, and what the loop processes it would start inherit.
pub struct Who {
    euid: u32,
    caps: Caps,
    /// File capabilities of each of [`LOOPS`] beside this executable (`None`
    /// when one is missing or has none).
    loops: Vec<Option<FileCaps>>,
}

impl Who {
    /// This process.
    pub fn this_process() -> Self {
        let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        let dir = std::env::current_exe()
            .ok()
            .and_then(|e| e.parent().map(Path::to_path_buf));
        let loops = LOOPS
            .iter()
            .map(|b| dir.as_ref().and_then(|d| FileCaps::of(&d.join(b))))
            .collect();
        Self {
            euid: shared::namespace::euid(),
            caps: Caps::parse(&status),
            loops,
        }
    }

    /// How the loop processes get `cap` without a limit, if they do.
    fn route(&self, cap: u32) -> Option<Route> {
        let cap_name = if cap == CAP_SYS_NICE {
            "CAP_SYS_NICE"
        } else {
            "CAP_IPC_LOCK"
        };
        let bounded = Caps::has(self.caps.bounding, cap);
        let route = |text: String, by_files| Some(Route { text, by_files });
        if self.euid == 0 && bounded {
            return route(format!("root ({cap_name})"), false);
        }
        if Caps::has(self.caps.ambient, cap) {
            return route(format!("ambient {cap_name}"), false);
        }
        let files = self
            .loops
            .iter()
            .all(|f| f.is_some_and(|f| f.effective && Caps::has(f.permitted, cap)));
        if files && bounded {
            return route(
                format!("{} carry {cap_name} (setcap)", LOOPS.join(", ")),
                true,
            );
        }
        None
    }
}

/// How the loop processes get a right without a limit.
struct Route {
    /// For the report.
    text: String,
    /// Through their own file capabilities, not as this process gets it.
    by_files: bool,
}

fn rlimit(res: libc::__rlimit_resource_t) -> (u64, u64) {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit fills the struct passed.
    if unsafe { libc::getrlimit(res, &mut r) } != 0 {
        return (0, 0);
    }
    (r.rlim_cur, r.rlim_max)
}

fn limit_text(v: u64, bytes: bool) -> String {
    match v {
        libc::RLIM_INFINITY => "unlimited".to_string(),
        v if bytes => format!("{} KiB", v / 1024),
        v => v.to_string(),
    }
}

/// The verdict of a right tried in this process (`tried`: granted, else
/// why not), given whether the loops inherit it through the limit
/// (`limit_ok`) or another route: the probe speaks for the loops only when
/// they get the right the way this process does.
fn verdict(
    name: &str,
    tried: Result<String, String>,
    limit_ok: bool,
    route: Option<Route>,
    fix: String,
) -> Check {
    match (tried, limit_ok, route) {
        (Ok(f), true, _) => Check::ok(name, true, f),
        (Ok(f), false, Some(r)) => Check::ok(name, true, format!("{f}; granted by: {}", r.text)),
        (Ok(f), false, None) => Check::lacking(
            name,
            true,
            format!(
                "{f}, but only by this executable's own capability: controller and \
                 plant_sim do not get it"
            ),
            fix,
        ),
        (Err(e), _, Some(r)) if r.by_files => Check::ok(
            name,
            true,
            format!("refused to fnnpid itself ({e}); {}", r.text),
        ),
        (Err(e), _, _) => Check::lacking(name, true, e, fix),
    }
}

/// `RLIMIT_RTPRIO` and SCHED_FIFO at `priority`, tried on a short-lived
/// thread that is set back to SCHED_OTHER before it ends.
pub fn sched_fifo(who: &Who, priority: u8) -> Result<[Check; 2], DoctorError> {
    let (soft, hard) = rlimit(libc::RLIMIT_RTPRIO);
    let limit_ok = soft >= u64::from(priority);
    let route = who.route(CAP_SYS_NICE);
    let found = format!(
        "soft {}, hard {}",
        limit_text(soft, false),
        limit_text(hard, false)
    );
    let limit = match (&route, limit_ok) {
        (_, true) => Check::ok(
            names::RTPRIO,
            true,
            format!("{found}: allows SCHED_FIFO {priority}"),
        ),
        (Some(r), false) => Check::ok(
            names::RTPRIO,
            true,
            format!("{found}; not needed: {}", r.text),
        ),
        (None, false) => Check::lacking(
            names::RTPRIO,
            true,
            format!("{found}: SCHED_FIFO {priority} needs at least {priority}"),
            rtprio_fix(),
        ),
    };
    let tried = std::thread::Builder::new()
        .name("doctor-fifo".to_string())
        .spawn(move || try_fifo(priority))
        .map_err(DoctorError::Thread)?
        .join()
        .map_err(|_| DoctorError::ThreadPanicked)?;
    Ok([
        limit,
        verdict(names::SCHED_FIFO, tried, limit_ok, route, rtprio_fix()),
    ])
}

/// SCHED_FIFO `priority` for the calling thread, read back, then SCHED_OTHER.
fn try_fifo(priority: u8) -> Result<String, String> {
    let mut refused = Vec::new();
    if !shared::process::sched_fifo(priority, &mut refused) {
        // The run's own `degraded:` line, without its hint (the fix says it).
        let line = refused.join("; ");
        let line = line
            .strip_prefix("no real-time priority: ")
            .unwrap_or(&line);
        return Err(line.split("; running").next().unwrap_or(line).to_string());
    }
    let mut p = libc::sched_param { sched_priority: 0 };
    // SAFETY: pid 0 is the calling thread; `p` is written by the kernel.
    let (policy, read) = unsafe { (libc::sched_getscheduler(0), libc::sched_getparam(0, &mut p)) };
    let other = libc::sched_param { sched_priority: 0 };
    // SAFETY: as above; SCHED_OTHER takes priority 0.
    let undone = unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &other) } == 0;
    if policy != libc::SCHED_FIFO || read != 0 || p.sched_priority != i32::from(priority) {
        return Err(format!(
            "SCHED_FIFO {priority} accepted but read back as policy {policy}, priority {}",
            p.sched_priority
        ));
    }
    Ok(format!(
        "SCHED_FIFO {priority} set and read back on a test thread{}",
        if undone { ", then undone" } else { "" }
    ))
}

/// `RLIMIT_MEMLOCK` and `mlockall(MCL_CURRENT | MCL_FUTURE)`, undone with
/// `munlockall`.
pub fn memory_lock(who: &Who) -> [Check; 2] {
    let (soft, hard) = rlimit(libc::RLIMIT_MEMLOCK);
    let route = who.route(CAP_IPC_LOCK);
    let found = format!(
        "soft {}, hard {}",
        limit_text(soft, true),
        limit_text(hard, true)
    );
    let need = format!(
        "below the {} MiB a run locks (its controller: 84 MiB realtime, 114 MiB lockstep)",
        super::MEMLOCK_NEEDED >> 20
    );
    let limit = match (&route, soft) {
        (_, libc::RLIM_INFINITY) => Check::ok(names::MEMLOCK, true, found),
        (Some(r), _) => Check::ok(
            names::MEMLOCK,
            true,
            format!("{found}; not needed: {}", r.text),
        ),
        (None, s) if s >= super::MEMLOCK_NEEDED => Check::ok(
            names::MEMLOCK,
            true,
            format!(
                "{found}: enough for the default buffers, not for a larger runtime.logger_buffer"
            ),
        )
        .with_warning(memlock_fix()),
        (None, _) => Check::lacking(
            names::MEMLOCK,
            true,
            format!("{found}: {need}"),
            memlock_fix(),
        ),
    };
    let limit_ok = soft == libc::RLIM_INFINITY || soft >= super::MEMLOCK_NEEDED;
    let mut refused = Vec::new();
    let tried = if shared::process::lock_memory(false, &mut refused) {
        // SAFETY: munlockall takes no arguments.
        let undone = unsafe { libc::munlockall() } == 0;
        Ok(format!(
            "MCL_CURRENT | MCL_FUTURE granted{}",
            if undone {
                ", then undone (munlockall)"
            } else {
                ""
            }
        ))
    } else {
        // The run's own `degraded:` line, without its hint (the fix says it).
        let line = refused.join("; ");
        Err(line.split(" (raise").next().unwrap_or(&line).to_string())
    };
    [
        limit,
        verdict(names::MLOCKALL, tried, limit_ok, route, memlock_fix()),
    ]
}

/// The CPU-latency request opened and held (a bound that constrains
/// nothing), then released.
pub fn cpu_latency() -> Check {
    use shared::pm_qos::{CpuLatencyRequest, CPU_DMA_LATENCY, MAX_CPU_LATENCY_US};
    match CpuLatencyRequest::new(MAX_CPU_LATENCY_US) {
        Ok(r) => {
            let now = r
                .effective_us()
                .map_or("unreadable".to_string(), |v| format!("{v} µs"));
            r.release();
            Check::ok(
                names::CPU_LATENCY,
                true,
                format!("opened for writing and held, then released; effective bound {now}"),
            )
        }
        Err(e) => {
            let why = match &e {
                shared::pm_qos::PmQosError::Open { source, .. } => {
                    format!("cannot open {CPU_DMA_LATENCY} for writing: {source}")
                }
                e => e.to_string(),
            };
            Check::lacking(names::CPU_LATENCY, true, why, LATENCY_FIX)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_loops_get_a_right_from_their_file_capabilities_or_a_limit() {
        let f = FileCaps {
            permitted: 1 << CAP_SYS_NICE | 1 << CAP_IPC_LOCK,
            effective: true,
        };
        let user = |loops, bounding| Who {
            euid: 1000,
            caps: Caps {
                bounding,
                ..Caps::default()
            },
            loops,
        };
        let r = user(vec![Some(f), Some(f)], u64::MAX).route(CAP_SYS_NICE);
        assert_eq!(
            r.map(|r| (r.text, r.by_files)),
            Some((
                "controller, plant_sim carry CAP_SYS_NICE (setcap)".to_string(),
                true
            ))
        );
        assert!(user(vec![Some(f), None], u64::MAX)
            .route(CAP_SYS_NICE)
            .is_none());
        assert!(
            user(vec![Some(f), Some(f)], 0)
                .route(CAP_SYS_NICE)
                .is_none(),
            "bounded away"
        );
        // A limit as limits.conf sets it grants the loops without a capability.
        let c = verdict("x", Ok("granted".into()), true, None, rtprio_fix());
        assert_eq!(c.status, super::super::Status::Ok);
        let c = verdict("x", Ok("granted".into()), false, None, rtprio_fix());
        assert_eq!(c.status, super::super::Status::Missing, "{c:?}");
    }
}
