//! `fnnpid doctor`: what a run on this machine will get, before a run.
//!
//! Every check asks the kernel what a run would ask (on a short-lived thread,
//! then undone), or reads what the kernel says about itself, and reports one
//! [`Check`]: what it found, [`Status::Ok`], [`Status::Missing`] or
//! [`Status::Warn`], and for anything not OK the fix this ecosystem uses (a
//! realtime group in `limits.conf`, `setcap`, kernel command-line options,
//! packages).
//!
//! Two kinds of check ([`Check::required`]):
//!
//! * **what a run needs**: what a realtime run with the contract's default
//!   runtime settings asks for and lists as `degraded:` when refused
//!   (SCHED_FIFO at `runtime.priority`, `mlockall`, the CPU-latency request),
//!   and what every run fails without (the iceoryx2 namespace, room in
//!   `/dev/shm`). Refused: [`Status::Missing`];
//! * **nice-to-haves**: what makes the loop's timing better or the bench and
//!   tests complete (the cpuidle driver, isolated CPUs, `nohz_full`,
//!   PREEMPT_RT, stale iceoryx2 nodes, `cyclictest`, `tmux`). Absent:
//!   [`Status::Warn`], never [`Status::Missing`].
//!
//! [`Report::ready`] (exit code 0) is "no [`Status::Missing`]".

mod caps;
mod ipc;
mod kernel;
mod rights;

use std::process::ExitCode;

use anyhow::Result;
use serde::Serialize;
use shared::{out, outln};

pub use caps::{Caps, FileCaps, CAP_IPC_LOCK, CAP_SYS_NICE};

/// Locked memory a run needs (bytes): the controller locks 84 MiB in
/// realtime and 114 MiB in lockstep at the default logger buffers (`VmLck`);
/// a finite `RLIMIT_MEMLOCK` below this is [`Status::Missing`], above it a
/// [`Status::Warn`] (a larger `runtime.logger_buffer` locks more).
pub const MEMLOCK_NEEDED: u64 = 128 << 20;
/// Free `/dev/shm` a run needs (bytes; a run's segments take 2–20 MiB at the
/// default buffers): below it [`Status::Missing`].
pub const SHM_NEEDED: u64 = 32 << 20;
/// Free `/dev/shm` below which several runs, or larger buffers, may not fit:
/// [`Status::Warn`].
pub const SHM_COMFORT: u64 = 256 << 20;

/// The names of the checks, in the order of the report.
pub mod names {
    /// `RLIMIT_RTPRIO`, soft and hard.
    pub const RTPRIO: &str = "RLIMIT_RTPRIO";
    /// SCHED_FIFO tried on a thread.
    pub const SCHED_FIFO: &str = "SCHED_FIFO";
    /// `RLIMIT_MEMLOCK`, soft and hard.
    pub const MEMLOCK: &str = "RLIMIT_MEMLOCK";
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` tried and undone.
    pub const MLOCKALL: &str = "mlockall";
    /// The CPU-latency request opened and held.
    pub const CPU_LATENCY: &str = "/dev/cpu_dma_latency";
    /// The cpuidle driver.
    pub const CPUIDLE: &str = "cpuidle driver";
    /// Isolated CPUs.
    pub const ISOLATED: &str = "isolated CPUs";
    /// Tickless CPUs.
    pub const NOHZ_FULL: &str = "nohz_full";
    /// A PREEMPT_RT kernel.
    pub const PREEMPT_RT: &str = "PREEMPT_RT";
    /// The iceoryx2 root and `/dev/shm` prefix of this user.
    pub const NAMESPACE: &str = "iceoryx2 namespace";
    /// Dead iceoryx2 nodes whose resources are left.
    pub const NODES: &str = "iceoryx2 nodes";
    /// Free space on `/dev/shm`.
    pub const SHM: &str = "/dev/shm free";
    /// `cyclictest` on PATH.
    pub const CYCLICTEST: &str = "cyclictest";
    /// `tmux` on PATH.
    pub const TMUX: &str = "tmux";
    /// Every check, in the order of the report.
    pub const ALL: [&str; 14] = [
        RTPRIO,
        SCHED_FIFO,
        MEMLOCK,
        MLOCKALL,
        CPU_LATENCY,
        CPUIDLE,
        ISOLATED,
        NOHZ_FULL,
        PREEMPT_RT,
        NAMESPACE,
        NODES,
        SHM,
        CYCLICTEST,
        TMUX,
    ];
}

/// The verdict of one check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Status {
    /// Granted, or present.
    #[serde(rename = "OK")]
    Ok,
    /// Something a run needs is refused: the run would be degraded, or fail.
    #[serde(rename = "MISSING")]
    Missing,
    /// A nice-to-have is absent, or what a run needs is granted with little room.
    #[serde(rename = "WARN")]
    Warn,
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Status::Ok => "OK",
            Status::Missing => "MISSING",
            Status::Warn => "WARN",
        })
    }
}

/// One line of the report.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Check {
    /// Which check ([`names`]).
    pub name: String,
    /// A run needs it (else a nice-to-have).
    pub required: bool,
    /// The verdict.
    pub status: Status,
    /// What was found.
    pub found: String,
    /// How to get it (`None` when OK).
    pub fix: Option<String>,
}

impl Check {
    /// Granted or present.
    pub fn ok(name: &str, required: bool, found: impl Into<String>) -> Self {
        Self {
            name: name.to_string(),
            required,
            status: Status::Ok,
            found: found.into(),
            fix: None,
        }
    }

    /// Not granted or absent: [`Status::Missing`] when `required`, else
    /// [`Status::Warn`].
    pub fn lacking(
        name: &str,
        required: bool,
        found: impl Into<String>,
        fix: impl Into<String>,
    ) -> Self {
        Self {
            status: if required {
                Status::Missing
            } else {
                Status::Warn
            },
            fix: Some(fix.into()),
            ..Self::ok(name, required, found)
        }
    }

    /// The same check granted with little room: [`Status::Warn`], with how
    /// to get more (`Check::ok(…).with_warning(fix)`).
    pub fn with_warning(self, fix: impl Into<String>) -> Self {
        Self {
            status: Status::Warn,
            fix: Some(fix.into()),
            ..self
        }
    }
}

/// What [`examine`] found.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The effective uid the checks ran as.
    pub euid: u32,
    /// Every check has status OK or WARN: a run gets everything it asks for.
    pub ready: bool,
    /// One per check, in the order of [`names::ALL`].
    pub checks: Vec<Check>,
}

impl Report {
    /// The check called `name`.
    pub fn get(&self, name: &str) -> Option<&Check> {
        self.checks.iter().find(|c| c.name == name)
    }

    /// 0 when [`Report::ready`], else 1.
    pub fn exit_code(&self) -> ExitCode {
        if self.ready {
            ExitCode::SUCCESS
        } else {
            ExitCode::FAILURE
        }
    }

    /// The report as text: a header, one line per check (status, check,
    /// found), the fix of each line not OK below it, and the verdict.
    pub fn to_text(&self) -> String {
        let width = self.checks.iter().map(|c| c.name.len()).max().unwrap_or(0);
        let mut s = format!(
            "fnnpid doctor: what a run gets on this machine, as uid {}\n",
            self.euid
        );
        for c in &self.checks {
            s.push_str(&format!(
                "{:<8}{:<width$}  {}\n",
                c.status.to_string(),
                c.name,
                c.found
            ));
            if let Some(f) = &c.fix {
                s.push_str(&format!("{:8}fix: {f}\n", ""));
            }
        }
        let count = |st: Status| self.checks.iter().filter(|c| c.status == st).count();
        let (missing, warn) = (count(Status::Missing), count(Status::Warn));
        if self.ready {
            s.push_str(&format!(
                "ready: a run gets every setting it needs ({warn} warning(s))\n"
            ));
        } else {
            s.push_str(&format!(
                "not ready: {missing} setting(s) a run needs are missing ({warn} warning(s))\n"
            ));
        }
        s
    }
}

/// Why the checks could not run.
#[derive(Debug, thiserror::Error)]
pub enum DoctorError {
    /// The thread that tries SCHED_FIFO could not be started.
    #[error("cannot start the thread that tries SCHED_FIFO: {0}")]
    Thread(#[source] std::io::Error),
    /// That thread panicked.
    #[error("the thread that tries SCHED_FIFO panicked")]
    ThreadPanicked,
}

/// Runs every check, for a run at the contract's default `runtime.priority`.
pub fn examine() -> Result<Report, DoctorError> {
    let priority = shared::scenario::RuntimeSpec::default().priority;
    let who = rights::Who::this_process();
    let mut checks = Vec::with_capacity(names::ALL.len());
    checks.extend(rights::sched_fifo(&who, priority)?);
    checks.extend(rights::memory_lock(&who));
    let latency = rights::cpu_latency();
    let held = latency.status == Status::Ok;
    checks.push(latency);
    checks.push(kernel::cpuidle(held));
    checks.push(kernel::isolated());
    checks.push(kernel::nohz_full());
    checks.push(kernel::preempt_rt());
    checks.extend(ipc::namespace());
    checks.push(ipc::shm_free());
    checks.push(kernel::on_path(
        names::CYCLICTEST,
        "`fnnpid bench` compares the loop with it",
        "apt-get install rt-tests",
    ));
    checks.push(kernel::on_path(
        names::TMUX,
        "the monitor's terminal test drives it",
        "apt-get install tmux",
    ));
    let ready = !checks.iter().any(|c| c.status == Status::Missing);
    Ok(Report {
        euid: shared::namespace::euid(),
        ready,
        checks,
    })
}

/// Arguments of `fnnpid doctor`.
#[derive(Debug, Clone, clap::Args)]
pub struct DoctorArgs {
    /// Print the report as JSON (`{euid, ready, checks: [{name, required,
    /// status, found, fix}]}`) instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `fnnpid doctor`: prints the report; exit code 0 when a run gets every
/// setting it needs, 1 otherwise.
pub fn run(a: &DoctorArgs) -> Result<ExitCode> {
    let report = examine()?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        out!("{}", report.to_text());
    }
    Ok(report.exit_code())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_required_check_makes_the_report_not_ready_and_a_warning_does_not() {
        let missing = Check::lacking("x", true, "refused", "grant it");
        let warn = Check::lacking("y", false, "absent", "install it");
        assert_eq!(missing.status, Status::Missing);
        assert_eq!(warn.status, Status::Warn);
        let r = |checks: Vec<Check>| Report {
            euid: 0,
            ready: !checks.iter().any(|c| c.status == Status::Missing),
            checks,
        };
        let text = r(vec![Check::ok("a", true, "fine"), warn.clone()]).to_text();
        assert!(
            text.contains("\nWARN    y  absent\n        fix: install it\n"),
            "{text}"
        );
        assert!(text.contains("ready: a run gets every setting it needs (1 warning(s))"));
        assert_eq!(r(vec![warn.clone()]).exit_code(), ExitCode::SUCCESS);
        let not = r(vec![missing, warn]);
        assert_eq!(not.exit_code(), ExitCode::FAILURE);
        assert!(not.to_text().contains("not ready: 1 setting(s)"));
        let json = serde_json::to_value(&not).unwrap();
        assert_eq!(json["checks"][0]["status"], "MISSING");
        assert_eq!(json["checks"][1]["fix"], "install it");
    }
}
