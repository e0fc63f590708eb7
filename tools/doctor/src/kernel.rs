//! What the kernel says about itself (the nice-to-haves): the cpuidle
//! driver, isolated and tickless CPUs, PREEMPT_RT; and the tools on PATH.

use std::path::PathBuf;

use super::{names, Check};

/// The kernel command line's options for a CPU of the controller's own.
const ISOLATE_FIX: &str = "kernel command line `isolcpus=N nohz_full=N rcu_nocbs=N` \
     (N: a CPU for the controller, e.g. the last), reboot, then `runtime.cpu = N`";

fn read(path: &str) -> Option<String> {
    std::fs::read_to_string(path)
        .ok()
        .map(|s| s.trim().to_string())
}

/// The options of the kernel command line whose name is one of `keys`.
fn cmdline(keys: &[&str]) -> Vec<String> {
    read("/proc/cmdline")
        .unwrap_or_default()
        .split_whitespace()
        .filter(|w| keys.iter().any(|k| w.split('=').next() == Some(*k)))
        .map(str::to_string)
        .collect()
}

fn on_cmdline(keys: &[&str]) -> String {
    let opts = cmdline(keys);
    if opts.is_empty() {
        format!("no {} on the kernel command line", keys.join("/"))
    } else {
        format!("kernel command line: {}", opts.join(" "))
    }
}

/// The cpuidle driver; `latency_held`: the CPU-latency request can be held.
pub fn cpuidle(latency_held: bool) -> Check {
    let name = names::CPUIDLE;
    match read("/sys/devices/system/cpu/cpuidle/current_driver").as_deref() {
        None | Some("") | Some("none") => Check::ok(
            name,
            false,
            "none: no idle states to leave, the CPU-latency request changes nothing",
        ),
        Some(d) if latency_held => Check::ok(
            name,
            false,
            format!("{d}: idle states the CPU-latency request keeps shallow while a run holds it"),
        ),
        Some(d) => Check::lacking(
            name,
            false,
            format!("{d}: idle CPUs may sleep deep and wake late, and the CPU-latency request is refused"),
            "grant /dev/cpu_dma_latency (above), or kernel command line `idle=poll` \
             (or `cpuidle.off=1`)",
        ),
    }
}

/// Isolated CPUs (`/sys/devices/system/cpu/isolated`, `isolcpus=`).
pub fn isolated() -> Check {
    let usable = shared::affinity::cpu_list(&shared::affinity::usable_cpus());
    let cmd = on_cmdline(&["isolcpus"]);
    match read("/sys/devices/system/cpu/isolated").filter(|s| !s.is_empty()) {
        Some(cpus) => Check::ok(
            names::ISOLATED,
            false,
            format!("{cpus} ({cmd}); this process may use CPUs {usable}"),
        ),
        None => Check::lacking(
            names::ISOLATED,
            false,
            format!("none ({cmd}): CPUs {usable} are shared with everything else"),
            ISOLATE_FIX,
        ),
    }
}

/// Tickless CPUs (`/sys/devices/system/cpu/nohz_full`, `nohz_full=`,
/// `rcu_nocbs=`).
pub fn nohz_full() -> Check {
    let cmd = on_cmdline(&["nohz_full", "rcu_nocbs"]);
    let fix = "kernel command line `nohz_full=N rcu_nocbs=N` (N: the controller's CPU; \
               a kernel built with CONFIG_NO_HZ_FULL), reboot";
    match read("/sys/devices/system/cpu/nohz_full").as_deref() {
        None => Check::lacking(
            names::NOHZ_FULL,
            false,
            format!("not in this kernel (no /sys/devices/system/cpu/nohz_full); {cmd}"),
            fix,
        ),
        Some("") | Some("(null)") => {
            Check::lacking(names::NOHZ_FULL, false, format!("none ({cmd})"), fix)
        }
        Some(cpus) => Check::ok(names::NOHZ_FULL, false, format!("CPUs {cpus} ({cmd})")),
    }
}

/// `uname -v`.
fn uname_version() -> String {
    // SAFETY: a zeroed utsname is valid; uname fills it with NUL-terminated fields.
    unsafe {
        let mut u: libc::utsname = std::mem::zeroed();
        if libc::uname(&mut u) != 0 {
            return String::new();
        }
        std::ffi::CStr::from_ptr(u.version.as_ptr())
            .to_string_lossy()
            .into_owned()
    }
}

/// A PREEMPT_RT kernel (`/sys/kernel/realtime`, `uname -v`).
pub fn preempt_rt() -> Check {
    let version = uname_version();
    let flag = read("/sys/kernel/realtime");
    let preempt = on_cmdline(&["preempt"]);
    if flag.as_deref() == Some("1") || version.contains("PREEMPT_RT") {
        return Check::ok(
            names::PREEMPT_RT,
            false,
            format!("yes: uname -v `{version}`"),
        );
    }
    Check::lacking(
        names::PREEMPT_RT,
        false,
        format!(
            "no: uname -v `{version}`, {}; {preempt}",
            if flag.is_some() {
                "/sys/kernel/realtime is not 1"
            } else {
                "no /sys/kernel/realtime"
            }
        ),
        "a PREEMPT_RT kernel: Debian `apt-get install linux-image-rt-amd64`, Ubuntu \
         `pro enable realtime-kernel`, or CONFIG_PREEMPT_RT=y; reboot into it",
    )
}

/// The first executable file `program` on PATH.
fn which(program: &str) -> Option<PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(program))
        .find(|p| {
            std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        })
}

/// `program` on PATH (`why`: who needs it; `fix`: how to install it).
pub fn on_path(program: &str, why: &str, fix: &str) -> Check {
    match which(program) {
        Some(p) => Check::ok(program, false, p.display().to_string()),
        None => Check::lacking(program, false, format!("not on PATH ({why})"), fix),
    }
}
